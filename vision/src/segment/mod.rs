//! ROVIS closed-loop hue segmentation (Grigorescu, Ristić-Durrant, Gräser 2009).
//!
//! Objects of uniform but unknown colour are found by sweeping the hue threshold interval
//! [i, i+w] over the hue circle and measuring, for each increment i, how "object-like" the
//! segmented region is with the uncertainty I = -log2(p8), p8 = interior / segmented, where a
//! segmented pixel is interior when all 8 neighbours are segmented too. Minima of I(i) are
//! object intervals. The definitions, exactly:
//!
//! - hue: OpenCV `COLOR_BGR2HSV` on 8-bit BGR, 0..179, circular; a pixel is chromatic when
//!   S >= s_min and V >= v_min; achromatic pixels are never segmented;
//! - at increment i and width w a chromatic pixel is segmented when (h - i) mod 180 <= w;
//! - neighbours outside the ROI count as not segmented;
//! - increments with no segmented or no interior pixel have no uncertainty: they hold no object.

mod classify;
mod descent;
mod dim_light;
mod features;
mod hue;
mod minima;
pub mod naive;
mod object_class;
mod objects;
mod pipeline;
mod roi;
mod runs;
mod sweep;
mod track;

pub use classify::{
    BUILT_IN_REFERENCES, Classification, DEFAULT_NOISE_DISTANCE, ShapeClassifier, ShapeFeatures,
    TUMBLER_REFERENCE, built_in_references, references_with_tumbler,
};
pub use descent::{DescentLimits, LocalOptimum, descend};
pub(crate) use dim_light::smoothed;
pub use dim_light::{DimLight, SMOOTHING_KERNEL_PX};
pub(crate) use features::row_spans;
pub use features::{FeaturePoint, feature_points};
pub(crate) use hue::for_each_hsv_band;
pub use hue::{ChromaThresholds, HuePlane, check_roi, clip_to_image, hue_plane};
pub use minima::{MinimaParams, UncertaintyMinimum, find_minima, hue_distance};
pub use object_class::ObjectClass;
pub use objects::{
    DEFAULT_MIN_OBJECT_AREA_PX, SegmentedObject, interval_components, interval_mask,
    interval_object, objects_in_interval, objects_in_mask,
};
pub use pipeline::{
    Candidate, SegmentParams, Segmentation, ThresholdMode, segment, segment_with_cancel,
};
pub use roi::{ClickRoi, DEFAULT_ROI_MARGIN_PX, roi_from_click};
pub use runs::{Component, mask_components};
pub use sweep::{CurvePoint, HueStatistics, UncertaintyCurve, check_width};
pub use track::{TrackStep, TrackedCandidate, Tracker, TrackerParams};

#[cfg(test)]
mod tests;

/// Number of hue steps on OpenCV's 8-bit hue circle.
pub const HUE_STEPS: usize = 180;
/// The interval width of the ROVIS paper's experiments.
pub const DEFAULT_WIDTH: u8 = 20;
/// Widest interval allowed: 179 already covers the whole circle.
pub const MAX_WIDTH: u8 = 179;

/// p8 and I for counts, eq. (2) of the ROVIS paper; `None` where the paper's I(0) = 0 would
/// make an empty or interior-less region look perfect.
pub fn uncertainty(segmented: u32, interior: u32) -> Option<f64> {
    if segmented == 0 || interior == 0 {
        return None;
    }
    Some(-(f64::from(interior) / f64::from(segmented)).log2())
}

/// `rect` grown by `margin` on every side, clipped to a `width` x `height` image (in 64 bits:
/// a client's rectangle may reach to `i32::MAX`).
pub fn expand_within(
    rect: opencv::core::Rect,
    margin: i32,
    width: i32,
    height: i32,
) -> opencv::core::Rect {
    let margin = i64::from(margin);
    let grown = opencv::core::Rect::new(
        (i64::from(rect.x) - margin).clamp(0, i64::from(width)) as i32,
        (i64::from(rect.y) - margin).clamp(0, i64::from(height)) as i32,
        0,
        0,
    );
    let right = (i64::from(rect.x) + i64::from(rect.width) + margin).min(i64::from(width));
    let bottom = (i64::from(rect.y) + i64::from(rect.height) + margin).min(i64::from(height));
    opencv::core::Rect::new(
        grown.x,
        grown.y,
        (right - i64::from(grown.x)).max(0) as i32,
        (bottom - i64::from(grown.y)).max(0) as i32,
    )
}

/// The OpenCV hue increments of an interval [start, start+width], wrapping past 179.
pub fn interval_contains(start: u8, width: u8, hue: u8) -> bool {
    (i32::from(hue) - i32::from(start)).rem_euclid(HUE_STEPS as i32) <= i32::from(width)
}
