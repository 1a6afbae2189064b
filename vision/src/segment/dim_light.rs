//! The closed loop's second attempt in candle light. At 15 lx an object's colour fades toward
//! the sensor's dark grey: a yellow bottle that reads (25, 36, 41) at 30 lx reads (24, 27, 30)
//! at 15 lx, a saturation of about 50, below the floor that keeps white walls out under a warm
//! bulb (60); one output level of noise then swings its hue by ten steps. Nothing in the ROI is
//! chromatic enough to be an object, so the loop has nothing to close on. A dim ROI where the
//! first attempt found nothing is therefore segmented again on its 5x5 mean (noise down
//! fivefold) with a lower saturation floor. A lower floor lets a dim wall's noise through in
//! blobs too, but they are ragged where an object is compact: the retry keeps only regions
//! whose interval is as certain as objects' are. A bright ROI keeps its empty answer.

use opencv::core::{self, Mat, Rect, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

/// When and how the closed loop tries again in dim light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DimLight {
    /// A ROI whose brightest channel averages below this level (0..255) counts as dim.
    pub max_level: u8,
    /// The saturation floor of the second attempt.
    pub s_min: u8,
    /// The second attempt keeps objects whose interval's uncertainty I is at most this.
    pub max_uncertainty: f64,
}

impl Default for DimLight {
    /// Chosen on the tuning layouts of the illumination experiment (seeds 1-5). A fridge ROI's
    /// brightest channel averages 29-36 at 15 lx, 37-47 at 30 lx and 49-64 at 60 lx, so the
    /// retry is for candle light up to about 30 lx. After the 5x5 mean at 15 lx the faded
    /// bottles' intervals have I = 0.31-0.38 at a floor of 36 (40 gives the same), the blobs of
    /// a bare wall 1.1 and more.
    fn default() -> Self {
        Self {
            max_level: 48,
            s_min: 36,
            max_uncertainty: 0.75,
        }
    }
}

impl DimLight {
    /// Whether the attempt keeps `candidate`: its interval is as certain as objects' are.
    pub fn holds(&self, candidate: &super::Candidate) -> bool {
        candidate
            .uncertainty
            .is_some_and(|uncertainty| uncertainty <= self.max_uncertainty)
    }
}

/// The side of the mean's window: a 3x3 mean left the faded bottles' intervals at I = 1.0-1.1,
/// as ragged as a wall's noise.
pub const SMOOTHING_KERNEL_PX: i32 = 5;

/// Whether the ROI of an 8-bit BGR image is dim: its brightest channel's mean is below
/// `max_level`.
pub fn is_dim(image: &Mat, roi: Rect, max_level: u8) -> Result<bool, VisionError> {
    let means = core::mean(&Mat::roi(image, roi)?, &core::no_array())?;
    Ok(means[0].max(means[1]).max(means[2]) < f64::from(max_level))
}

/// A copy of `image` whose ROI is replaced by its [`SMOOTHING_KERNEL_PX`] mean. The mean reads
/// beyond the ROI where the image has pixels, so the ROI's border is filtered like its inside.
pub fn smoothed(image: &Mat, roi: Rect) -> Result<Mat, VisionError> {
    let around = super::expand_within(roi, SMOOTHING_KERNEL_PX / 2, image.cols(), image.rows());
    let mut filtered = Mat::default();
    imgproc::blur(
        &Mat::roi(image, around)?,
        &mut filtered,
        Size::new(SMOOTHING_KERNEL_PX, SMOOTHING_KERNEL_PX),
        core::Point::new(-1, -1),
        core::BORDER_REPLICATE,
    )?;
    let inner = Rect::new(roi.x - around.x, roi.y - around.y, roi.width, roi.height);
    let mut copy = image.try_clone()?;
    let mut target = Mat::roi_mut(&mut copy, roi)?;
    Mat::roi(&filtered, inner)?.copy_to(&mut target)?;
    Ok(copy)
}
