//! One segmentation of a region of interest: closed loop (the uncertainty minima choose the
//! intervals) or open loop (a fixed interval, the paper's baseline), then the objects.

use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::dim_light::{DimLight, is_dim, smoothed};
use super::{
    ChromaThresholds, DEFAULT_MIN_OBJECT_AREA_PX, DEFAULT_WIDTH, DescentLimits, HuePlane,
    HueStatistics, MinimaParams, SegmentedObject, UncertaintyCurve, check_roi, descend,
    find_minima, hue_plane, interval_components, interval_object, uncertainty,
};
use crate::{Cancel, VisionError};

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
    /// Closed loop: after finding each minimum at the fixed width, search start and width
    /// together (widths from a quarter to twice the width) for the interval of lowest I, so an
    /// object whose hues spread wider or narrower than the width is segmented whole.
    pub refine_width: bool,
    /// Segment the ROI's 5x5 mean instead of its pixels (see [`DimLight`]).
    pub smooth: bool,
    /// Closed loop: where a dim ROI gives no object, try again smoothed with a lower
    /// saturation floor (`None`: never).
    pub dim_light: Option<DimLight>,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            width: DEFAULT_WIDTH,
            chroma: ChromaThresholds::default(),
            minima: MinimaParams::default(),
            min_object_area_px: DEFAULT_MIN_OBJECT_AREA_PX,
            mode: ThresholdMode::ClosedLoop,
            refine_width: false,
            smooth: false,
            dim_light: Some(DimLight::default()),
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
    /// What the candidates were found with: the request's parameters, or the dim-light
    /// attempt's. Whoever looks for the same objects in another view uses these.
    pub params: SegmentParams,
}

/// Segments the ROI of an 8-bit BGR image; in closed loop, a dim ROI with no object is tried
/// again as [`DimLight`] says.
pub fn segment(
    image: &Mat,
    roi: Rect,
    params: &SegmentParams,
) -> Result<Segmentation, VisionError> {
    segment_with_cancel(image, roi, params, &Cancel::never())
}

/// [`segment`] that stops with [`VisionError::Cancelled`] once `cancel` is set: checked
/// between the sweep's bands of rows and between its phases.
pub fn segment_with_cancel(
    image: &Mat,
    roi: Rect,
    params: &SegmentParams,
    cancel: &Cancel,
) -> Result<Segmentation, VisionError> {
    let first = segment_once(image, roi, params, cancel)?;
    if !first.candidates.is_empty() {
        return Ok(first);
    }
    let Some(dim_light) = dim_light_due(image, roi, params)? else {
        return Ok(first);
    };
    let mut second = segment_once(image, roi, &dim_light_params(params, &dim_light), cancel)?;
    second
        .candidates
        .retain(|candidate| dim_light.holds(candidate));
    Ok(if second.candidates.is_empty() {
        first
    } else {
        second
    })
}

/// The dim-light attempt `params` allow in `roi` of `image` (closed loop, a lower floor to go
/// to, and the ROI dim), for a segmentation that found nothing; `None` when there is none.
pub(super) fn dim_light_due(
    image: &Mat,
    roi: Rect,
    params: &SegmentParams,
) -> Result<Option<DimLight>, VisionError> {
    let Some(dim_light) = params.dim_light else {
        return Ok(None);
    };
    let due = params.mode == ThresholdMode::ClosedLoop
        && dim_light.s_min < params.chroma.s_min
        && is_dim(image, roi, dim_light.max_level)?;
    Ok(due.then_some(dim_light))
}

/// `params` as the dim-light attempt runs them: the ROI's mean, the lower floor, no further
/// attempt.
pub(super) fn dim_light_params(params: &SegmentParams, dim_light: &DimLight) -> SegmentParams {
    SegmentParams {
        chroma: ChromaThresholds {
            s_min: dim_light.s_min,
            ..params.chroma
        },
        smooth: true,
        dim_light: None,
        ..*params
    }
}

fn segment_once(
    image: &Mat,
    roi: Rect,
    params: &SegmentParams,
    cancel: &Cancel,
) -> Result<Segmentation, VisionError> {
    let (statistics, plane) = measure(image, roi, params, cancel)?;
    cancel.check()?;
    segment_measured(&statistics, &plane, roi, params)
}

