//! Stereo calibration from chessboard pairs, as OpenCV's stereo_calib sample does it: corners
//! with subpixel refinement in each view, a shared focal-length model with the rational
//! distortion terms the sample uses, stereo calibration, then rectification and two checks of
//! the result (the epipolar error and the row error after rectification).

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Rect, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;

use crate::VisionError;
use crate::stereo::camera_model::{CameraCalibration, PinholeIntrinsics, StereoExtrinsics};

/// A chessboard: inner corners per row and per column, and the side of a square.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChessboardPattern {
    pub columns: u32,
    pub rows: u32,
    pub square_m: f64,
}

impl ChessboardPattern {
    fn check(&self) -> Result<(), VisionError> {
        if !(2..=100).contains(&self.columns) || !(2..=100).contains(&self.rows) {
            return Err(VisionError::out_of_range(
                "pattern",
                f64::from(self.columns.min(self.rows)),
                "2 to 100 inner corners each way",
            ));
        }
        if !(self.square_m > 0.0 && self.square_m <= 1.0) {
            return Err(VisionError::out_of_range(
                "square_m",
                self.square_m,
                "(0, 1] metres",
            ));
        }
        Ok(())
    }

    fn size(&self) -> Size {
        Size::new(self.columns as i32, self.rows as i32)
    }

    /// The corners on the board, row by row, in metres (z = 0).
    fn board_points(&self) -> Vector<Point3f> {
        self.corner_positions()
            .iter()
            .map(|point| Point3f::new(point.x as f32, point.y as f32, 0.0))
            .collect()
    }

    /// The inner corners on the board, row by row as OpenCV finds them, in metres (z = 0):
    /// what a view's corners are matched to.
    pub fn corner_positions(&self) -> Vec<nalgebra::Point3<f64>> {
        (0..self.rows)
            .flat_map(|row| {
                (0..self.columns).map(move |column| {
                    nalgebra::Point3::new(
                        f64::from(column) * self.square_m,
                        f64::from(row) * self.square_m,
                        0.0,
                    )
                })
            })
            .collect()
    }
}

/// The refined corners of one accepted pair.
#[derive(Debug, Clone)]
pub struct PairCorners {
    pub left: Vector<Point2f>,
    pub right: Vector<Point2f>,
}

/// The board's corners in one 8-bit view (grey or BGR), refined to subpixel; `None` when the
/// whole board is not found.
pub fn find_corners(
    image: &Mat,
    pattern: &ChessboardPattern,
) -> Result<Option<Vector<Point2f>>, VisionError> {
    pattern.check()?;
    let grey = crate::corners::grey(image)?;
    let mut corners = Vector::<Point2f>::new();
    let found = calib3d::find_chessboard_corners(
        &grey,
        pattern.size(),
        &mut corners,
        calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE,
    )?;
    if !found {
        return Ok(None);
    }
    crate::corners::refine_to_subpixel(&grey, &mut corners, 11)?;
    Ok(Some(corners))
}

/// Both views of a pair: the corners, or why the pair cannot be used.
pub fn examine_pair(
    left: &Mat,
    right: &Mat,
    pattern: &ChessboardPattern,
) -> Result<Result<PairCorners, String>, VisionError> {
    if left.size()? != right.size()? {
        return Ok(Err(format!(
            "the left image is {}x{} but the right one {}x{}",
            left.cols(),
            left.rows(),
            right.cols(),
            right.rows()
        )));
    }
    let board = format!("{}x{} chessboard", pattern.columns, pattern.rows);
    let Some(left_corners) = find_corners(left, pattern)? else {
        return Ok(Err(format!("no complete {board} in the left image")));
    };
    let Some(right_corners) = find_corners(right, pattern)? else {
        return Ok(Err(format!("no complete {board} in the right image")));
    };
    Ok(Ok(PairCorners {
        left: left_corners,
        right: right_corners,
    }))
}

/// Fewer accepted pairs than this do not determine a stereo calibration.
pub const MIN_PAIRS: usize = 3;

