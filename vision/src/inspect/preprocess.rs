//! Preprocessing of a located region before the checks: contrast equalisation of the L*a*b
//! lightness (CLAHE, which leaves the colours alone) and a median filter against sensor noise
//! and specks.

use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

/// CLAHE's contrast limit per tile, tiles per side, and the median aperture (odd): the
/// limits the run holds to and the task documents' parameter tables publish.
pub const CLIP_LIMIT: (f64, f64) = (0.1, 40.0);
pub const TILES: (i32, i32) = (1, 64);
pub const MEDIAN_APERTURE: (i32, i32) = (3, 15);

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clahe {
    /// Contrast limit per tile (OpenCV's clipLimit), [`CLIP_LIMIT`].
    pub clip_limit: f64,
    /// Tiles per side, [`TILES`].
    pub tiles: i32,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Preprocess {
    pub clahe: Option<Clahe>,
    /// Median filter aperture: odd, [`MEDIAN_APERTURE`].
    pub median: Option<i32>,
}

impl Preprocess {
    /// The first parameter outside its limits (the constants above, which the document
    /// check reads from the step kinds' tables).
    fn checked(&self) -> Result<(), VisionError> {
        let (low, high) = CLIP_LIMIT;
        let (fewest, most) = TILES;
        let (smallest, largest) = MEDIAN_APERTURE;
        if let Some(clahe) = self.clahe {
            if !(clahe.clip_limit.is_finite() && (low..=high).contains(&clahe.clip_limit)) {
                let allowed = format!("{low} to {high}");
                return Err(VisionError::out_of_range(
                    "clahe.clip_limit",
                    clahe.clip_limit,
                    allowed,
                ));
            }
            if !(fewest..=most).contains(&clahe.tiles) {
                let allowed = format!("{fewest} to {most}");
                return Err(VisionError::out_of_range(
                    "clahe.tiles",
                    f64::from(clahe.tiles),
                    allowed,
                ));
            }
        }
        if let Some(size) = self.median
            && !((smallest..=largest).contains(&size) && size % 2 == 1)
        {
            let allowed = format!("an odd aperture from {smallest} to {largest}");
            return Err(VisionError::out_of_range(
                "median",
                f64::from(size),
                allowed,
            ));
        }
        Ok(())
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
