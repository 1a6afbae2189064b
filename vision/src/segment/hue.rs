//! The hue plane of a region of interest and which of its pixels are chromatic.

use opencv::core::{self, CV_8UC3, Mat, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

/// Which pixels carry a meaningful hue. Dark or grey pixels have a hue that is mostly noise,
/// so they are never segmented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChromaThresholds {
    /// Minimum saturation (0..255).
    pub s_min: u8,
    /// Minimum value (brightness, 0..255).
    pub v_min: u8,
}

impl Default for ChromaThresholds {
    /// Saturation 60 separates coloured objects from white and grey surfaces even under a warm
    /// bulb (whose orange cast gives white walls a saturation of about 40..55 in the synthetic
    /// scene); value 12 keeps objects at 15 lx (values around 25..40) while dropping the
    /// near-black pixels whose hue is pure noise.
    fn default() -> Self {
        Self {
            s_min: 60,
            v_min: 12,
        }
    }
}

/// Hue and chromatic mask of a region of interest, both CV_8U of the ROI's size.
#[derive(Debug)]
pub struct HuePlane {
    /// OpenCV hue, 0..179.
    pub hue: Mat,
    /// 255 where the pixel is chromatic, 0 elsewhere.
    pub chromatic: Mat,
    /// The ROI in image coordinates.
    pub roi: Rect,
}

/// Checks that `roi` is a non-empty rectangle inside an image of `width` x `height`.
pub fn check_roi(roi: Rect, width: i32, height: i32) -> Result<(), VisionError> {
    let inside = roi.width > 0
        && roi.height > 0
        && roi.x >= 0
        && roi.y >= 0
        && i64::from(roi.x) + i64::from(roi.width) <= i64::from(width)
        && i64::from(roi.y) + i64::from(roi.height) <= i64::from(height);
    if inside {
        return Ok(());
    }
    Err(VisionError::RoiOutOfBounds {
        x: roi.x,
        y: roi.y,
        width: roi.width,
        height: roi.height,
        image_width: width,
        image_height: height,
    })
}

/// The part of `rect` inside a `width` x `height` image (empty when none is), computed in
/// 64 bits: a client's rectangle may reach to `i32::MAX`, where `x + width` overflows.
pub fn clip_to_image(rect: Rect, width: i32, height: i32) -> Rect {
    let clip = |start: i32, length: i32, limit: i32| {
        let from = i64::from(start).clamp(0, i64::from(limit));
        let to = (i64::from(start) + i64::from(length.max(0))).clamp(from, i64::from(limit));
        // Both within 0..=limit, so within i32.
        (from as i32, (to - from) as i32)
    };
    let (x, clipped_width) = clip(rect.x, rect.width, width);
    let (y, clipped_height) = clip(rect.y, rect.height, height);
    Rect::new(x, y, clipped_width, clipped_height)
}

/// Refuses anything but an 8-bit BGR image with `roi` inside it.
fn check_bgr_roi(image: &Mat, roi: Rect) -> Result<(), VisionError> {
    if image.typ() != CV_8UC3 {
        return Err(VisionError::UnsupportedImage {
            reason: format!("expected 8-bit BGR (CV_8UC3), got type {}", image.typ()),
        });
    }
    check_roi(roi, image.cols(), image.rows())
}

/// Rows per band of [`for_each_hsv_band`]: a band's HSV stays in the caches.
const BAND_ROWS: i32 = 32;

/// Calls `visit` with the ROI converted to 8-bit HSV, band by band from the top: each call
/// gets whole rows of interleaved pixels, `3 * roi.width` bytes a row. One buffer serves
/// every band, so the conversion neither allocates per call nor leaves the caches before the
/// caller reads it (a whole 1024x768 ROI is 2.4 MB, and its fresh pages cost more in faults
/// than the caller's pass over them). An error from `visit` stops the walk (a cancel).
pub(crate) fn for_each_hsv_band(
    image: &Mat,
    roi: Rect,
    mut visit: impl FnMut(&[u8]) -> Result<(), VisionError>,
) -> Result<(), VisionError> {
    check_bgr_roi(image, roi)?;
    let mut hsv = Mat::default();
    for top in (roi.y..roi.y + roi.height).step_by(BAND_ROWS as usize) {
        let rows = BAND_ROWS.min(roi.y + roi.height - top);
        let band = Rect::new(roi.x, top, roi.width, rows);
        imgproc::cvt_color(&Mat::roi(image, band)?, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
        visit(hsv.data_bytes()?)?;
    }
    Ok(())
}

/// Converts the ROI of an 8-bit BGR image to hue and its chromatic mask.
pub fn hue_plane(
    image: &Mat,
    roi: Rect,
    thresholds: ChromaThresholds,
) -> Result<HuePlane, VisionError> {
    check_bgr_roi(image, roi)?;
    let mut hsv = Mat::default();
    imgproc::cvt_color(&Mat::roi(image, roi)?, &mut hsv, imgproc::COLOR_BGR2HSV, 0)?;
    let mut chromatic = Mat::default();
    core::in_range(
        &hsv,
        &Scalar::new(
            0.0,
            f64::from(thresholds.s_min),
            f64::from(thresholds.v_min),
            0.0,
        ),
        &Scalar::new(255.0, 255.0, 255.0, 0.0),
        &mut chromatic,
    )?;
    let mut hue = Mat::default();
    core::extract_channel(&hsv, &mut hue, 0)?;
    Ok(HuePlane {
        hue,
        chromatic,
        roi,
    })
}
