//! The screw's height above its base: Otsu and connected components in a fixtured region.

use opencv::core::{Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;

use super::super::params::{Described, Limit, Param, ParamType, Presence, shared};
use super::super::steps::{Checker, References, rect_array};
use super::CheckOutcome;
use crate::VisionError;
use crate::corners::grey;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightParams {
    pub min: f64,
    pub max: f64,
    /// Report millimetres at this scale instead of pixels.
    pub mm_per_px: Option<f64>,
}

/// The screw check: in `region` (the part of the frame above the screw's base, fixtured by
/// it), Otsu separates the dark screw from the housing; the two largest connected components
/// (head and shaft) give the screw's total height, which must lie in [min, max].
pub fn height_range(region: &Mat, params: &HeightParams) -> Result<CheckOutcome, VisionError> {
    let grey = grey(region)?;
    let mut dark = Mat::default();
    imgproc::threshold(
        &grey,
        &mut dark,
        0.0,
        255.0,
        imgproc::THRESH_BINARY_INV | imgproc::THRESH_OTSU,
    )?;
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let count = imgproc::connected_components_with_stats(
        &dark,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        opencv::core::CV_32S,
    )?;
    let mut components: Vec<(i32, i32)> = (1..count)
        .map(|label| {
            Ok((
                *stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)?,
                *stats.at_2d::<i32>(label, imgproc::CC_STAT_HEIGHT)?,
            ))
        })
        .collect::<Result<_, VisionError>>()?;
    components.sort_by_key(|(area, _)| std::cmp::Reverse(*area));
    if components.is_empty() {
        return Ok(CheckOutcome::new(
            false,
            None,
            "no screw: nothing dark above the base".into(),
        ));
    }
    let pixels: i32 = components.iter().take(2).map(|(_, height)| height).sum();
    let (value, unit) = match params.mm_per_px {
        Some(scale) => (f64::from(pixels) * scale, "mm"),
        None => (f64::from(pixels), "px"),
    };
    let passed = (params.min..=params.max).contains(&value);
    Ok(CheckOutcome::new(
        passed,
        Some(value),
        if passed {
            format!(
                "height {value:.1} {unit} within {}..{}",
                params.min, params.max
            )
        } else {
            format!(
                "height {value:.1} {unit} outside {}..{}",
                params.min, params.max
            )
        },
    )
    .within([super::margin::within(value, params.min, params.max)]))
}

/// The screw's height in a region given in the reference image (fixtured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightRangeStep {
    pub fixture: String,
    #[serde(with = "rect_array")]
    pub region: Rect,
    pub min: f64,
    pub max: f64,
    /// Report millimetres at this scale instead of pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mm_per_px: Option<f64>,
}

impl References for HeightRangeStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        vec![("fixture", &self.fixture)]
    }

    fn region(&self) -> Option<Rect> {
        Some(self.region)
    }
}

const MIN_HEIGHT: Param = Param {
    name: "min",
    ty: ParamType::Number {
        min: -1e6,
        max: 1e6,
    },
    presence: Presence::Required,
    unit: "px or mm",
    help: "Lowest height that passes (mm with mm_per_px, else pixels).",
};

impl Described for HeightRangeStep {
    const HELP: &'static str = "The height of an object (the adjusting screw) in a fixtured region: Otsu's threshold and the largest connected component; passes from min to max.";
    const PARAMS: &'static [Param] = &[
        shared::FIXTURE,
        shared::REGION,
        MIN_HEIGHT,
        Param {
            name: "max",
            help: "Highest height that passes (mm with mm_per_px, else pixels).",
            ..MIN_HEIGHT
        },
        shared::MM_PER_PX,
    ];
    const LIMITS: &'static [(&'static str, Limit)] =
        &[("min", Limit::Lower), ("max", Limit::Upper)];
}

impl HeightRangeStep {
    pub(in crate::inspect) fn check(&self, checker: &mut Checker) {
        checker.check(self.min <= self.max, "max", "needs min <= max");
    }

    pub fn params(&self) -> HeightParams {
        HeightParams {
            min: self.min,
            max: self.max,
            mm_per_px: self.mm_per_px,
        }
    }
}
