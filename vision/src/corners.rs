//! What corner-based code shares: grey conversion and OpenCV's subpixel corner refinement with
//! the iteration limits both the chessboard and the stereo matcher use.

use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

/// The image as one 8-bit grey channel (a copy when it already is).
pub fn grey(image: &Mat) -> Result<Mat, VisionError> {
    if image.channels() == 1 {
        return Ok(image.try_clone()?);
    }
    let mut grey = Mat::default();
    imgproc::cvt_color(image, &mut grey, imgproc::COLOR_BGR2GRAY, 0)?;
    Ok(grey)
}

/// Moves each corner to its subpixel position within a (2 `half_window` + 1)² window.
pub(crate) fn refine_to_subpixel(
    grey: &Mat,
    corners: &mut Vector<Point2f>,
    half_window: i32,
) -> Result<(), VisionError> {
    imgproc::corner_sub_pix(
        grey,
        corners,
        Size::new(half_window, half_window),
        Size::new(-1, -1),
        TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            30,
            0.01,
        )?,
    )?;
    Ok(())
}
