//! Uniformly coloured objects in a region, by ROVIS's closed-loop hue segmentation.

use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::CheckOutcome;
use crate::{Cancel, VisionError};

/// What `hue_segment` counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HueSegmentParams {
    /// Smallest object, pixels.
    pub min_area_px: u32,
    /// Count only objects whose hue interval's centre lies within `tolerance` of `hue`
    /// (OpenCV's 0..180 scale); `None`: every uniformly coloured object.
    pub hue: Option<(u8, u8)>,
    pub min_count: u32,
    pub max_count: u32,
}

/// ROVIS's closed-loop segmentation in a region, no colour given: the uncertainty minima pick
/// the hue intervals, the objects inside them (not touching the region's border) are counted;
/// passes inside [min_count, max_count]. The general "is the coloured part there" tool: grey
/// and dark pixels are never objects, whatever the light. `cancel` is checked inside the sweep.
pub fn hue_segment(
    region: &Mat,
    params: &HueSegmentParams,
    cancel: &Cancel,
) -> Result<CheckOutcome, VisionError> {
    let segment_params = crate::segment::SegmentParams {
        min_object_area_px: params.min_area_px,
        // The cell's lighting is the inspection's to fix: a faded part is not there.
        dim_light: None,
        ..crate::segment::SegmentParams::default()
    };
    let whole = Rect::new(0, 0, region.cols(), region.rows());
    let segmentation = crate::segment::segment_with_cancel(region, whole, &segment_params, cancel)?;
    let plane = crate::segment::hue_plane(region, whole, segment_params.chroma)?;
    let mut objects: Vec<(u8, u32)> = Vec::new();
    for candidate in &segmentation.candidates {
        let object = &candidate.object;
        let hue = dominant_hue(&plane, object)?;
        let wanted = params.hue.is_none_or(|(wanted, tolerance)| {
            crate::segment::hue_distance(hue, wanted) <= tolerance
        });
        if wanted {
            objects.push((hue, object.area_px));
        }
    }
    let count = objects.len() as u32;
    let passed = (params.min_count..=params.max_count).contains(&count);
    let listed = objects
        .iter()
        .map(|(hue, area)| format!("hue {hue} ({area} px)"))
        .collect::<Vec<_>>()
        .join(", ");
    let colour = params.hue.map_or(String::new(), |(hue, tolerance)| {
        format!(" of hue {hue}±{tolerance}")
    });
    Ok(CheckOutcome::new(
        passed,
        Some(f64::from(count)),
        format!(
            "{count} objects{colour} (expected {}..{}){}{listed}",
            params.min_count,
            params.max_count,
            if listed.is_empty() { "" } else { ": " }
        ),
    ))
}

/// The most frequent hue of an object's chromatic pixels (its interval only bounds it, and a
/// mean would break across red's wrap from 179 to 0).
fn dominant_hue(
    plane: &crate::segment::HuePlane,
    object: &crate::segment::SegmentedObject,
) -> Result<u8, VisionError> {
    let mut histogram = [0u32; 180];
    let bbox = object.bbox;
    for row in 0..bbox.height {
        for col in 0..bbox.width {
            let (y, x) = (bbox.y + row, bbox.x + col);
            if *object.mask.at_2d::<u8>(row, col)? > 0 && *plane.chromatic.at_2d::<u8>(y, x)? > 0 {
                let hue = usize::from(*plane.hue.at_2d::<u8>(y, x)?);
                histogram[hue.min(179)] += 1;
            }
        }
    }
    Ok((0..180u8)
        .max_by_key(|hue| histogram[usize::from(*hue)])
        .unwrap_or(0))
}
