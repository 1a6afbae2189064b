//! Drawing the assembly: the housing's pose on the fixture, anti-aliased shapes at subpixel
//! positions, the parts in their places, and the exposure with the light's gain, cast and
//! noise.

use nalgebra::{Point2, Rotation2, Vector2};
use opencv::core::{Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::*;
use rovis_vision::VisionError;

/// A housing pose: housing frame to image.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pose {
    pub(super) center: Vector2<f64>,
    pub(super) rotation: Rotation2<f64>,
}

impl Pose {
    pub(super) fn apply(&self, local: (f64, f64)) -> Point2<f64> {
        let moved = self.center + self.rotation * Vector2::new(local.0, local.1);
        Point2::new(moved.x, moved.y)
    }

    /// A part's pose on the housing.
    pub(super) fn then(&self, local: (f64, f64), angle_deg: f64) -> Pose {
        Pose {
            center: self.apply(local).coords,
            rotation: self.rotation * Rotation2::new(-angle_deg.to_radians()),
        }
    }

    pub(super) fn angle_deg(&self) -> f64 {
        -self.rotation.angle().to_degrees()
    }
}

/// Drawing with 4 fractional bits, so subpixel places are real.
pub(super) const SHIFT: i32 = 4;

pub(super) fn fixed(point: Point2<f64>) -> Point {
    let scale = f64::from(1 << SHIFT);
    Point::new(
        (point.x * scale).round() as i32,
        (point.y * scale).round() as i32,
    )
}

pub(super) fn polygon(
    canvas: &mut Mat,
    pose: &Pose,
    corners: &[(f64, f64)],
    colour: Scalar,
) -> Result<(), VisionError> {
    let points: Vector<Point> = corners
        .iter()
        .map(|corner| fixed(pose.apply(*corner)))
        .collect();
    imgproc::fill_convex_poly(canvas, &points, colour, imgproc::LINE_AA, SHIFT)?;
    Ok(())
}

pub(super) fn rectangle(
    canvas: &mut Mat,
    pose: &Pose,
    center: (f64, f64),
    size: (f64, f64),
    colour: Scalar,
) -> Result<(), VisionError> {
    let (half_w, half_h) = (size.0 / 2.0, size.1 / 2.0);
    polygon(
        canvas,
        pose,
        &[
            (center.0 - half_w, center.1 - half_h),
            (center.0 + half_w, center.1 - half_h),
            (center.0 + half_w, center.1 + half_h),
            (center.0 - half_w, center.1 + half_h),
        ],
        colour,
    )
}

pub(super) fn disc(
    canvas: &mut Mat,
    pose: &Pose,
    center: (f64, f64),
    radius: f64,
    colour: Scalar,
) -> Result<(), VisionError> {
    let scale = f64::from(1 << SHIFT);
    imgproc::circle(
        canvas,
        fixed(pose.apply(center)),
        (radius * scale).round() as i32,
        colour,
        imgproc::FILLED,
        imgproc::LINE_AA,
        SHIFT,
    )?;
    Ok(())
}

/// A part's pose from its placement; `None` when it is missing.
pub(super) fn place(housing: &Pose, nominal: (f64, f64), placement: Placement) -> Option<Pose> {
    match placement {
        Placement::Correct => Some(housing.then(nominal, 0.0)),
        Placement::Displaced(dx, dy) => Some(housing.then((nominal.0 + dx, nominal.1 + dy), 0.0)),
        Placement::Rotated(angle) => Some(housing.then(nominal, angle)),
        Placement::Missing => None,
    }
}

/// The light: per-channel gain (with a slight cast), then Gaussian noise, rounded to 8 bits.
pub(super) fn expose(
    canvas: &Mat,
    gain: f64,
    cast: [f64; 3],
    noise_sigma: f64,
    seed: u64,
) -> Result<Mat, VisionError> {
    let mut lit = Mat::default();
    opencv::core::multiply(
        canvas,
        &Scalar::new(gain * cast[0], gain * cast[1], gain * cast[2], 0.0),
        &mut lit,
        1.0,
        -1,
    )?;
    if noise_sigma <= 0.0 {
        return Ok(lit);
    }
    // Noise rows from a seeded generator: OpenCV's own RNG is global state.
    let normal = Normal::new(0.0, noise_sigma).map_err(|error| VisionError::UnsupportedImage {
        reason: format!("noise: {error}"),
    })?;
    let mut random = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x006e_6f69_7365);
    let size = Size::new(lit.cols(), lit.rows());
    let bytes = lit.data_bytes_mut()?;
    // A table of noise values reused with a random offset per row keeps 14 MP fast.
    let table: Vec<i16> = (0..65_536)
        .map(|_| normal.sample(&mut random).round() as i16)
        .collect();
    let row_bytes = (size.width * 3) as usize;
    for row in bytes.chunks_mut(row_bytes) {
        let offset = random.random_range(0..table.len());
        for (index, value) in row.iter_mut().enumerate() {
            let noise = table[(offset + index) % table.len()];
            *value = (i16::from(*value) + noise).clamp(0, 255) as u8;
        }
    }
    Ok(lit)
}
