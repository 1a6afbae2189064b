//! Hand-eye calibration: where a camera sits on a robot (eye in hand: `flange_T_camera`) or
//! where it stands beside one (eye to hand: `base_T_camera`), from views of a calibration board
//! at several robot poses.
//!
//! Transforms are named by direction: `a_T_b` maps coordinates in frame `b` to frame `a`
//! (`base_T_flange * p_flange = p_base`), in code `a_t_b`. Both mounts are one problem: the
//! board's pose in the camera at view k is `camera_T_board_k = X⁻¹ · A_k · B` with the unknown
//! mount `X` and the unknown, fixed board `B` (`base_T_board` for an arm-carried camera,
//! `flange_T_board` for a board the arm holds), and `A_k` the robot's pose (`flange_T_base_k`
//! or `base_T_flange_k`). OpenCV's `calibrateHandEye` gives the first estimate from the board
//! poses alone; a joint refinement of `X` and `B` on the corners' reprojection error then uses
//! every corner of every view, which is what makes it better than any closed form on noisy
//! views; its Jacobian gives the covariance.
//!
//! The pose set is checked before any solve ([`diversity`]): the closed forms need rotations
//! about at least two different axes, and a set without them gives a confident wrong answer
//! rather than an error.

pub mod diversity;
pub mod poses;
mod refine;
pub mod ros;

use nalgebra::{Isometry3, Matrix6, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2d, Point3d, Vector};
use opencv::prelude::*;

use crate::VisionError;
use crate::stereo::calibration::{ChessboardPattern, find_corners};
use crate::stereo::camera_model::{PinholeIntrinsics, from_opencv, to_opencv};

/// Where the camera is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mount {
    /// On the robot's flange (the inspection paper's UR-10): the answer is `flange_T_camera`.
    EyeInHand,
    /// Fixed beside the robot, the board on the flange: the answer is `base_T_camera`.
    EyeToHand,
}

/// OpenCV's closed-form hand-eye methods, all offered for comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClosedForm {
    Tsai,
    Park,
    Horaud,
    Andreff,
    Daniilidis,
}

impl ClosedForm {
    pub const ALL: [ClosedForm; 5] = [
        ClosedForm::Tsai,
        ClosedForm::Park,
        ClosedForm::Horaud,
        ClosedForm::Andreff,
        ClosedForm::Daniilidis,
    ];

    fn opencv(self) -> calib3d::HandEyeCalibrationMethod {
        match self {
            ClosedForm::Tsai => calib3d::HandEyeCalibrationMethod::CALIB_HAND_EYE_TSAI,
            ClosedForm::Park => calib3d::HandEyeCalibrationMethod::CALIB_HAND_EYE_PARK,
            ClosedForm::Horaud => calib3d::HandEyeCalibrationMethod::CALIB_HAND_EYE_HORAUD,
            ClosedForm::Andreff => calib3d::HandEyeCalibrationMethod::CALIB_HAND_EYE_ANDREFF,
            ClosedForm::Daniilidis => calib3d::HandEyeCalibrationMethod::CALIB_HAND_EYE_DANIILIDIS,
        }
    }
}

/// One view: the robot's pose as its controller reports it, and the board's corners as found.
#[derive(Debug, Clone)]
pub struct HandEyeSample {
    /// The flange in the robot's base frame when the view was taken.
    pub base_t_flange: Isometry3<f64>,
    /// The board's inner corners, in the board's order, in (distorted) pixels; `None` when the
    /// board was not found in the view.
    pub corners: Option<Vec<Point2<f64>>>,
}

