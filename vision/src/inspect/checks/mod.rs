//! The inspection checks: each takes the image (or a located region of it) and its
//! parameters, measures one value and says whether it passes, and why not.
//!
//! Regions downstream of a fixture follow it: a [`Fixture`] (a template located in the frame)
//! maps places of the reference image (where the templates were cut) to the frame, so a part
//! that is fine but whose housing moved on the fixture still passes. Comparisons against a
//! template first scale the region's brightness to the template's, since the light varies.

use nalgebra::{Point2, Vector2};
use opencv::core::{Mat, Point, Rect, Scalar, no_array};
use opencv::imgproc;
use opencv::prelude::*;

use super::locate::Location;
use crate::VisionError;

mod blob_count;
mod circle;
mod color_diff;
mod height_range;
mod hue_segment;
mod position;

pub use blob_count::{BlobCountStep, BlobParams, blob_count};
pub use circle::{CircleParams, CircleReference, CircleStep, circle, circle_against};
pub use color_diff::{ColorDiffParams, ColorDiffStep, color_diff};
pub use height_range::{HeightParams, HeightRangeStep, height_range};
pub use hue_segment::{HueSegmentParams, HueSegmentStep, hue_segment};
pub use position::{Comparison, PositionParams, PositionStep, position};

/// What a check measured.
#[derive(Debug)]
pub struct CheckOutcome {
    pub passed: bool,
    /// The measured value (its meaning is the check's), `None` when nothing could be measured.
    pub value: Option<f64>,
    /// Why it failed, or what it saw when it passed.
    pub reason: String,
    /// Where a located part was found, for overlays.
    pub found: Option<Location>,
    /// The pixels the check flagged (color_diff's difference mask), for overlays.
    pub mask: Option<Mat>,
}

impl CheckOutcome {
    fn new(passed: bool, value: Option<f64>, reason: String) -> Self {
        Self {
            passed,
            value,
            reason,
            found: None,
            mask: None,
        }
    }
}

/// A located reference template: maps places of the reference image into the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixture {
    /// The template's centre in the reference image and in the frame.
    pub reference: Point2<f64>,
    pub found: Point2<f64>,
    /// Counter-clockwise on screen, degrees.
    pub angle_deg: f64,
}

impl Fixture {
    /// No fixture: reference places are frame places.
    pub const IDENTITY: Self = Self {
        reference: Point2::new(0.0, 0.0),
        found: Point2::new(0.0, 0.0),
        angle_deg: 0.0,
    };

    /// The fixture a template cut at `reference_rect` of the reference image gives, found at
    /// `location`.
    pub fn from_location(reference_rect: Rect, location: &Location) -> Self {
        Self {
            reference: rect_center(reference_rect),
            found: location.center,
            angle_deg: location.angle_deg,
        }
    }

    /// Where a point of the reference image is in the frame.
    pub fn map(&self, point: Point2<f64>) -> Point2<f64> {
        let (sin, cos) = self.angle_deg.to_radians().sin_cos();
        let relative = point - self.reference;
        // OpenCV's sense (y down): counter-clockwise on screen.
        self.found
            + Vector2::new(
                cos * relative.x + sin * relative.y,
                -sin * relative.x + cos * relative.y,
            )
    }

    /// The frame's content at a rectangle of the reference image, moved and turned with the
    /// fixture and resampled (bilinear) to the rectangle's size: what to compare with a template
    /// cut there, without the play's misalignment.
    pub fn warp(&self, image: &Mat, rect: Rect) -> Result<Mat, VisionError> {
        let (sin, cos) = self.angle_deg.to_radians().sin_cos();
        let origin = self.map(Point2::new(f64::from(rect.x), f64::from(rect.y)));
        // Template pixel (u, v) comes from frame point R (u, v) + origin.
        let transform = Mat::from_slice_2d(&[[cos, sin, origin.x], [-sin, cos, origin.y]])?;
        let mut warped = Mat::default();
        imgproc::warp_affine(
            image,
            &mut warped,
            &transform,
            opencv::core::Size::new(rect.width, rect.height),
            imgproc::INTER_LINEAR | imgproc::WARP_INVERSE_MAP,
            opencv::core::BORDER_REPLICATE,
            Scalar::default(),
        )?;
        Ok(warped)
    }

    /// A rectangle of the reference image moved (not turned: the play is a fraction of a
    /// degree) to where the fixture puts its centre.
    pub fn map_rect(&self, rect: Rect) -> Rect {
        let center = self.map(rect_center(rect));
        Rect::new(
            (center.x - f64::from(rect.width - 1) / 2.0).round() as i32,
            (center.y - f64::from(rect.height - 1) / 2.0).round() as i32,
            rect.width,
            rect.height,
        )
    }
}

fn rect_center(rect: Rect) -> Point2<f64> {
    Point2::new(
        f64::from(rect.x) + f64::from(rect.width - 1) / 2.0,
        f64::from(rect.y) + f64::from(rect.height - 1) / 2.0,
    )
}

/// The part of `image` under `rect`, refused when it reaches outside.
pub fn region(image: &Mat, rect: Rect) -> Result<Mat, VisionError> {
    crate::segment::check_roi(rect, image.cols(), image.rows())?;
    Ok(Mat::roi(image, rect)?.try_clone()?)
}

/// `region` with each channel scaled so its mean matches `template`'s.
fn gain_matched(region: &Mat, template: &Mat) -> Result<Mat, VisionError> {
    let (wanted, have) = (
        opencv::core::mean(template, &no_array())?,
        opencv::core::mean(region, &no_array())?,
    );
    let scale = |channel: usize| {
        if have[channel] > 1.0 {
            wanted[channel] / have[channel]
        } else {
            1.0
        }
    };
    let mut matched = Mat::default();
    opencv::core::multiply(
        region,
        &Scalar::new(scale(0), scale(1), scale(2), 0.0),
        &mut matched,
        1.0,
        -1,
    )?;
    Ok(matched)
}

/// One morphological operation with a `side` x `side` kernel of `shape`, zeros outside.
fn morphology(
    source: &Mat,
    target: &mut Mat,
    operation: i32,
    shape: i32,
    side: i32,
) -> Result<(), VisionError> {
    let kernel = imgproc::get_structuring_element(
        shape,
        opencv::core::Size::new(side, side),
        Point::new(-1, -1),
    )?;
    imgproc::morphology_ex(
        source,
        target,
        operation,
        &kernel,
        Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        Scalar::default(),
    )?;
    Ok(())
}
