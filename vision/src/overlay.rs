//! Pictures of results for people: the ROI with boxes, class labels and feature points.

use nalgebra::Point2;
use opencv::core::{Mat, Point, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;

/// One object to draw.
#[derive(Debug, Clone)]
pub struct OverlayItem {
    pub bbox: Rect,
    pub label: String,
    pub points: Vec<Point2<f64>>,
    /// Recognised objects are drawn in green, noise in grey.
    pub recognised: bool,
}

const RECOGNISED: Scalar = Scalar::new(40.0, 220.0, 40.0, 0.0);
const NOISE: Scalar = Scalar::new(160.0, 160.0, 160.0, 0.0);
const POINT: Scalar = Scalar::new(0.0, 0.0, 255.0, 0.0);

/// A copy of the ROI of `image` with `items` (in image coordinates) drawn on it.
pub fn draw_overlay(image: &Mat, roi: Rect, items: &[OverlayItem]) -> Result<Mat, VisionError> {
    let mut canvas = Mat::roi(image, roi)?.try_clone()?;
    let origin = Point::new(roi.x, roi.y);
    for item in items {
        let colour = if item.recognised { RECOGNISED } else { NOISE };
        let local = Rect::new(
            item.bbox.x - origin.x,
            item.bbox.y - origin.y,
            item.bbox.width,
            item.bbox.height,
        );
        imgproc::rectangle(&mut canvas, local, colour, 1, imgproc::LINE_AA, 0)?;
        let label_at = Point::new(local.x, (local.y - 4).max(10));
        imgproc::put_text(
            &mut canvas,
            &item.label,
            label_at,
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.4,
            colour,
            1,
            imgproc::LINE_AA,
            false,
        )?;
        for point in &item.points {
            // Drawn with 4 fractional bits so that subpixel positions show.
            let fixed =
                |value: f64, offset: i32| ((value - f64::from(offset)) * 16.0).round() as i32;
            let centre = Point::new(fixed(point.x, origin.x), fixed(point.y, origin.y));
            imgproc::circle(&mut canvas, centre, 3 * 16, POINT, 1, imgproc::LINE_AA, 4)?;
        }
    }
    Ok(canvas)
}
