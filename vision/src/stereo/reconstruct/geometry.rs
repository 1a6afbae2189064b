//! Rectification of a pair and triangulation of a point seen in both rectified views.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Point2, Vector3, Vector4};
use opencv::calib3d;
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::VisionError;
use crate::stereo::camera_model::{CameraCalibration, StereoExtrinsics, to_opencv};

/// The pair in rectified coordinates (as it is when the calibration says it already is).
pub(super) fn rectified(
    left: &Mat,
    right: &Mat,
    calibration: &CameraCalibration,
    stereo: &StereoExtrinsics,
) -> Result<(Mat, Mat), VisionError> {
    let identity = nalgebra::Matrix3::identity();
    let already = calibration
        .left
        .distortion
        .iter()
        .all(|value| *value == 0.0)
        && stereo.right.distortion.iter().all(|value| *value == 0.0)
        && stereo.rectification_left == identity
        && stereo.rectification_right == identity
        && stereo.projection_left.fixed_view::<3, 3>(0, 0) == calibration.left.camera_matrix()
        && stereo.projection_right.fixed_view::<3, 3>(0, 0) == stereo.right.camera_matrix();
    if already {
        return Ok((left.try_clone()?, right.try_clone()?));
    }
    let size = Size::new(left.cols(), left.rows());
    let remap = |image: &Mat,
                 camera: nalgebra::Matrix3<f64>,
                 distortion: &[f64],
                 rectification: nalgebra::Matrix3<f64>,
                 projection: Matrix3x4<f64>|
     -> Result<Mat, VisionError> {
        let (mut map_x, mut map_y) = (Mat::default(), Mat::default());
        calib3d::init_undistort_rectify_map(
            &to_opencv(&camera)?,
            &Mat::from_slice(distortion)?,
            &to_opencv(&rectification)?,
            &to_opencv(&projection)?,
            size,
            opencv::core::CV_32FC1,
            &mut map_x,
            &mut map_y,
        )?;
        let mut output = Mat::default();
        imgproc::remap(
            image,
            &mut output,
            &map_x,
            &map_y,
            imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            opencv::core::Scalar::all(0.0),
        )?;
        Ok(output)
    };
    Ok((
        remap(
            left,
            calibration.left.camera_matrix(),
            &calibration.left.distortion,
            stereo.rectification_left,
            stereo.projection_left,
        )?,
        remap(
            right,
            stereo.right.camera_matrix(),
            &stereo.right.distortion,
            stereo.rectification_right,
            stereo.projection_right,
        )?,
    ))
}

pub(super) fn project(projection: &Matrix3x4<f64>, point: &Vector3<f64>) -> Point2<f64> {
    let image = projection * Vector4::new(point.x, point.y, point.z, 1.0);
    Point2::new(image.x / image.z, image.y / image.z)
}

pub(super) fn reprojection_rms(
    (left_projection, right_projection): &(Matrix3x4<f64>, Matrix3x4<f64>),
    point: &Vector3<f64>,
    left: Point2<f64>,
    right: Point2<f64>,
) -> f64 {
    let error = (project(left_projection, point) - left).norm_squared()
        + (project(right_projection, point) - right).norm_squared();
    (error / 2.0).sqrt()
}

/// Linear triangulation (the DLT's smallest singular vector), then Gauss-Newton on the
/// reprojection error in both views.
pub fn triangulate(
    projections: &(Matrix3x4<f64>, Matrix3x4<f64>),
    left: Point2<f64>,
    right: Point2<f64>,
) -> Vector3<f64> {
    let (p, q) = projections;
    let mut a = Matrix4::zeros();
    for (row, (projection, pixel)) in [(p, left), (q, right)].into_iter().enumerate() {
        a.set_row(2 * row, &(projection.row(2) * pixel.x - projection.row(0)));
        a.set_row(
            2 * row + 1,
            &(projection.row(2) * pixel.y - projection.row(1)),
        );
    }
    let svd = a.svd(false, true);
    let mut point = match svd.v_t {
        Some(v_t) => {
            let smallest = (0..4)
                .min_by(|i, j| svd.singular_values[*i].total_cmp(&svd.singular_values[*j]))
                .unwrap_or(3);
            let h = v_t.row(smallest).transpose();
            if h[3].abs() > f64::EPSILON {
                Vector3::new(h[0] / h[3], h[1] / h[3], h[2] / h[3])
            } else {
                Vector3::new(h[0], h[1], h[2])
            }
        }
        None => Vector3::zeros(),
    };
    for _ in 0..10 {
        // Residuals r (4) and their Jacobian J (4x3), numerically: the projections are smooth.
        let residual = |x: &Vector3<f64>| {
            let (l, r) = (project(p, x), project(q, x));
            Vector4::new(l.x - left.x, l.y - left.y, r.x - right.x, r.y - right.y)
        };
        let r0 = residual(&point);
        let mut jacobian = nalgebra::Matrix4x3::zeros();
        for axis in 0..3 {
            let step = 1e-6 * (1.0 + point[axis].abs());
            let mut moved = point;
            moved[axis] += step;
            jacobian.set_column(axis, &((residual(&moved) - r0) / step));
        }
        let normal = jacobian.transpose() * jacobian;
        let Some(inverse) = normal.try_inverse() else {
            break;
        };
        let update = inverse * jacobian.transpose() * r0;
        point -= update;
        if update.norm() < 1e-12 {
            break;
        }
    }
    point
}

/// The covariance (m²) of a point triangulated in a rectified pair, in the left eye's optical
/// frame, its image position known to `sigma_px` per coordinate and its depth to `sigma_z_m`.
/// In the rectified frame `X = (u - cx) Z / f`: an error in u or v moves the point sideways by
/// `Z / f` per pixel, one in Z moves it along its line of sight, so X and Y share Z's error.
pub(super) fn stereo_covariance(
    position_m: &Vector3<f64>,
    rectification: &Matrix3<f64>,
    focal_px: f64,
    sigma_px: f64,
    sigma_z_m: f64,
) -> Matrix3<f64> {
    let rectified = rectification * position_m;
    let (x, y, z) = (rectified.x, rectified.y, rectified.z);
    let jacobian = Matrix3::new(
        z / focal_px,
        0.0,
        x / z,
        0.0,
        z / focal_px,
        y / z,
        0.0,
        0.0,
        1.0,
    );
    let measured = Matrix3::from_diagonal(&Vector3::new(
        sigma_px * sigma_px,
        sigma_px * sigma_px,
        sigma_z_m * sigma_z_m,
    ));
    let in_rectified = jacobian * measured * jacobian.transpose();
    crate::frames::symmetric(rectification.transpose() * in_rectified * rectification)
}