/// A stereo calibration with its quality.
#[derive(Debug, Clone)]
pub struct StereoCalibrationResult {
    pub calibration: CameraCalibration,
    /// RMS reprojection error over all corners of both views, in pixels.
    pub rms_px: f64,
    /// Per pair: the left and right views' RMS reprojection errors, in pixels.
    pub per_view_rms_px: Vec<(f64, f64)>,
    /// Mean distance of each corner from the epipolar line of its partner (undistorted
    /// pixels), OpenCV's sample's check.
    pub epipolar_error_px: f64,
    /// Mean row difference of corresponding corners after rectification, in pixels.
    pub rectified_row_error_px: f64,
}

/// Calibrates the rig from the accepted pairs (at least [`MIN_PAIRS`]).
pub fn calibrate_stereo(
    pairs: &[PairCorners],
    image_width: u32,
    image_height: u32,
    pattern: &ChessboardPattern,
    source: &str,
) -> Result<StereoCalibrationResult, VisionError> {
    pattern.check()?;
    if pairs.len() < MIN_PAIRS {
        return Err(VisionError::out_of_range(
            "pairs",
            pairs.len() as f64,
            format!("at least {MIN_PAIRS} pairs with the whole board in both views"),
        ));
    }
    let size = Size::new(image_width as i32, image_height as i32);
    let board = pattern.board_points();
    let object: Vector<Vector<Point3f>> = pairs.iter().map(|_| board.clone()).collect();
    let left: Vector<Vector<Point2f>> = pairs.iter().map(|pair| pair.left.clone()).collect();
    let right: Vector<Vector<Point2f>> = pairs.iter().map(|pair| pair.right.clone()).collect();
    let mut camera_left = calib3d::init_camera_matrix_2d(&object, &left, size, 0.0)?;
    let mut camera_right = calib3d::init_camera_matrix_2d(&object, &right, size, 0.0)?;
    let (mut distortion_left, mut distortion_right) = (Mat::default(), Mat::default());
    let (mut rotation, mut translation, mut essential, mut fundamental, mut per_view) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    // The sample's model: one focal length, no tangential terms, the rational radial model
    // with k3..k5 fixed (k1, k2, k6 free).
    let flags = calib3d::CALIB_FIX_ASPECT_RATIO
        | calib3d::CALIB_ZERO_TANGENT_DIST
        | calib3d::CALIB_USE_INTRINSIC_GUESS
        | calib3d::CALIB_SAME_FOCAL_LENGTH
        | calib3d::CALIB_RATIONAL_MODEL
        | calib3d::CALIB_FIX_K3
        | calib3d::CALIB_FIX_K4
        | calib3d::CALIB_FIX_K5;
    let rms_px = calib3d::stereo_calibrate_extended(
        &object,
        &left,
        &right,
        &mut camera_left,
        &mut distortion_left,
        &mut camera_right,
        &mut distortion_right,
        size,
        &mut rotation,
        &mut translation,
        &mut essential,
        &mut fundamental,
        &mut per_view,
        flags,
        TermCriteria::new(
            TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
            100,
            1e-5,
        )?,
    )?;
    let (mut r1, mut r2, mut p1, mut p2, mut q) = (
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
        Mat::default(),
    );
    calib3d::stereo_rectify(
        &camera_left,
        &distortion_left,
        &camera_right,
        &distortion_right,
        size,
        &rotation,
        &translation,
        &mut r1,
        &mut r2,
        &mut p1,
        &mut p2,
        &mut q,
        calib3d::CALIB_ZERO_DISPARITY,
        1.0,
        size,
        None::<&mut Rect>,
        None::<&mut Rect>,
    )?;
    let epipolar_error_px = epipolar_error(
        pairs,
        [&camera_left, &camera_right],
        [&distortion_left, &distortion_right],
        &fundamental,
    )?;
    let rectified_row_error_px = rectified_row_error(
        pairs,
        [&camera_left, &camera_right],
        [&distortion_left, &distortion_right],
        [&r1, &r2],
        [&p1, &p2],
    )?;
    let per_view_rms_px = (0..per_view.rows())
        .map(|row| {
            Ok((
                *per_view.at_2d::<f64>(row, 0)?,
                *per_view.at_2d::<f64>(row, 1)?,
            ))
        })
        .collect::<Result<Vec<_>, VisionError>>()?;
    let eye = |camera: &Mat, distortion: &Mat| -> Result<PinholeIntrinsics, VisionError> {
        Ok(PinholeIntrinsics {
            width: image_width,
            height: image_height,
            fx: *camera.at_2d::<f64>(0, 0)?,
            fy: *camera.at_2d::<f64>(1, 1)?,
            cx: *camera.at_2d::<f64>(0, 2)?,
            cy: *camera.at_2d::<f64>(1, 2)?,
            distortion: crate::stereo::camera_model::supported_distortion(
                distortion.data_typed::<f64>()?,
            )
            .map_err(|reason| VisionError::UnsupportedImage { reason })?,
        })
    };
    let calibration = CameraCalibration {
        left: eye(&camera_left, &distortion_left)?,
        stereo: Some(StereoExtrinsics {
            right: eye(&camera_right, &distortion_right)?,
            rotation: Matrix3::from_row_slice(rotation.data_typed::<f64>()?),
            translation: Vector3::from_row_slice(translation.data_typed::<f64>()?),
            rectification_left: Matrix3::from_row_slice(r1.data_typed::<f64>()?),
            rectification_right: Matrix3::from_row_slice(r2.data_typed::<f64>()?),
            projection_left: Matrix3x4::from_row_slice(p1.data_typed::<f64>()?),
            projection_right: Matrix3x4::from_row_slice(p2.data_typed::<f64>()?),
            disparity_to_depth: Matrix4::from_row_slice(q.data_typed::<f64>()?),
        }),
        rms_reprojection_error_px: rms_px,
        source: source.to_owned(),
    };
    Ok(StereoCalibrationResult {
        calibration,
        rms_px,
        per_view_rms_px,
        epipolar_error_px,
        rectified_row_error_px,
    })
}