/// The result: the mount, the board's fixed pose, their uncertainty and each view's fit.
#[derive(Debug, Clone)]
pub struct HandEyeCalibration {
    pub mount: Mount,
    /// `flange_T_camera` (eye in hand) or `base_T_camera` (eye to hand).
    pub transform: Isometry3<f64>,
    /// `base_T_board` (eye in hand) or `flange_T_board` (eye to hand).
    pub board: Isometry3<f64>,
    /// Covariance of `transform` as a perturbation on its right: rotation vector (rad), then
    /// translation (m), in the transform's own (camera) axes.
    pub covariance: Matrix6<f64>,
    /// Each view's corner reprojection error (RMS, pixels), in the samples' order: a view far
    /// above the others is a bad sample (a wrong robot pose, a blurred board).
    pub sample_rms_px: Vec<f64>,
    /// Over all corners of all views.
    pub rms_px: f64,
}

impl HandEyeCalibration {
    /// One standard deviation of the transform's rotation (rad, the largest axis) and
    /// translation (m, the largest axis).
    pub fn sigma(&self) -> (f64, f64) {
        sigma(&self.covariance)
    }
}

/// One standard deviation of a transform's rotation (rad) and translation (m), the largest
/// axis of each, from its covariance (rotation vector, then translation).
pub fn sigma(covariance: &Matrix6<f64>) -> (f64, f64) {
    let largest = |from: usize| {
        (from..from + 3)
            .map(|axis| covariance[(axis, axis)].max(0.0).sqrt())
            .fold(0.0, f64::max)
    };
    (largest(0), largest(3))
}

/// What the views are of: the camera's intrinsics, the board's corners on the board (metres,
/// the board's frame, in the order the corners are found), and how far each measurement can
/// be trusted.
#[derive(Debug, Clone)]
pub struct HandEyeSetup {
    pub mount: Mount,
    pub intrinsics: PinholeIntrinsics,
    pub board_points: Vec<Point3<f64>>,
    /// How well a corner is found (one standard deviation per coordinate, pixels; 0.3 for a
    /// chessboard refined to subpixel in a sharp view).
    pub corner_sigma_px: f64,
    /// How well the robot knows its flange's pose (one standard deviation per axis: metres
    /// and radians; a good arm: 0.1 mm and 0.02°). A head's encoders go here too.
    pub robot_sigma_m: f64,
    pub robot_sigma_rad: f64,
}

/// A view ready to solve: the robot's `A_k`, the board's pose in the camera by PnP, and the
/// corners as found (the refinement projects through the lens model itself rather than
/// undistort the corners, whose iterative inverse is off by tenths of a pixel at the edges).
#[derive(Debug, Clone)]
struct View {
    robot: Isometry3<f64>,
    camera_t_board: Isometry3<f64>,
    corners: Vec<Point2<f64>>,
}

/// Calibrates from `samples`: checks each sample and the pose set first (every problem names
/// its sample), then solves in closed form (Tsai and Park, the better fit kept) and refines.
pub fn calibrate(
    setup: &HandEyeSetup,
    samples: &[HandEyeSample],
) -> Result<HandEyeCalibration, VisionError> {
    let views = prepare(setup, samples)?;
    let first = [ClosedForm::Park, ClosedForm::Tsai]
        .into_iter()
        .map(|method| closed_form_views(&views, method))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .map(|transform| {
            let board = board_pose(&views, &transform);
            let cost = refine::cost(setup, &views, &transform, &board);
            (transform, board, cost)
        })
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .ok_or_else(|| VisionError::DegenerateSamples {
            reason: "no closed-form estimate".into(),
        })?;
    refine::refine(setup, &views, first.0, first.1)
}

/// OpenCV's closed form `method` on `samples`, checked as [`calibrate`] checks them: the
/// comparison the accuracy experiment makes.
pub fn closed_form(
    setup: &HandEyeSetup,
    samples: &[HandEyeSample],
    method: ClosedForm,
) -> Result<Isometry3<f64>, VisionError> {
    closed_form_views(&prepare(setup, samples)?, method)
}

/// Most views one calibration takes: the refinement's Jacobian is dense, its size views times
/// corners times (12 + 6 per view); these bounds keep it under about 60 MB.
pub const MAX_VIEWS: usize = 60;
/// Most corners of all views together.
pub const MAX_CORNERS: usize = 10_000;

