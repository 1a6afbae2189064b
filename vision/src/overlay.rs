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

/// What to draw of a container found in a frame.
#[derive(Debug, Clone)]
pub struct ContainerOverlay<'a> {
    /// The marker's outline in the frame.
    pub marker: [Point2<f64>; 4],
    /// The inliers' frame positions.
    pub inliers: &'a [Point2<f64>],
    /// The box's corners (see [`crate::container::box_roi::ProjectedBox::corners`]), when posed.
    pub box_corners: Option<&'a [Option<Point2<f64>>; 8]>,
    pub label: String,
}

const MARKER: Scalar = Scalar::new(40.0, 220.0, 40.0, 0.0);
const BOX: Scalar = Scalar::new(0.0, 210.0, 255.0, 0.0);

/// A copy of `image` with the marker's outline, its inliers and the container's box drawn.
pub fn draw_container(image: &Mat, found: &ContainerOverlay<'_>) -> Result<Mat, VisionError> {
    let mut canvas = image.try_clone()?;
    let fixed = |point: &Point2<f64>| {
        Point::new(
            (point.x * 16.0).round() as i32,
            (point.y * 16.0).round() as i32,
        )
    };
    for point in found.inliers {
        imgproc::circle(
            &mut canvas,
            fixed(point),
            2 * 16,
            POINT,
            1,
            imgproc::LINE_AA,
            4,
        )?;
    }
    if let Some(corners) = found.box_corners {
        for (from, to) in crate::container::box_roi::EDGES {
            if let (Some(from), Some(to)) = (&corners[from], &corners[to]) {
                imgproc::line(
                    &mut canvas,
                    fixed(from),
                    fixed(to),
                    BOX,
                    2,
                    imgproc::LINE_AA,
                    4,
                )?;
            }
        }
    }
    for index in 0..4 {
        let (from, to) = (&found.marker[index], &found.marker[(index + 1) % 4]);
        imgproc::line(
            &mut canvas,
            fixed(from),
            fixed(to),
            MARKER,
            2,
            imgproc::LINE_AA,
            4,
        )?;
    }
    let top = found
        .marker
        .iter()
        .map(|point| point.y)
        .fold(f64::MAX, f64::min);
    let left = found
        .marker
        .iter()
        .map(|point| point.x)
        .fold(f64::MAX, f64::min);
    imgproc::put_text(
        &mut canvas,
        &found.label,
        Point::new(left.max(0.0) as i32, (top - 6.0).max(14.0) as i32),
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.5,
        MARKER,
        1,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(canvas)
}

/// One step's verdict to draw.
#[derive(Debug, Clone)]
pub struct VerdictBox {
    pub region: Rect,
    pub label: String,
    pub passed: bool,
}

const PASSED: Scalar = Scalar::new(40.0, 200.0, 40.0, 0.0);
const FAILED: Scalar = Scalar::new(40.0, 40.0, 230.0, 0.0);

/// `image` scaled down to at most `max_width` pixels across, for pictures people look at
/// (overlays, thumbnails, the live view); `None` when it is no wider already, so a caller that
/// only reads it need not copy it.
pub fn scaled_down(image: &Mat, max_width: i32) -> Result<Option<Mat>, VisionError> {
    let scale = f64::from(max_width) / f64::from(image.cols().max(1));
    if scale >= 1.0 {
        return Ok(None);
    }
    let size = opencv::core::Size::new(
        ((f64::from(image.cols()) * scale).round() as i32).max(1),
        ((f64::from(image.rows()) * scale).round() as i32).max(1),
    );
    // Far down (a 480 px thumbnail of 14 MP), area averaging of the whole image costs tens of
    // milliseconds: pick pixels down to exactly twice the size first, so that the averaging
    // is OpenCV's fast 2x2 case (1.3 ms against 12.7 ms for the thumbnail of a 14 MP frame;
    // picking to any size that is not an exact multiple falls back to the slow general case).
    let mut picked = Mat::default();
    let source = if scale < 0.5 {
        imgproc::resize(
            image,
            &mut picked,
            opencv::core::Size::new(size.width * 2, size.height * 2),
            0.0,
            0.0,
            imgproc::INTER_NEAREST,
        )?;
        &picked
    } else {
        image
    };
    let mut canvas = Mat::default();
    imgproc::resize(source, &mut canvas, size, 0.0, 0.0, imgproc::INTER_AREA)?;
    Ok(Some(canvas))
}

/// `image` scaled down to at most `max_width` pixels across, with each step's region drawn in
/// green (passed) or red (failed) and labelled (an empty label: the box alone, for thumbnails).
pub fn draw_verdicts(
    image: &Mat,
    verdicts: &[VerdictBox],
    max_width: i32,
) -> Result<Mat, VisionError> {
    let scale = (f64::from(max_width) / f64::from(image.cols().max(1))).min(1.0);
    let mut canvas = match scaled_down(image, max_width)? {
        Some(smaller) => smaller,
        None => image.try_clone()?,
    };
    let scaled = |value: i32| (f64::from(value) * scale).round() as i32;
    for verdict in verdicts {
        let colour = if verdict.passed { PASSED } else { FAILED };
        let rect = Rect::new(
            scaled(verdict.region.x),
            scaled(verdict.region.y),
            scaled(verdict.region.width).max(1),
            scaled(verdict.region.height).max(1),
        );
        imgproc::rectangle(&mut canvas, rect, colour, 3, imgproc::LINE_AA, 0)?;
        if verdict.label.is_empty() {
            continue;
        }
        imgproc::put_text(
            &mut canvas,
            &verdict.label,
            Point::new(rect.x, (rect.y - 10).max(24)),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.9,
            colour,
            2,
            imgproc::LINE_AA,
            false,
        )?;
    }
    Ok(canvas)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{CV_8UC3, Vec3b};

    #[test]
    fn verdicts_are_drawn_at_their_scaled_place_on_thumbnails_and_overlays() {
        let image = Mat::new_rows_cols_with_default(3288, 4608, CV_8UC3, Scalar::all(128.0))
            .expect("image");
        let verdicts = [
            VerdictBox {
                region: Rect::new(960, 960, 960, 960),
                label: String::new(),
                passed: true,
            },
            VerdictBox {
                region: Rect::new(2880, 1920, 960, 960),
                label: "part FAIL".into(),
                passed: false,
            },
        ];
        for (width, height) in [(480, 343), (2304, 1644)] {
            let picture = draw_verdicts(&image, &verdicts, width).expect("draw");
            assert_eq!((picture.cols(), picture.rows()), (width, height));
            let scale = f64::from(width) / 4608.0;
            let at = |x: i32, y: i32| {
                *picture
                    .at_2d::<Vec3b>(
                        (f64::from(y) * scale).round() as i32,
                        (f64::from(x) * scale).round() as i32,
                    )
                    .expect("pixel")
            };
            // The boxes' left edges: green for the passed step, red for the failed one; the
            // grey inside the boxes is untouched.
            assert_eq!(at(960, 1400), Vec3b::from([40, 200, 40]), "{width}");
            assert_eq!(at(2880, 2400), Vec3b::from([40, 40, 230]), "{width}");
            assert_eq!(at(1400, 1400), Vec3b::from([128, 128, 128]), "{width}");
        }
    }

    /// A thumbnail keeps the picture's regions where they were, with their colours.
    #[test]
    fn thumbnails_of_14_mp_keep_regions_and_colours() {
        let mut image =
            Mat::new_rows_cols_with_default(3288, 4608, CV_8UC3, Scalar::all(0.0)).expect("image");
        let red = Vec3b::from([0, 0, 200]);
        let blue = Vec3b::from([200, 0, 0]);
        for row in 0..image.rows() {
            for col in 0..image.cols() {
                *image.at_2d_mut::<Vec3b>(row, col).expect("pixel") =
                    if col < 2304 { red } else { blue };
            }
        }
        let thumbnail = scaled_down(&image, 480).expect("scale").expect("smaller");
        assert_eq!((thumbnail.cols(), thumbnail.rows()), (480, 343));
        let at = |col: i32| *thumbnail.at_2d::<Vec3b>(171, col).expect("pixel");
        assert_eq!((at(0), at(238)), (red, red));
        assert_eq!((at(241), at(479)), (blue, blue));
    }
}
