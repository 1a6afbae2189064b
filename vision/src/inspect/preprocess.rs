//! Preprocessing of a located region before the checks: contrast equalisation of the L*a*b
//! lightness (CLAHE, which leaves the colours alone) and a median filter against sensor noise
//! and specks.

use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clahe {
    /// Contrast limit per tile (OpenCV's clipLimit), 0.1..40.
    pub clip_limit: f64,
    /// Tiles per side, 1..64.
    pub tiles: i32,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Preprocess {
    pub clahe: Option<Clahe>,
    /// Median filter aperture: odd, 3..15.
    pub median: Option<i32>,
}

impl Preprocess {
    /// Each parameter outside its limits, as (field, value, what is allowed): the one place
    /// these limits are written, for the task document's check and the run's alike.
    pub fn out_of_range(&self) -> Vec<(&'static str, f64, &'static str)> {
        let mut found = Vec::new();
        if let Some(clahe) = self.clahe {
            if !(clahe.clip_limit.is_finite() && (0.1..=40.0).contains(&clahe.clip_limit)) {
                found.push(("clahe.clip_limit", clahe.clip_limit, "0.1 to 40"));
            }
            if !(1..=64).contains(&clahe.tiles) {
                found.push(("clahe.tiles", f64::from(clahe.tiles), "1 to 64"));
            }
        }
        if let Some(size) = self.median
            && !((3..=15).contains(&size) && size % 2 == 1)
        {
            found.push(("median", f64::from(size), "an odd aperture from 3 to 15"));
        }
        found
    }

    fn checked(&self) -> Result<(), VisionError> {
        match self.out_of_range().first() {
            Some(&(field, value, allowed)) => Err(VisionError::out_of_range(field, value, allowed)),
            None => Ok(()),
        }
    }
}

/// The region preprocessed (a copy; 8-bit BGR or grey in, the same layout out).
pub fn preprocess(region: &Mat, params: &Preprocess) -> Result<Mat, VisionError> {
    params.checked()?;
    let equalised = params
        .clahe
        .map(|clahe| equalise(region, clahe))
        .transpose()?;
    let Some(size) = params.median else {
        return Ok(equalised.map_or_else(|| region.try_clone(), Ok)?);
    };
    let mut filtered = Mat::default();
    imgproc::median_blur(equalised.as_ref().unwrap_or(region), &mut filtered, size)?;
    Ok(filtered)
}

/// CLAHE on a grey region, or on the lightness of a colour one (taken out of the L*a*b*
/// image and put back in place, not split and merged with the colour planes).
fn equalise(region: &Mat, clahe: Clahe) -> Result<Mat, VisionError> {
    let mut equaliser =
        imgproc::create_clahe(clahe.clip_limit, Size::new(clahe.tiles, clahe.tiles))?;
    let mut equalised = Mat::default();
    if region.channels() == 1 {
        equaliser.apply(region, &mut equalised)?;
        return Ok(equalised);
    }
    let mut lab = Mat::default();
    imgproc::cvt_color(region, &mut lab, imgproc::COLOR_BGR2Lab, 0)?;
    let mut lightness = Mat::default();
    opencv::core::extract_channel(&lab, &mut lightness, 0)?;
    equaliser.apply(&lightness, &mut equalised)?;
    opencv::core::insert_channel(&equalised, &mut lab, 0)?;
    let mut bgr = Mat::default();
    imgproc::cvt_color(&lab, &mut bgr, imgproc::COLOR_Lab2BGR, 0)?;
    Ok(bgr)
}