/// Undistorted corners of one view (in pixels of its own camera matrix, or rectified when
/// `rectification` and `projection` are given).
fn undistorted(
    corners: &Vector<Point2f>,
    camera: &Mat,
    distortion: &Mat,
    rectification: &Mat,
    projection: &Mat,
) -> Result<Vector<Point2f>, VisionError> {
    let mut points = Vector::<Point2f>::new();
    calib3d::undistort_points(
        corners,
        &mut points,
        camera,
        distortion,
        rectification,
        projection,
    )?;
    Ok(points)
}

fn epipolar_error(
    pairs: &[PairCorners],
    cameras: [&Mat; 2],
    distortions: [&Mat; 2],
    fundamental: &Mat,
) -> Result<f64, VisionError> {
    let (mut total, mut count) = (0.0, 0usize);
    for pair in pairs {
        let views = [&pair.left, &pair.right];
        let mut points = Vec::new();
        let mut lines = Vec::new();
        for (index, corners) in views.iter().enumerate() {
            let undistorted = undistorted(
                corners,
                cameras[index],
                distortions[index],
                &Mat::default(),
                cameras[index],
            )?;
            let mut epilines = Vector::<opencv::core::Point3f>::new();
            calib3d::compute_correspond_epilines(
                &undistorted,
                index as i32 + 1,
                fundamental,
                &mut epilines,
            )?;
            points.push(undistorted);
            lines.push(epilines);
        }
        for corner in 0..points[0].len() {
            let (left, right) = (points[0].get(corner)?, points[1].get(corner)?);
            let (line_left, line_right) = (lines[0].get(corner)?, lines[1].get(corner)?);
            // Each corner against the line its partner casts.
            total += f64::from(
                (left.x * line_right.x + left.y * line_right.y + line_right.z).abs()
                    + (right.x * line_left.x + right.y * line_left.y + line_left.z).abs(),
            );
            count += 2;
        }
    }
    Ok(total / count.max(1) as f64)
}