fn prepare(setup: &HandEyeSetup, samples: &[HandEyeSample]) -> Result<Vec<View>, VisionError> {
    check_size(samples.len(), &setup.board_points)?;
    for (index, sample) in samples.iter().enumerate() {
        poses::check(&sample.base_t_flange).map_err(|reason| VisionError::InvalidSample {
            index,
            reason: format!("base_T_flange {reason}"),
        })?;
        checked_corners(index, sample.corners.as_deref(), &setup.board_points)?;
    }
    let robots: Vec<Isometry3<f64>> = samples
        .iter()
        .map(|sample| match setup.mount {
            Mount::EyeInHand => sample.base_t_flange.inverse(),
            Mount::EyeToHand => sample.base_t_flange,
        })
        .collect();
    diversity::check(&robots)?;
    samples
        .iter()
        .zip(robots)
        .map(|(sample, robot)| {
            let corners = sample.corners.as_deref().unwrap_or_default();
            Ok(View {
                robot,
                camera_t_board: board_in_camera(&setup.intrinsics, &setup.board_points, corners)?,
                corners: corners.to_vec(),
            })
        })
        .collect()
}

/// A calibration's size within what its refinement's dense Jacobian can afford: at most
/// [`MAX_VIEWS`] views and [`MAX_CORNERS`] corners; a board of at least 4 corners.
pub(crate) fn check_size(views: usize, board_points: &[Point3<f64>]) -> Result<(), VisionError> {
    if views > MAX_VIEWS {
        return Err(VisionError::out_of_range(
            "samples",
            views as f64,
            format!("at most {MAX_VIEWS} views (15 to 30 well spread ones are plenty)"),
        ));
    }
    let corners = views * board_points.len();
    if corners > MAX_CORNERS {
        return Err(VisionError::out_of_range(
            "samples",
            corners as f64,
            format!(
                "at most {MAX_CORNERS} corners over all views ({} per view here): use fewer views or a board with fewer corners",
                board_points.len()
            ),
        ));
    }
    if board_points.len() < 4 {
        return Err(VisionError::out_of_range(
            "board_points",
            board_points.len() as f64,
            "at least 4 corners",
        ));
    }
    Ok(())
}

/// Sample `index`'s corners when they are all of the board's, each a finite pixel; else why
/// not, naming the sample.
pub(crate) fn checked_corners<'a>(
    index: usize,
    corners: Option<&'a [Point2<f64>]>,
    board_points: &[Point3<f64>],
) -> Result<&'a [Point2<f64>], VisionError> {
    match corners {
        None => Err(VisionError::InvalidSample {
            index,
            reason: "the board was not found in this view".into(),
        }),
        Some(corners) if corners.len() != board_points.len() => Err(VisionError::InvalidSample {
            index,
            reason: format!(
                "{} corners, the board has {}",
                corners.len(),
                board_points.len()
            ),
        }),
        Some(corners)
            if corners
                .iter()
                .any(|c| !(c.x.is_finite() && c.y.is_finite())) =>
        {
            Err(VisionError::InvalidSample {
                index,
                reason: "a corner is not a finite pixel position".into(),
            })
        }
        Some(corners) => Ok(corners),
    }
}

/// The board's inner corners in one view (pixels, refined to subpixel, OpenCV's order) as a
/// sample takes them; `None` when the whole board is not found.
pub fn board_corners(
    image: &Mat,
    pattern: &ChessboardPattern,
) -> Result<Option<Vec<Point2<f64>>>, VisionError> {
    Ok(find_corners(image, pattern)?.map(|found| {
        found
            .iter()
            .map(|corner| Point2::new(f64::from(corner.x), f64::from(corner.y)))
            .collect()
    }))
}

