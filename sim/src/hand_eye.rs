//! Hand-eye calibration views with exact truth: a chessboard fixed in the cell (or held by the
//! arm), a camera on the flange (or beside the arm) at a known mount, robot poses reported
//! with the robot's own error, and the board's corners as the camera sees them (projected
//! through its lens with corner noise) or rendered as an image for the corner finder.
//!
//! Views look at the board from a cone around its normal at varied distance and roll, as a
//! person teaching poses would; the seed decides everything, and the tests' and the
//! experiment's seeds are disjoint.

use nalgebra::{Isometry3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{CV_8UC1, Mat, Scalar, Size};
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rovis_vision::VisionError;
use rovis_vision::hand_eye::{HandEyeSample, HandEyeSetup, Mount};
use rovis_vision::stereo::calibration::ChessboardPattern;
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

/// How wrong the measurements are (one standard deviation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewNoise {
    /// Per corner coordinate, pixels.
    pub corner_px: f64,
    /// Per axis of the reported flange pose: metres and degrees.
    pub robot_m: f64,
    pub robot_deg: f64,
}

impl ViewNoise {
    /// A chessboard found to subpixel in a sharp view, and a good arm's pose accuracy.
    pub const TYPICAL: ViewNoise = ViewNoise {
        corner_px: 0.3,
        robot_m: 0.0001,
        robot_deg: 0.02,
    };
}

/// The calibration experiments' arguments `[SEEDS] [POSES]` (defaults 50 and 15), or the
/// message naming the one that is not a whole number.
pub fn seeds_and_poses(program: &str) -> Result<(usize, usize), String> {
    let mut arguments = std::env::args().skip(1);
    let mut parse = |default: usize, what: &str| match arguments.next() {
        None => Ok(default),
        Some(text) => text
            .parse::<usize>()
            .map_err(|error| format!("{program}: {what} must be a whole number: {error}")),
    };
    Ok((parse(50, "SEEDS")?, parse(15, "POSES")?))
}

/// The experiments' tally of a method's pose errors over seeds: translation (mm) and
/// rotation (degrees), printed as a Markdown row of means and maxima.
#[derive(Debug, Default)]
pub struct PoseErrors {
    millimetres: Vec<f64>,
    degrees: Vec<f64>,
}

impl PoseErrors {
    pub fn push(&mut self, (mm, deg): (f64, f64)) {
        self.millimetres.push(mm);
        self.degrees.push(deg);
    }

    /// `| name | mean mm | max mm | mean ° | max ° |`, or that the method failed on every
    /// seed.
    pub fn row(&self, name: &str) -> String {
        if self.millimetres.is_empty() {
            return format!("| {name} | failed on every seed | | | |");
        }
        let mean = |values: &[f64]| values.iter().sum::<f64>() / values.len() as f64;
        let max = |values: &[f64]| values.iter().copied().fold(0.0, f64::max);
        format!(
            "| {name} | {:.3} | {:.3} | {:.4} | {:.4} |",
            mean(&self.millimetres),
            max(&self.millimetres),
            mean(&self.degrees),
            max(&self.degrees)
        )
    }
}

/// A noise distribution; a negative or non-finite sigma is refused by name.
pub(crate) fn normal(name: &'static str, sigma: f64) -> Result<Normal<f64>, VisionError> {
    Normal::new(0.0, sigma)
        .map_err(|_| VisionError::out_of_range(name, sigma, "a finite standard deviation >= 0"))
}

/// A cell with a camera, a board and the truth about both.
#[derive(Debug, Clone)]
pub struct HandEyeRig {
    pub mount: Mount,
    pub intrinsics: PinholeIntrinsics,
    /// Inner corners per row and column, and the side of a square (metres).
    pub columns: u32,
    pub rows: u32,
    pub square_m: f64,
    /// The true mount: `flange_T_camera` (eye in hand) or `base_T_camera` (eye to hand).
    pub truth: Isometry3<f64>,
    /// The true board: `base_T_board` (eye in hand) or `flange_T_board` (eye to hand).
    pub board: Isometry3<f64>,
    pub noise: ViewNoise,
}

/// One simulated view.
#[derive(Debug, Clone)]
pub struct SimulatedView {
    /// What the calibration is given: the reported pose and the noisy corners.
    pub sample: HandEyeSample,
    /// The flange's true pose, and the board's true pose in the camera.
    pub true_base_t_flange: Isometry3<f64>,
    pub camera_t_board: Isometry3<f64>,
}

impl HandEyeRig {
    /// The synthetic Bumblebee's eye (with `distortion`) on a UR-10-like flange 12 cm out and turned, or
    /// fixed 0.6 m from the base; a 9x6 board of 25 mm squares.
    pub fn standard(mount: Mount, distortion: Vec<f64>) -> Self {
        HandEyeRig {
            mount,
            intrinsics: PinholeIntrinsics {
                distortion,
                ..crate::StereoRig::default().eye()
            },
            columns: 9,
            rows: 6,
            square_m: 0.025,
            truth: Isometry3::from_parts(
                Translation3::new(0.03, -0.05, 0.12),
                UnitQuaternion::from_euler_angles(0.2, -0.1, 1.2),
            ),
            board: Isometry3::from_parts(
                Translation3::new(0.6, 0.1, 0.05),
                UnitQuaternion::from_euler_angles(3.0, 0.1, 0.4),
            ),
            noise: ViewNoise::TYPICAL,
        }
    }