fn rectified_row_error(
    pairs: &[PairCorners],
    cameras: [&Mat; 2],
    distortions: [&Mat; 2],
    rectifications: [&Mat; 2],
    projections: [&Mat; 2],
) -> Result<f64, VisionError> {
    let (mut total, mut count) = (0.0, 0usize);
    for pair in pairs {
        let left = undistorted(
            &pair.left,
            cameras[0],
            distortions[0],
            rectifications[0],
            projections[0],
        )?;
        let right = undistorted(
            &pair.right,
            cameras[1],
            distortions[1],
            rectifications[1],
            projections[1],
        )?;
        for (a, b) in left.iter().zip(right.iter()) {
            total += f64::from((a.y - b.y).abs());
            count += 1;
        }
    }
    Ok(total / count.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(name: &str) -> Mat {
        crate::test_support::opencv_sample(name, opencv::imgcodecs::IMREAD_GRAYSCALE)
    }

    const PATTERN: ChessboardPattern = ChessboardPattern {
        columns: 9,
        rows: 6,
        square_m: 0.025,
    };

    /// OpenCV's own stereo pairs (left01..14 without 10, 9x6 inner corners): every pair is
    /// usable, and the calibration reprojects and rectifies to well under a pixel.
    #[test]
    fn opencv_sample_pairs_calibrate_to_under_a_pixel() {
        let mut pairs = Vec::new();
        for index in (1..=14).filter(|index| *index != 10) {
            let left = sample(&format!("left{index:02}.jpg"));
            let right = sample(&format!("right{index:02}.jpg"));
            match examine_pair(&left, &right, &PATTERN).unwrap() {
                Ok(corners) => pairs.push(corners),
                Err(reason) => panic!("pair {index:02} rejected: {reason}"),
            }
        }
        assert_eq!(pairs.len(), 13);
        let result = calibrate_stereo(&pairs, 640, 480, &PATTERN, "opencv samples").unwrap();
        assert!(result.rms_px < 1.0, "RMS {}", result.rms_px);
        assert!(
            result.epipolar_error_px < 1.0,
            "epipolar {}",
            result.epipolar_error_px
        );
        assert!(
            result.rectified_row_error_px < 1.0,
            "rectified rows {}",
            result.rectified_row_error_px
        );
        assert_eq!(result.per_view_rms_px.len(), 13);
        assert!(
            result
                .per_view_rms_px
                .iter()
                .all(|(l, r)| *l < 1.5 && *r < 1.5)
        );
        // The boards are 25 mm squares: the rig's baseline comes out in metres, a few
        // centimetres (the sample's camera), and the right eye sits to the right.
        let stereo = result.calibration.stereo.as_ref().unwrap();
        let baseline = stereo.translation.norm();
        assert!((0.02..0.2).contains(&baseline), "baseline {baseline} m");
        assert!(stereo.translation.x < 0.0);
        // What it writes is what it reads back.
        let (intrinsics, extrinsics) =
            crate::stereo::calibration_files::to_opencv_yaml(&result.calibration).unwrap();
        let read = crate::stereo::calibration_files::from_opencv_yaml(
            &[&intrinsics, &extrinsics.unwrap()],
            None,
            "opencv samples",
        )
        .unwrap();
        assert_eq!(read.left, result.calibration.left);
        assert_eq!(read.stereo, result.calibration.stereo);
    }

    #[test]
    fn a_pair_without_the_board_is_rejected_with_a_reason() {
        let board = sample("left01.jpg");
        let blank = Mat::new_rows_cols_with_default(
            board.rows(),
            board.cols(),
            board.typ(),
            opencv::core::Scalar::all(128.0),
        )
        .unwrap();
        let reason = examine_pair(&board, &blank, &PATTERN).unwrap().unwrap_err();
        assert!(reason.contains("right image"), "{reason}");
        let small =
            Mat::new_rows_cols_with_default(10, 10, board.typ(), opencv::core::Scalar::all(0.0))
                .unwrap();
        let reason = examine_pair(&board, &small, &PATTERN).unwrap().unwrap_err();
        assert!(reason.contains("640x480"), "{reason}");
        let error = calibrate_stereo(&[], 640, 480, &PATTERN, "x").unwrap_err();
        assert!(
            matches!(
                error,
                VisionError::ParameterOutOfRange { name: "pairs", .. }
            ),
            "{error}"
        );
    }
}
