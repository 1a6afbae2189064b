//! Blobs (holes, specks) counted in a fixtured region.

use opencv::core::{Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;

use super::super::params::{Described, Limit, Param, ParamType, Presence, shared};
use super::super::steps::{Checker, References, defaults, fixture_need, rect_array};
use super::CheckOutcome;
use crate::VisionError;
use crate::corners::grey;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobParams {
    /// Count dark blobs on a light ground (else light on dark); Otsu picks the threshold.
    pub dark: bool,
    pub min_area_px: i32,
    pub min_count: u32,
    pub max_count: u32,
}

/// Counts blobs of at least `min_area_px` in the region; passes inside [min_count, max_count].
pub fn blob_count(region: &Mat, params: &BlobParams) -> Result<CheckOutcome, VisionError> {
    let grey = grey(region)?;
    let mut binary = Mat::default();
    let mode = if params.dark {
        imgproc::THRESH_BINARY_INV
    } else {
        imgproc::THRESH_BINARY
    };
    imgproc::threshold(&grey, &mut binary, 0.0, 255.0, mode | imgproc::THRESH_OTSU)?;
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let count = imgproc::connected_components_with_stats(
        &binary,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        opencv::core::CV_32S,
    )?;
    let mut blobs = 0u32;
    for label in 1..count {
        if *stats.at_2d::<i32>(label, imgproc::CC_STAT_AREA)? >= params.min_area_px {
            blobs += 1;
        }
    }
    let passed = (params.min_count..=params.max_count).contains(&blobs);
    Ok(CheckOutcome::new(
        passed,
        Some(f64::from(blobs)),
        format!(
            "{blobs} blobs (expected {}..{})",
            params.min_count, params.max_count
        ),
    )
    .within([super::margin::count_within(
        blobs,
        params.min_count,
        params.max_count,
    )]))
}

/// Blobs in a region of the reference image (fixtured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlobCountStep {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fixture: Option<String>,
    #[serde(with = "rect_array")]
    pub region: Rect,
    /// Count dark blobs on a light ground (else light on dark); Otsu picks the threshold.
    #[serde(default = "defaults::dark")]
    pub dark: bool,
    pub min_area_px: i32,
    pub min_count: u32,
    pub max_count: u32,
}

impl References for BlobCountStep {
    fn needs(&self) -> Vec<(&'static str, &str)> {
        fixture_need(&self.fixture)
    }

    fn region(&self) -> Option<Rect> {
        Some(self.region)
    }
}

impl Described for BlobCountStep {
    const HELP: &'static str = "Count blobs (holes, specks) in a region: Otsu's threshold, then connected components of at least min_area_px; passes with min_count to max_count of them.";
    const PARAMS: &'static [Param] = &[
        shared::OPTIONAL_FIXTURE,
        shared::REGION,
        Param {
            name: "dark",
            ty: ParamType::Boolean,
            presence: Presence::Default(|| serde_json::json!(defaults::dark())),
            unit: "",
            help: "Count dark blobs on a light ground (off: light blobs on a dark one).",
        },
        Param {
            name: "min_area_px",
            ty: ParamType::Integer { min: 0.0, max: 1e8 },
            presence: Presence::Required,
            unit: "px",
            help: "Smallest blob counted, pixels; smaller ones are noise.",
        },
        shared::MIN_COUNT,
        shared::MAX_COUNT,
    ];
    const LIMITS: &'static [(&'static str, Limit)] =
        &[("min_count", Limit::Lower), ("max_count", Limit::Upper)];
}

impl BlobCountStep {
    pub(in crate::inspect) fn check(&self, checker: &mut Checker) {
        checker.counts(self.min_count, self.max_count);
    }

    pub fn params(&self) -> BlobParams {
        BlobParams {
            dark: self.dark,
            min_area_px: self.min_area_px,
            min_count: self.min_count,
            max_count: self.max_count,
        }
    }
}
