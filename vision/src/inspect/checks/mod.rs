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
    /// How far inside the limits that decided the verdict its measurements lie ([`margin`]):
    /// at least 0 when it passed, at most 0 when it failed; `None` when no limit decided it
    /// (nothing measured, a part out of the image).
    pub margin: Option<f64>,
}

impl CheckOutcome {
    pub(crate) fn new(passed: bool, value: Option<f64>, reason: String) -> Self {
        Self {
            passed,
            value,
            reason,
            found: None,
            mask: None,
            margin: None,
        }
    }

    /// With the closest of `margins`: the limit the verdict came nearest to deciding otherwise.
    pub(crate) fn within(mut self, margins: impl IntoIterator<Item = f64>) -> Self {
        self.margin = margins.into_iter().reduce(f64::min);
        self
    }
}

/// Margins: how far a measurement lies inside the limit it is judged by, as a share of that
/// limit's scale, so that steps of every kind compare: 0 at the limit, negative outside; 1 in
/// the middle of a range, or at zero under an upper bound. A gate or a person reads a small
/// margin as "this verdict could flip with the next part's noise".
pub mod margin {
    /// Inside `min..=max`: the nearer end's distance over half the range.
    pub fn within(value: f64, min: f64, max: f64) -> f64 {
        let half = (max - min) / 2.0;
        let inside = (value - min).min(max - value);
        if half > 0.0 { inside / half } else { inside }
    }

    /// A count inside `min..=max`, in whole counts: how many more (or fewer) objects it takes
    /// to fail, 1 for an exact count met; outside, how many too many (or few), negated. A
    /// count is never "nearly" at its limit by noise smaller than one object.
    pub fn count_within(count: u32, min: u32, max: u32) -> f64 {
        let (count, min, max) = (f64::from(count), f64::from(min), f64::from(max));
        if count < min {
            count - min
        } else if count > max {
            max - count
        } else {
            (count - min).min(max - count) + 1.0
        }
    }

    /// Under an upper bound (`value <= max` passes).
    pub fn at_most(value: f64, max: f64) -> f64 {
        (max - value) / scale(max)
    }

    /// Over a lower bound (`value >= min` passes).
    pub fn at_least(value: f64, min: f64) -> f64 {
        (value - min) / scale(min)
    }

    /// A limit's magnitude, or 1 for a limit of zero (a count that must stay 0).
    fn scale(limit: f64) -> f64 {
        if limit.abs() > f64::EPSILON {
            limit.abs()
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod margin_tests {
    use super::margin::*;

    fn near(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn margins_are_shares_of_their_limits_and_counts_whole_objects() {
        assert!(near(within(300.0, 270.0, 320.0), 0.8));
        assert_eq!(within(270.0, 270.0, 320.0), 0.0);
        assert!(near(within(330.0, 270.0, 320.0), -0.4));
        assert_eq!(at_most(3.0, 4.0), 0.25);
        assert_eq!(at_most(5.0, 4.0), -0.25);
        assert_eq!(at_most(2.0, 0.0), -2.0, "a count that must stay 0");
        assert!(near(at_least(0.9, 0.6), 0.5));
        assert!(at_least(0.5, 0.6) < 0.0);
        assert_eq!(count_within(2, 2, 2), 1.0);
        assert_eq!(count_within(0, 0, 100), 1.0);
        assert_eq!(count_within(5, 0, 10), 6.0);
        assert_eq!(count_within(1, 2, 5), -1.0);
        assert_eq!(count_within(8, 2, 5), -3.0);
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