    /// The board as the corner finder knows it.
    pub fn pattern(&self) -> ChessboardPattern {
        ChessboardPattern {
            columns: self.columns,
            rows: self.rows,
            square_m: self.square_m,
        }
    }

    /// The inner corners on the board, row by row (OpenCV's order), metres.
    pub fn board_points(&self) -> Vec<Point3<f64>> {
        self.pattern().corner_positions()
    }

    /// How far `estimate` of the mount is from the truth: translation (mm) and rotation
    /// (degrees) of `truth⁻¹ · estimate`.
    pub fn error_of(&self, estimate: &Isometry3<f64>) -> (f64, f64) {
        let difference = self.truth.inverse() * estimate;
        (
            difference.translation.vector.norm() * 1e3,
            difference.rotation.angle().to_degrees(),
        )
    }

    /// What the calibration is told: the intrinsics, the board and the stated accuracies.
    pub fn setup(&self) -> HandEyeSetup {
        HandEyeSetup {
            mount: self.mount,
            intrinsics: self.intrinsics.clone(),
            board_points: self.board_points(),
            corner_sigma_px: self.noise.corner_px,
            robot_sigma_m: self.noise.robot_m,
            robot_sigma_rad: self.noise.robot_deg.to_radians(),
        }
    }

    fn centre(&self) -> Point3<f64> {
        Point3::new(
            f64::from(self.columns - 1) * self.square_m / 2.0,
            f64::from(self.rows - 1) * self.square_m / 2.0,
            0.0,
        )
    }

    /// A camera pose in the board's frame: from 0.45 to 0.6 m, within 35° of the board's
    /// normal (on its -z side), aimed near its centre and rolled up to ±69° (beyond a
    /// quarter turn a chessboard's corners are found in the other order).
    fn board_t_camera(&self, rng: &mut Xoshiro256PlusPlus) -> Isometry3<f64> {
        let distance = rng.random_range(0.45..0.6);
        let tilt = rng.random_range(0.0..35.0_f64).to_radians();
        let heading = rng.random_range(0.0..std::f64::consts::TAU);
        let direction = Vector3::new(
            tilt.sin() * heading.cos(),
            tilt.sin() * heading.sin(),
            -tilt.cos(),
        );
        let eye = self.centre() + direction * distance;
        // Not every view aims at one point: optical axes through a common point leave the
        // mount's rotation about it poorly determined.
        let aim = self.centre()
            + Vector3::new(
                rng.random_range(-0.04..0.04),
                rng.random_range(-0.03..0.03),
                0.0,
            );
        let z = (aim - eye).normalize();
        let roll = rng.random_range(-1.2..1.2_f64);
        let up = Vector3::new(roll.sin(), roll.cos(), 0.0);
        let x = up.cross(&z).normalize();
        let y = z.cross(&x);
        let rotation = Rotation3::from_basis_unchecked(&[x, y, z]);
        Isometry3::from_parts(
            Translation3::from(eye.coords),
            UnitQuaternion::from_rotation_matrix(&rotation),
        )
    }

    /// `count` views, seeded: the corners projected through the lens with corner noise, the
    /// flange's pose reported with the robot's error.
    pub fn views(&self, count: usize, seed: u64) -> Result<Vec<SimulatedView>, VisionError> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let corner = normal("corner_px", self.noise.corner_px)?;
        let metres = normal("robot_m", self.noise.robot_m)?;
        let radians = normal("robot_deg", self.noise.robot_deg.to_radians())?;
        let points = self.board_points();
        Ok((0..count)
            .map(|_| {
                let board_t_camera = self.board_t_camera(&mut rng);
                let camera_t_board = board_t_camera.inverse();
                let true_base_t_flange = match self.mount {
                    // base_T_board · board_T_camera = base_T_flange · flange_T_camera.
                    Mount::EyeInHand => self.board * board_t_camera * self.truth.inverse(),
                    // base_T_camera · camera_T_board = base_T_flange · flange_T_board.
                    Mount::EyeToHand => self.truth * camera_t_board * self.board.inverse(),
                };
                let mut draw = |normal: &Normal<f64>| {
                    Vector3::new(
                        normal.sample(&mut rng),
                        normal.sample(&mut rng),
                        normal.sample(&mut rng),
                    )
                };
                let error = Isometry3::from_parts(
                    Translation3::from(draw(&metres)),
                    UnitQuaternion::from_scaled_axis(draw(&radians)),
                );
                let corners = seen_corners(
                    &self.intrinsics,
                    &points,
                    &camera_t_board,
                    &corner,
                    &mut rng,
                );
                SimulatedView {
                    sample: HandEyeSample {
                        base_t_flange: true_base_t_flange * error,
                        corners: Some(corners),
                    },
                    true_base_t_flange,
                    camera_t_board,
                }
            })
            .collect())
    }

    /// The view as the camera would capture it: [`render_board`] with this rig's eye and board.
    pub fn render(
        &self,
        camera_t_board: &Isometry3<f64>,
        noise_grey: f64,
        seed: u64,
    ) -> Result<Mat, VisionError> {
        render_board(
            &self.intrinsics,
            &self.pattern(),
            camera_t_board,
            noise_grey,
            seed,
        )
    }
}