/// The statistics and hue plane of `roi` that `params` ask for (of the ROI's mean when they
/// smooth): what a segmentation, or a tracker's step, measures before it looks for objects.
pub(super) fn measure(
    image: &Mat,
    roi: Rect,
    params: &SegmentParams,
    cancel: &Cancel,
) -> Result<(HueStatistics, HuePlane), VisionError> {
    let smoothed_image;
    let image = if params.smooth {
        check_roi(roi, image.cols(), image.rows())?;
        smoothed_image = smoothed(image, roi)?;
        &smoothed_image
    } else {
        image
    };
    let statistics =
        HueStatistics::from_image(image, roi, params.chroma, statistics_width(params), cancel)?;
    cancel.check()?;
    let plane = hue_plane(image, roi, params.chroma)?;
    Ok((statistics, plane))
}

/// The widest interval the statistics must cover for these parameters.
pub(super) fn statistics_width(params: &SegmentParams) -> u8 {
    match params.mode {
        ThresholdMode::ClosedLoop if params.refine_width => refinement_limit(params.width),
        ThresholdMode::ClosedLoop => params.width,
        ThresholdMode::OpenLoop { width, .. } => width,
    }
}

/// [`segment`] on statistics and a hue plane already computed (with at least
/// [`statistics_width`]), so that a tracker can fall back to it without measuring twice.
pub(super) fn segment_measured(
    statistics: &HueStatistics,
    plane: &HuePlane,
    roi: Rect,
    params: &SegmentParams,
) -> Result<Segmentation, VisionError> {
    let curve_width = match params.mode {
        ThresholdMode::ClosedLoop => params.width,
        ThresholdMode::OpenLoop { width, .. } => width,
    };
    let curve = statistics.curve(curve_width)?;
    let intervals: Vec<(u8, u8, Option<f64>)> = match params.mode {
        ThresholdMode::ClosedLoop => closed_loop_intervals(statistics, params)?,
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
        for component in interval_components(plane, start, width, params.min_object_area_px)? {
            let bbox = component.bbox + roi.tl();
            if touches_border(bbox, roi) {
                continue;
            }
            // Two nearby minima can find the same region; the more certain one keeps it (and
            // only kept regions are measured).
            let duplicate = candidates
                .iter()
                .any(|kept| overlap(kept.object.bbox, bbox) > 0.5);
            if !duplicate {
                candidates.push(Candidate {
                    object: interval_object(plane, &component, start, width)?,
                    uncertainty: interval_uncertainty,
                });
            }
        }
    }
    Ok(Segmentation {
        roi,
        curve,
        candidates,
        params: *params,
    })
}

/// The closed loop's object intervals: the minima at the width and at narrower widths, each
/// optionally refined in width by a local search.
fn closed_loop_intervals(
    statistics: &HueStatistics,
    params: &SegmentParams,
) -> Result<Vec<(u8, u8, Option<f64>)>, VisionError> {
    // Beyond the paper's fixed width: objects whose hues lie closer than the width make one
    // minimum together, or a shoulder instead of a minimum; narrower intervals (cheap from the
    // same statistics) separate them.
    let mut intervals = Vec::new();
    for width in refinement_widths(params.width) {
        let curve = statistics.curve(width)?;
        for minimum in find_minima(&curve, &params.minima) {
            let refined = params
                .refine_width
                .then(|| {
                    let limits = DescentLimits {
                        widths: (minimum.width / 4).max(MIN_REFINED_WIDTH)
                            ..=refinement_limit(params.width),
                        min_area_px: params.minima.min_area_px,
                        max_iterations: MAX_REFINEMENT_MOVES,
                    };
                    descend(statistics, minimum.increment, minimum.width, &limits)
                })
                .flatten();
            intervals.push(match refined {
                Some(optimum) => (optimum.start, optimum.width, Some(optimum.uncertainty)),
                None => (minimum.increment, minimum.width, Some(minimum.uncertainty)),
            });
        }
    }
    Ok(intervals)
}

/// Narrowest interval a width refinement may reach.
const MIN_REFINED_WIDTH: u8 = 3;
/// A refinement's local search stops after this many moves (a full turn of the hue circle).
const MAX_REFINEMENT_MOVES: u32 = 180;

/// The widest interval a width refinement may reach: twice the width, within the statistics'
/// cheap range below 90 (a width of 90 or more is kept as it is).
pub(super) fn refinement_limit(width: u8) -> u8 {
    if width >= 90 {
        width
    } else {
        width.saturating_mul(2).min(89)
    }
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

pub(super) fn touches_border(bbox: Rect, roi: Rect) -> bool {
    bbox.x <= roi.x
        || bbox.y <= roi.y
        || bbox.x + bbox.width >= roi.x + roi.width
        || bbox.y + bbox.height >= roi.y + roi.height
}

/// Intersection over the smaller box.
pub(super) fn overlap(a: Rect, b: Rect) -> f64 {
    let intersection = (a & b).area() as f64;
    intersection / a.area().min(b.area()).max(1) as f64
}
