//! One segmentation of a region of interest: closed loop (the uncertainty minima choose the
//! intervals) or open loop (a fixed interval, the paper's baseline), then the objects.

use opencv::core::{Mat, Rect};

use super::{
    ChromaThresholds, DEFAULT_MIN_OBJECT_AREA_PX, DEFAULT_WIDTH, HueStatistics, MinimaParams,
    SegmentedObject, UncertaintyCurve, find_minima, hue_plane, objects_in_interval, uncertainty,
};
use crate::VisionError;

/// How the hue threshold interval is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThresholdMode {
    /// ROVIS: every significant minimum of I(i) is an object interval.
    ClosedLoop,
    /// A fixed interval [start, start + width], as a conventional system would use.
    OpenLoop { start: u8, width: u8 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    /// Interval width for the closed loop (1..=179).
    pub width: u8,
    pub chroma: ChromaThresholds,
    pub minima: MinimaParams,
    pub min_object_area_px: u32,
    pub mode: ThresholdMode,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            width: DEFAULT_WIDTH,
            chroma: ChromaThresholds::default(),
            minima: MinimaParams::default(),
            min_object_area_px: DEFAULT_MIN_OBJECT_AREA_PX,
            mode: ThresholdMode::ClosedLoop,
        }
    }
}

/// An object found in the ROI with the uncertainty of the interval that found it.
#[derive(Debug, Clone)]
pub struct Candidate {
    pub object: SegmentedObject,
    /// I of the object's interval over the whole ROI.
    pub uncertainty: Option<f64>,
}

#[derive(Debug, Clone)]
pub struct Segmentation {
    pub roi: Rect,
    /// I(i) at the closed loop's width (also computed in open loop, for display).
    pub curve: UncertaintyCurve,
    /// Objects, most certain interval first. Regions that run into the ROI's border are left
    /// out: the ROI bounds the object the user pointed at, so what leaves it is background.
    pub candidates: Vec<Candidate>,
}

/// Segments the ROI of an 8-bit BGR image.
pub fn segment(
    image: &Mat,
    roi: Rect,
    params: &SegmentParams,
) -> Result<Segmentation, VisionError> {
    let curve_width = match params.mode {
        ThresholdMode::ClosedLoop => params.width,
        ThresholdMode::OpenLoop { width, .. } => width,
    };
    let statistics = HueStatistics::from_image(image, roi, params.chroma, curve_width)?;
    let curve = statistics.curve(curve_width)?;
    let plane = hue_plane(image, roi, params.chroma)?;
    let intervals: Vec<(u8, u8, Option<f64>)> =
        match params.mode {
            ThresholdMode::ClosedLoop => {
                // Beyond the paper's fixed width: objects whose hues lie closer than the width make
                // one minimum together, or a shoulder instead of a minimum; narrower intervals
                // (cheap from the same statistics) separate them.
                let mut intervals = Vec::new();
                for width in refinement_widths(params.width) {
                    let curve = statistics.curve(width)?;
                    intervals.extend(find_minima(&curve, &params.minima).into_iter().map(
                        |minimum| (minimum.increment, minimum.width, Some(minimum.uncertainty)),
                    ));
                }
                intervals
            }
            ThresholdMode::OpenLoop { start, width } => {
                vec![(
                    start,
                    width,
                    uncertainty(
                        statistics.segmented(start, width),
                        statistics.interior(start, width),
                    ),
                )]
            }
        };
    let mut candidates: Vec<Candidate> = Vec::new();
    for (start, width, interval_uncertainty) in intervals {
        for object in objects_in_interval(&plane, start, width, params.min_object_area_px)? {
            if touches_border(object.bbox, roi) {
                continue;
            }
            // Two nearby minima can find the same region; the more certain one keeps it.
            let duplicate = candidates
                .iter()
                .any(|kept| overlap(kept.object.bbox, object.bbox) > 0.5);
            if !duplicate {
                candidates.push(Candidate {
                    object,
                    uncertainty: interval_uncertainty,
                });
            }
        }
    }
    Ok(Segmentation {
        roi,
        curve,
        candidates,
    })
}

/// The closed loop's width, then half and a quarter of it (at least 3 hue steps).
pub(super) fn refinement_widths(width: u8) -> Vec<u8> {
    let mut widths = vec![width];
    for narrower in [width / 2, width / 4] {
        if narrower >= 3 && !widths.contains(&narrower) {
            widths.push(narrower);
        }
    }
    widths
}

fn touches_border(bbox: Rect, roi: Rect) -> bool {
    bbox.x <= roi.x
        || bbox.y <= roi.y
        || bbox.x + bbox.width >= roi.x + roi.width
        || bbox.y + bbox.height >= roi.y + roi.height
}

/// Intersection over the smaller box.
fn overlap(a: Rect, b: Rect) -> f64 {
    let intersection = (a & b).area() as f64;
    intersection / a.area().min(b.area()).max(1) as f64
}