/// The board's pose in the camera from one view's corners (OpenCV's iterative PnP).
pub(crate) fn board_in_camera(
    intrinsics: &PinholeIntrinsics,
    board_points: &[Point3<f64>],
    corners: &[Point2<f64>],
) -> Result<Isometry3<f64>, VisionError> {
    let object: Vector<Point3d> = board_points
        .iter()
        .map(|point| Point3d::new(point.x, point.y, point.z))
        .collect();
    let image: Vector<Point2d> = corners
        .iter()
        .map(|corner| Point2d::new(corner.x, corner.y))
        .collect();
    let camera_matrix = to_opencv(&intrinsics.camera_matrix())?;
    let distortion = Mat::from_slice(&intrinsics.distortion)?.try_clone()?;
    let (mut rvec, mut tvec) = (Mat::default(), Mat::default());
    calib3d::solve_pnp(
        &object,
        &image,
        &camera_matrix,
        &distortion,
        &mut rvec,
        &mut tvec,
        false,
        calib3d::SOLVEPNP_ITERATIVE,
    )?;
    Ok(Isometry3::from_parts(
        Translation3::from(from_opencv::<3, 1>(&tvec)?),
        UnitQuaternion::from_scaled_axis(from_opencv::<3, 1>(&rvec)?),
    ))
}

fn closed_form_views(views: &[View], method: ClosedForm) -> Result<Isometry3<f64>, VisionError> {
    // OpenCV's "gripper to base" is our A_k inverted (its formulation is the eye-in-hand one:
    // for an eye-to-hand camera it is given base-to-gripper, and answers base_T_camera).
    let rotation = |pose: &Isometry3<f64>| to_opencv(pose.rotation.to_rotation_matrix().matrix());
    let translation = |pose: &Isometry3<f64>| to_opencv(&pose.translation.vector);
    let mut robot_rotations = Vector::<Mat>::new();
    let mut robot_translations = Vector::<Mat>::new();
    let mut board_rotations = Vector::<Mat>::new();
    let mut board_translations = Vector::<Mat>::new();
    for view in views {
        let gripper_t_base = view.robot.inverse();
        robot_rotations.push(rotation(&gripper_t_base)?);
        robot_translations.push(translation(&gripper_t_base)?);
        board_rotations.push(rotation(&view.camera_t_board)?);
        board_translations.push(translation(&view.camera_t_board)?);
    }
    let (mut r, mut t) = (Mat::default(), Mat::default());
    calib3d::calibrate_hand_eye(
        &robot_rotations,
        &robot_translations,
        &board_rotations,
        &board_translations,
        &mut r,
        &mut t,
        method.opencv(),
    )?;
    let matrix = from_opencv::<3, 3>(&r)?;
    let translation = from_opencv::<3, 1>(&t)?;
    if !(matrix.iter().all(|value| value.is_finite())
        && translation.iter().all(|value| value.is_finite()))
    {
        return Err(VisionError::DegenerateSamples {
            reason: format!("OpenCV's {method:?} method gave no finite answer"),
        });
    }
    let rotation = UnitQuaternion::from_matrix(&matrix);
    Ok(Isometry3::from_parts(
        Translation3::from(translation),
        rotation,
    ))
}

/// The board's fixed pose given the mount: `B = A_k⁻¹ · X · camera_T_board_k` from each view,
/// averaged (translations by their mean, rotations by the normalised sum of quaternions turned
/// to one hemisphere).
fn board_pose(views: &[View], transform: &Isometry3<f64>) -> Isometry3<f64> {
    let estimates: Vec<Isometry3<f64>> = views
        .iter()
        .map(|view| view.robot.inverse() * transform * view.camera_t_board)
        .collect();
    let translation = estimates
        .iter()
        .map(|pose| pose.translation.vector)
        .sum::<Vector3<f64>>()
        / estimates.len() as f64;
    let reference = estimates[0].rotation;
    let sum = estimates
        .iter()
        .map(|pose| {
            let q = pose.rotation.into_inner();
            if q.dot(&reference.into_inner()) < 0.0 {
                -q
            } else {
                q
            }
        })
        .fold(nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0), |a, b| a + b);
    Isometry3::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_quaternion(sum),
    )
}
