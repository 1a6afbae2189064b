//! Finding an object of the left view in the right one: the same hues, rows and size, to the
//! left (positive disparity).

use opencv::core::{Mat, Rect};

use super::{MIN_DISPARITY_PX, ROW_TOLERANCE_PX};
use crate::segment::ObjectClass;
use crate::segment::{
    Candidate, SegmentParams, ShapeClassifier, ShapeFeatures, interval_contains,
    segment_with_cancel,
};
use crate::{Cancel, VisionError};

/// The object of `class` in the right image's `search` region that is `candidate` seen from
/// the right: same hues, same rows and size, and to the left (positive disparity).
pub(super) fn find_partner(
    right: &Mat,
    search: Rect,
    params: &SegmentParams,
    candidate: &Candidate,
    class: ObjectClass,
    classifier: &ShapeClassifier,
    cancel: &Cancel,
) -> Result<Option<Candidate>, VisionError> {
    let bbox = candidate.object.bbox;
    Ok(segment_with_cancel(right, search, params, cancel)?
        .candidates
        .into_iter()
        .filter(|other| classifier.classify(&ShapeFeatures::of(&other.object)).class == Some(class))
        .filter(|other| {
            // Both views' intervals hold the object's hue, so they share steps; the closed
            // loop may centre them differently (a partly hidden object's view with more of
            // its occluder moves the minimum), so their centres are not compared.
            let (a, b) = (&other.object, &candidate.object);
            interval_contains(a.start, a.width, b.start)
                || interval_contains(b.start, b.width, a.start)
        })
        .filter(|other| {
            let (a, b) = (other.object.bbox, bbox);
            let ratio = f64::from(a.height) / f64::from(b.height.max(1));
            (0.75..=1.33).contains(&ratio)
                && (a.y - b.y).abs() <= ROW_TOLERANCE_PX
                && ((a.y + a.height) - (b.y + b.height)).abs() <= ROW_TOLERANCE_PX
                && other.object.centroid.x < candidate.object.centroid.x - MIN_DISPARITY_PX
        })
        .min_by_key(|other| {
            let (a, b) = (other.object.bbox, bbox);
            (a.y - b.y).abs() + ((a.y + a.height) - (b.y + b.height)).abs()
        }))
}
