//! Preprocessing of a located region before the checks: contrast equalisation of the L*a*b
//! lightness (CLAHE, which leaves the colours alone) and a median filter against sensor noise
//! and specks.

use opencv::core::{Mat, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

#[derive(Debug, Clone, Copy, PartialEq)]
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
    fn checked(&self) -> Result<(), VisionError> {
        if let Some(clahe) = self.clahe {
            if !(0.1..=40.0).contains(&clahe.clip_limit) {
                return Err(VisionError::out_of_range(
                    "clahe.clip_limit",
                    clahe.clip_limit,
                    "0.1 to 40",
                ));
            }
            if !(1..=64).contains(&clahe.tiles) {
                return Err(VisionError::out_of_range(
                    "clahe.tiles",
                    f64::from(clahe.tiles),
                    "1 to 64",
                ));
            }
        }
        if let Some(size) = self.median
            && !((3..=15).contains(&size) && size % 2 == 1)
        {
            return Err(VisionError::out_of_range(
                "median",
                f64::from(size),
                "an odd aperture from 3 to 15",
            ));
        }
        Ok(())
    }
}

/// The region preprocessed (a copy; 8-bit BGR or grey in, the same layout out).
pub fn preprocess(region: &Mat, params: &Preprocess) -> Result<Mat, VisionError> {
    params.checked()?;
    let mut current = region.try_clone()?;
    if let Some(clahe) = params.clahe {
        let mut equaliser =
            imgproc::create_clahe(clahe.clip_limit, Size::new(clahe.tiles, clahe.tiles))?;
        if current.channels() == 1 {
            let mut equalised = Mat::default();
            equaliser.apply(&current, &mut equalised)?;
            current = equalised;
        } else {
            let mut lab = Mat::default();
            imgproc::cvt_color(&current, &mut lab, imgproc::COLOR_BGR2Lab, 0)?;
            let mut channels = Vector::<Mat>::new();
            opencv::core::split(&lab, &mut channels)?;
            let mut lightness = Mat::default();
            equaliser.apply(&channels.get(0)?, &mut lightness)?;
            channels.set(0, lightness)?;
            opencv::core::merge(&channels, &mut lab)?;
            imgproc::cvt_color(&lab, &mut current, imgproc::COLOR_Lab2BGR, 0)?;
        }
    }
    if let Some(size) = params.median {
        let mut filtered = Mat::default();
        imgproc::median_blur(&current, &mut filtered, size)?;
        current = filtered;
    }
    Ok(current)
}
