//! Colour difference of a fixtured region against its template.

use opencv::core::{CV_8U, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use super::super::params::{Described, Limit, Param, ParamType, Presence, shared};
use super::super::preprocess::{Clahe, Preprocess};
use super::super::steps::{Checker, References, defaults, fixture_need};
use super::{CheckOutcome, gain_matched, morphology};
use crate::VisionError;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorDiffParams {
    /// A pixel differs when any HSV channel differs by more than this (hue on its circle).
    pub threshold: u8,
    /// The check fails above this many differing pixels.
    pub max_pixels: u64,
}

/// HSV absolute difference against the template after matching brightness: the count of
/// differing pixels (after removing specks) is the value; the mask is returned.
pub fn color_diff(
    region: &Mat,
    template: &Mat,
    params: &ColorDiffParams,
) -> Result<CheckOutcome, VisionError> {
    if region.size()? != template.size()? || region.channels() != 3 || template.channels() != 3 {
        return Err(VisionError::UnsupportedImage {
            reason: "color_diff needs a colour region of the template's size".into(),
        });
    }
    let to_hsv = |image: &Mat| -> Result<Mat, VisionError> {
        let mut hsv = Mat::default();
        imgproc::cvt_color(image, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
        Ok(hsv)
    };
    let (seen, wanted) = (to_hsv(&gain_matched(region, template)?)?, to_hsv(template)?);
    let mut mask =
        Mat::new_rows_cols_with_default(region.rows(), region.cols(), CV_8U, Scalar::all(0.0))?;
    let (seen_bytes, wanted_bytes) = (seen.data_bytes()?, wanted.data_bytes()?);
    let threshold = i32::from(params.threshold);
    for (index, value) in mask.data_bytes_mut()?.iter_mut().enumerate() {
        let (a, b) = (
            &seen_bytes[index * 3..index * 3 + 3],
            &wanted_bytes[index * 3..index * 3 + 3],
        );
        let hue = (i32::from(a[0]) - i32::from(b[0])).abs();
        let hue = hue.min(180 - hue);
        // Hue means little where the colour is grey or dark, saturation little where dark.
        let lit = a[2].min(b[2]) > 50;
        let chromatic = lit && a[1].min(b[1]) > 40;
        let differs = (chromatic && hue > threshold)
            || (lit && (i32::from(a[1]) - i32::from(b[1])).abs() > threshold)
            || (i32::from(a[2]) - i32::from(b[2])).abs() > threshold;
        if differs {
            *value = 255;
        }
    }
    let mut opened = Mat::default();
    morphology(
        &mask,
        &mut opened,
        imgproc::MORPH_OPEN,
        imgproc::MORPH_RECT,
        3,
    )?;
    let count = opencv::core::count_non_zero(&opened)? as u64;
    let passed = count <= params.max_pixels;
    let mut outcome = CheckOutcome::new(
        passed,
        Some(count as f64),
        if passed {
            format!("{count} pixels differ (at most {})", params.max_pixels)
        } else {
            format!(
                "differs: {count} pixels over the threshold, at most {} allowed",
                params.max_pixels
            )
        },
    )
    .within([super::margin::at_most(
        count as f64,
        params.max_pixels as f64,
    )]);
    outcome.mask = Some(opened);
    Ok(outcome)
}

/// Colour difference of the template's place (fixtured) against the template.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorDiffStep {
    pub template: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clahe: Option<Clahe>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub median: Option<i32>,
    /// A pixel differs when any HSV channel differs by more than this.
    #[serde(default = "defaults::color_threshold")]
    pub threshold: u8,
    /// The check fails above this many differing pixels.
    pub max_pixels: u64,
}

impl References for ColorDiffStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        fixture_need(&self.fixture)
    }

    fn template(&self) -> Option<&str> {
        Some(&self.template)
    }
}

impl Described for ColorDiffStep {
    const HELP: &'static str = "Colour difference of the template's place (fixtured) against the template: pixels differing in any HSV channel by more than threshold, opened against noise; fails above max_pixels of them.";
    const PARAMS: &'static [Param] = &[
        shared::TEMPLATE,
        shared::OPTIONAL_FIXTURE,
        shared::CLAHE,
        shared::MEDIAN,
        Param {
            name: "threshold",
            ty: ParamType::Integer {
                min: 0.0,
                max: 255.0,
            },
            presence: Presence::Default(|| serde_json::json!(defaults::color_threshold())),
            unit: "",
            help: "A pixel differs when any HSV channel differs by more than this.",
        },
        Param {
            name: "max_pixels",
            ty: ParamType::Integer {
                min: 0.0,
                max: 1e12,
            },
            presence: Presence::Required,
            unit: "px",
            help: "The check fails above this many differing pixels.",
        },
    ];
    const LIMITS: &'static [(&'static str, Limit)] = &[("max_pixels", Limit::Upper)];
}

impl ColorDiffStep {
    pub(in crate::inspect) fn check(&self, checker: &mut Checker) {
        checker.preprocess(&self.preprocess());
    }

    pub fn preprocess(&self) -> Preprocess {
        Preprocess {
            clahe: self.clahe,
            median: self.median,
        }
    }

    pub fn params(&self) -> ColorDiffParams {
        ColorDiffParams {
            threshold: self.threshold,
            max_pixels: self.max_pixels,
        }
    }
}
