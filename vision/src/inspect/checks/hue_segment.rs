//! Uniformly coloured objects in a region, by ROVIS's closed-loop hue segmentation.

use opencv::core::{Mat, Rect};
use opencv::prelude::*;

use super::super::params::{Described, Limit, Param, ParamType, Presence, shared};
use super::super::steps::{Checker, References, defaults, fixture_need, rect_array};
use super::CheckOutcome;
use crate::{Cancel, VisionError};
use serde::{Deserialize, Serialize};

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
    )
    .within([super::margin::count_within(
        count,
        params.min_count,
        params.max_count,
    )]))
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

/// Uniformly coloured objects in a region of the reference image (fixtured), by ROVIS's
/// closed-loop hue segmentation; `hue` (OpenCV's 0..179) with `hue_tolerance` counts only
/// objects of that colour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HueSegmentStep {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(with = "rect_array")]
    pub region: Rect,
    /// Smallest object, pixels.
    #[serde(default = "defaults::object_area_px")]
    pub min_area_px: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hue: Option<u8>,
    #[serde(default = "defaults::hue_tolerance")]
    pub hue_tolerance: u8,
    #[serde(default = "defaults::min_count")]
    pub min_count: u32,
    #[serde(default = "defaults::max_count")]
    pub max_count: u32,
}

impl References for HueSegmentStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        fixture_need(&self.fixture)
    }

    fn region(&self) -> Option<Rect> {
        Some(self.region)
    }
}

impl Described for HueSegmentStep {
    const HELP: &'static str = "Uniformly coloured objects in a region (fixtured), by ROVIS's closed-loop hue segmentation: no colour needs to be known; with hue, only objects of that colour count. Passes with min_count to max_count objects.";
    const PARAMS: &'static [Param] = &[
        shared::OPTIONAL_FIXTURE,
        shared::REGION,
        Param {
            name: "min_area_px",
            ty: ParamType::Integer { min: 1.0, max: 1e8 },
            presence: Presence::Default(|| serde_json::json!(defaults::object_area_px())),
            unit: "px",
            help: "Smallest object, pixels.",
        },
        Param {
            name: "hue",
            ty: ParamType::Integer {
                min: 0.0,
                max: 179.0,
            },
            presence: Presence::Optional,
            unit: "",
            help: "Count only objects of this hue (OpenCV's 0..179); left out, objects of any colour.",
        },
        Param {
            name: "hue_tolerance",
            ty: ParamType::Integer {
                min: 0.0,
                max: 90.0,
            },
            presence: Presence::Default(|| serde_json::json!(defaults::hue_tolerance())),
            unit: "",
            help: "How far an object's hue may lie from hue.",
        },
        Param {
            presence: Presence::Default(|| serde_json::json!(defaults::min_count())),
            ..shared::MIN_COUNT
        },
        Param {
            presence: Presence::Default(|| serde_json::json!(defaults::max_count())),
            ..shared::MAX_COUNT
        },
    ];
    const LIMITS: &'static [(&'static str, Limit)] =
        &[("min_count", Limit::Lower), ("max_count", Limit::Upper)];
}

impl HueSegmentStep {
    pub(in crate::inspect) fn check(&self, checker: &mut Checker) {
        checker.counts(self.min_count, self.max_count);
    }

    pub fn params(&self) -> HueSegmentParams {
        HueSegmentParams {
            min_area_px: self.min_area_px,
            hue: self.hue.map(|hue| (hue, self.hue_tolerance)),
            min_count: self.min_count,
            max_count: self.max_count,
        }
    }
}