/// The board's corners as a camera finds them: projected through its lens, with `noise` per
/// coordinate (NaN for a corner behind the camera).
pub(crate) fn seen_corners(
    intrinsics: &PinholeIntrinsics,
    points: &[Point3<f64>],
    camera_t_board: &Isometry3<f64>,
    noise: &Normal<f64>,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<Point2<f64>> {
    points
        .iter()
        .map(|point| {
            let pixel = intrinsics
                .project(&(camera_t_board * point).coords)
                .unwrap_or(Point2::new(f64::NAN, f64::NAN));
            Point2::new(pixel.x + noise.sample(rng), pixel.y + noise.sample(rng))
        })
        .collect()
}

/// The view as the camera would capture it (grey, 8-bit): the board with a one-square
/// white margin on a darker background, rendered at twice the resolution and averaged down
/// (no aliasing on the squares' edges), with sensor noise of `noise_grey` levels. The lens
/// is taken as distortion-free here (a projective warp renders it).
pub fn render_board(
    intrinsics: &PinholeIntrinsics,
    pattern: &ChessboardPattern,
    camera_t_board: &Isometry3<f64>,
    noise_grey: f64,
    seed: u64,
) -> Result<Mat, VisionError> {
    const TEXTURE_PX_PER_M: f64 = 4000.0;
    let margin = pattern.square_m * 2.0;
    let width_m = f64::from(pattern.columns - 1) * pattern.square_m + 2.0 * margin;
    let height_m = f64::from(pattern.rows - 1) * pattern.square_m + 2.0 * margin;
    let (texture_width, texture_height) = (
        (width_m * TEXTURE_PX_PER_M) as i32,
        (height_m * TEXTURE_PX_PER_M) as i32,
    );
    // Texture pixel (a, b) is the board's point (a / ppm - margin, b / ppm - margin).
    let mut texture = Mat::new_rows_cols_with_default(
        texture_height,
        texture_width,
        CV_8UC1,
        Scalar::all(235.0),
    )?;
    for b in 0..texture_height {
        let y = f64::from(b) / TEXTURE_PX_PER_M - margin;
        let row = texture.at_row_mut::<u8>(b)?;
        for (a, value) in row.iter_mut().enumerate() {
            let x = a as f64 / TEXTURE_PX_PER_M - margin;
            // Squares span one side beyond the outer inner corners.
            let (i, j) = (
                (x / pattern.square_m + 1.0).floor(),
                (y / pattern.square_m + 1.0).floor(),
            );
            let inside = (0.0..=f64::from(pattern.columns)).contains(&i)
                && (0.0..=f64::from(pattern.rows)).contains(&j);
            if inside && (i + j) as i64 % 2 == 0 {
                *value = 25;
            }
        }
    }
    let k = intrinsics;
    // Twice the resolution: pixel u there is at 2u + 0.5 of the image.
    let camera = nalgebra::Matrix3::new(
        2.0 * k.fx,
        0.0,
        2.0 * k.cx + 0.5,
        0.0,
        2.0 * k.fy,
        2.0 * k.cy + 0.5,
        0.0,
        0.0,
        1.0,
    );
    let rotation = camera_t_board.rotation.to_rotation_matrix();
    let t = camera_t_board.translation.vector;
    let plane = nalgebra::Matrix3::from_columns(&[
        rotation.matrix().column(0).into_owned(),
        rotation.matrix().column(1).into_owned(),
        t,
    ]);
    let scale = nalgebra::Matrix3::new(
        1.0 / TEXTURE_PX_PER_M,
        0.0,
        -margin,
        0.0,
        1.0 / TEXTURE_PX_PER_M,
        -margin,
        0.0,
        0.0,
        1.0,
    );
    let homography = camera * plane * scale;
    let mut large = Mat::default();
    opencv::imgproc::warp_perspective(
        &texture,
        &mut large,
        &rovis_vision::stereo::camera_model::to_opencv(&homography)?,
        Size::new(2 * k.width as i32, 2 * k.height as i32),
        opencv::imgproc::INTER_LINEAR,
        opencv::core::BORDER_CONSTANT,
        Scalar::all(90.0),
    )?;
    let mut image = Mat::default();
    opencv::imgproc::resize(
        &large,
        &mut image,
        Size::new(k.width as i32, k.height as i32),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )?;
    if noise_grey > 0.0 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let normal = normal("noise_grey", noise_grey)?;
        for row in 0..image.rows() {
            for value in image.at_row_mut::<u8>(row)? {
                *value = (f64::from(*value) + normal.sample(&mut rng)).clamp(0.0, 255.0) as u8;
            }
        }
    }
    Ok(image)
}
