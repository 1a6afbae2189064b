//! A pan-tilt head whose axes miss the optical centre, with exact truth: the calibration views
//! of a board standing in front of it at seeded head poses (corners with noise, or rendered),
//! and how far an estimated chain puts the camera from where it is over the head's range.
//!
//! FRIEND's Bumblebee sits on a bracket of its pan-tilt unit: the pan axis a few centimetres
//! behind the optical centre and beside it, the tilt axis below it, neither quite square to
//! the camera. [`PanTiltRig::standard`] is such a head.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rovis_vision::VisionError;
use rovis_vision::pan_tilt::calibrate::{PanTiltSample, PanTiltSetup};
use rovis_vision::pan_tilt::chain::{Axis, PanTiltChain};
use rovis_vision::pan_tilt::{PanTilt, PanTiltLimits};
use rovis_vision::stereo::calibration::ChessboardPattern;
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

use crate::hand_eye::{normal, render_board, seen_corners};

/// A head, its camera's eye, a board in front of it, and the truth about them.
#[derive(Debug, Clone)]
pub struct PanTiltRig {
    pub intrinsics: PinholeIntrinsics,
    pub pattern: ChessboardPattern,
    /// The true chain.
    pub truth: PanTiltChain,
    /// The board's true pose: `head_T_board`.
    pub board: Isometry3<f64>,
    /// Corner noise per coordinate, pixels.
    pub corner_px: f64,
    /// Where calibration views are taken: pans and tilts within these (degrees), the board
    /// kept wholly in view.
    pub pan_range_deg: f64,
    pub tilt_range_deg: f64,
}

/// One simulated view: what the calibration is given, and the board's true pose in the camera.
#[derive(Debug, Clone)]
pub struct PanTiltView {
    pub sample: PanTiltSample,
    pub camera_t_board: Isometry3<f64>,
}

impl PanTiltRig {
    /// The FRIEND head: the pan axis 6 cm behind and 1.5 cm left of the left eye, 0.8° off
    /// vertical; the tilt axis 4 cm below and 2 cm behind it, 0.5° off horizontal; a 9x6 board
    /// of 25 mm squares 0.65 m in front; views within ±16° of pan and ±12° of tilt.
    pub fn standard() -> Self {
        let off = |degrees: f64| degrees.to_radians().tan();
        PanTiltRig {
            intrinsics: crate::StereoRig::default().eye(),
            pattern: ChessboardPattern {
                columns: 9,
                rows: 6,
                square_m: 0.025,
            },
            truth: PanTiltChain {
                pan: Axis::new(
                    Vector3::new(off(0.8), 1.0, off(0.3)),
                    Vector3::new(-0.015, 0.0, -0.06),
                ),
                tilt: Axis::new(
                    Vector3::new(-1.0, off(0.2), off(0.5)),
                    Vector3::new(0.0, 0.04, -0.02),
                ),
            },
            // Facing the camera, its first corner up and left of the optical axis.
            board: Isometry3::from_parts(
                Translation3::new(-0.1, -0.0625, 0.65),
                UnitQuaternion::from_euler_angles(0.05, -0.04, 0.02),
            ),
            corner_px: 0.3,
            pan_range_deg: 16.0,
            tilt_range_deg: 12.0,
        }
    }

    /// What the calibration is told: the eye, the board, the corner noise.
    pub fn setup(&self) -> PanTiltSetup {
        PanTiltSetup {
            intrinsics: self.intrinsics.clone(),
            board_points: self.pattern.corner_positions(),
            corner_sigma_px: self.corner_px,
        }
    }

    /// `count` views at seeded poses in the rig's ranges, each seeing the whole board a margin
    /// inside the image.
    pub fn views(&self, count: usize, seed: u64) -> Result<Vec<PanTiltView>, VisionError> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let noise = normal("corner_px", self.corner_px)?;
        let points: Vec<Point3<f64>> = self.pattern.corner_positions();
        let mut views = Vec::with_capacity(count);
        let mut tries = 0;
        while views.len() < count {
            tries += 1;
            if tries > count * 100 {
                return Err(VisionError::DegenerateSamples {
                    reason: "the board leaves the view at most poses in the rig's ranges".into(),
                });
            }
            let pose = PanTilt {
                pan_deg: rng.random_range(-self.pan_range_deg..=self.pan_range_deg),
                tilt_deg: rng.random_range(-self.tilt_range_deg..=self.tilt_range_deg),
            };
            let camera_t_board = self.truth.head_t_camera(pose).inverse() * self.board;
            let exact = seen_corners(
                &self.intrinsics,
                &points,
                &camera_t_board,
                &normal("none", 0.0)?,
                &mut rng,
            );
            if !exact.iter().all(|pixel| self.inside(pixel, 20.0)) {
                continue;
            }
            let corners =
                seen_corners(&self.intrinsics, &points, &camera_t_board, &noise, &mut rng);
            views.push(PanTiltView {
                sample: PanTiltSample {
                    pose,
                    corners: Some(corners),
                },
                camera_t_board,
            });
        }
        Ok(views)
    }

    fn inside(&self, pixel: &Point2<f64>, margin: f64) -> bool {
        let (width, height) = (
            f64::from(self.intrinsics.width),
            f64::from(self.intrinsics.height),
        );
        (margin..width - margin).contains(&pixel.x) && (margin..height - margin).contains(&pixel.y)
    }

    /// A view as the camera captures it (grey, 8-bit, with sensor noise).
    pub fn render(
        &self,
        view: &PanTiltView,
        noise_grey: f64,
        seed: u64,
    ) -> Result<opencv::core::Mat, VisionError> {
        render_board(
            &self.intrinsics,
            &self.pattern,
            &view.camera_t_board,
            noise_grey,
            seed,
        )
    }

    /// How far `estimate` puts the camera from where it truly is at every pose of a grid over
    /// the simulated head's whole range (every 10° of pan and tilt): translation (mm) and
    /// rotation (degrees) of `truth⁻¹ · estimate` there.
    pub fn errors_over_range(&self, estimate: &PanTiltChain) -> Vec<(PanTilt, f64, f64)> {
        let limits = PanTiltLimits::SIMULATED_HEAD;
        let steps = |from: f64, to: f64| {
            (0..)
                .map(move |step| from + 10.0 * f64::from(step))
                .take_while(move |angle| *angle <= to)
        };
        steps(limits.min_pan_deg, limits.max_pan_deg)
            .flat_map(|pan_deg| {
                steps(limits.min_tilt_deg, limits.max_tilt_deg)
                    .map(move |tilt_deg| PanTilt { pan_deg, tilt_deg })
            })
            .map(|pose| {
                let difference =
                    self.truth.head_t_camera(pose).inverse() * estimate.head_t_camera(pose);
                (
                    pose,
                    difference.translation.vector.norm() * 1e3,
                    difference.rotation.angle().to_degrees(),
                )
            })
            .collect()
    }

    /// The worst of [`Self::errors_over_range`]: translation (mm), rotation (degrees).
    pub fn error_of(&self, estimate: &PanTiltChain) -> (f64, f64) {
        self.errors_over_range(estimate)
            .into_iter()
            .fold((0.0, 0.0), |(mm, deg), (_, m, d)| (mm.max(m), deg.max(d)))
    }
}
