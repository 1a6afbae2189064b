//! Pinhole camera and stereo rig models in OpenCV's conventions (the form of OpenCV's
//! stereo_calib sample: M1, D1, M2, D2, R, T, R1, R2, P1, P2, Q).

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Point2, Vector3};

/// One eye's pinhole model with OpenCV's radial-tangential distortion (k1, k2, p1, p2, k3, and
/// the rational model's k4, k5, k6).
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeIntrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// OpenCV order (k1 k2 p1 p2 [k3 [k4 k5 k6]]); empty means no distortion.
    pub distortion: Vec<f64>,
}

/// A nalgebra matrix as OpenCV's row-major matrix of doubles (nalgebra stores columns).
pub fn to_opencv<const R: usize, const C: usize>(
    matrix: &nalgebra::SMatrix<f64, R, C>,
) -> Result<opencv::core::Mat, opencv::Error> {
    let rows: Vec<Vec<f64>> = matrix
        .row_iter()
        .map(|row| row.iter().copied().collect())
        .collect();
    opencv::core::Mat::from_slice_2d(&rows)
}

/// An OpenCV matrix of doubles as a nalgebra one (the inverse of [`to_opencv`]); a column
/// vector may also come as a row, as OpenCV's rotation and translation vectors do.
pub fn from_opencv<const R: usize, const C: usize>(
    mat: &opencv::core::Mat,
) -> Result<nalgebra::SMatrix<f64, R, C>, opencv::Error> {
    use opencv::prelude::MatTraitConst;
    let (rows, columns) = (mat.rows() as usize, mat.cols() as usize);
    let mut matrix = nalgebra::SMatrix::<f64, R, C>::zeros();
    if (rows, columns) == (R, C) {
        for row in 0..R {
            for column in 0..C {
                matrix[(row, column)] = *mat.at_2d::<f64>(row as i32, column as i32)?;
            }
        }
    } else if C == 1 && rows * columns == R {
        for row in 0..R {
            matrix[(row, 0)] = *mat.at::<f64>(row as i32)?;
        }
    } else {
        return Err(opencv::Error::new(
            opencv::core::StsBadSize,
            format!("expected a {R}x{C} matrix, got {rows}x{columns}"),
        ));
    }
    Ok(matrix)
}

/// The distortion models projection understands: k1 k2 p1 p2 [k3 [k4 k5 k6]] (OpenCV's
/// plumb-bob and rational models). OpenCV also writes 12 or 14 coefficients (thin prism, tilt);
/// those are accepted while the extra terms are zero, and cut to 8.
pub fn supported_distortion(values: &[f64]) -> Result<Vec<f64>, String> {
    match values.len() {
        0 | 4 | 5 | 8 => Ok(values.to_vec()),
        12 | 14 if values[8..].iter().all(|value| *value == 0.0) => Ok(values[..8].to_vec()),
        12 | 14 => Err("the thin-prism and tilted-sensor terms (coefficients 9 and on) are not supported; they must be 0".into()),
        count => Err(format!(
            "has {count} coefficients; 4, 5, 8 (k1 k2 p1 p2 [k3 [k4 k5 k6]]), or 12/14 with the extra terms 0 are supported"
        )),
    }
}

impl PinholeIntrinsics {
    /// An ideal eye: square pixels of focal length `focal_px`, the principal point in the
    /// image's middle (pixel centres on whole numbers), no distortion.
    pub fn centred(width: u32, height: u32, focal_px: f64) -> Self {
        Self {
            width,
            height,
            fx: focal_px,
            fy: focal_px,
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
            distortion: Vec::new(),
        }
    }

    /// The 3x3 camera matrix K.
    pub fn camera_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Projects a point of this eye's optical frame (metres) to pixels, distortion included.
    /// `None` for points at or behind the optical centre, which have no image.
    pub fn project(&self, point: &Vector3<f64>) -> Option<Point2<f64>> {
        if point.z <= f64::EPSILON {
            return None;
        }
        let (x, y) = self.distort(point.x / point.z, point.y / point.z);
        Some(Point2::new(self.fx * x + self.cx, self.fy * y + self.cy))
    }

    /// OpenCV's distortion model applied to normalised image coordinates.
    fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let coefficient = |index: usize| self.distortion.get(index).copied().unwrap_or(0.0);
        let (k1, k2, p1, p2, k3) = (
            coefficient(0),
            coefficient(1),
            coefficient(2),
            coefficient(3),
            coefficient(4),
        );
        let (k4, k5, k6) = (coefficient(5), coefficient(6), coefficient(7));
        let r2 = x * x + y * y;
        // OpenCV's rational model divides; with k4..k6 zero this is the plain polynomial.
        let radial = (1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2)
            / (1.0 + k4 * r2 + k5 * r2 * r2 + k6 * r2 * r2 * r2);
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }
}

/// The geometry between the two eyes of a stereo camera and its rectification.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoExtrinsics {
    pub right: PinholeIntrinsics,
    /// R, T: a point X in the left eye's frame is R X + T in the right eye's frame (T in metres).
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
    /// R1, R2, P1, P2, Q as `cv::stereoRectify` returns them.
    pub rectification_left: Matrix3<f64>,
    pub rectification_right: Matrix3<f64>,
    pub projection_left: Matrix3x4<f64>,
    pub projection_right: Matrix3x4<f64>,
    pub disparity_to_depth: Matrix4<f64>,
}

/// A camera's calibration: the left (or only) eye, and for a stereo camera the right eye and rig.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraCalibration {
    pub left: PinholeIntrinsics,
    pub stereo: Option<StereoExtrinsics>,
    /// RMS reprojection error of the calibration that produced this, in pixels (0 when exact).
    pub rms_reprojection_error_px: f64,
    /// Where the calibration came from, for operators ("synthetic (exact)", a file path).
    pub source: String,
}

impl CameraCalibration {
    /// An ideal, already rectified stereo rig: both eyes share intrinsics `eye`, have no
    /// distortion, parallel optical axes, and the right eye sits `baseline_m` to the right.
    /// Rectification is then the identity, and P1, P2, Q take the closed form that
    /// `cv::stereoRectify` produces for such a rig with `CALIB_ZERO_DISPARITY`.
    pub fn ideal_stereo(
        eye: PinholeIntrinsics,
        baseline_m: f64,
        source: impl Into<String>,
    ) -> Self {
        let k = eye.camera_matrix();
        let translation = Vector3::new(-baseline_m, 0.0, 0.0);
        let mut projection_left = Matrix3x4::zeros();
        projection_left.fixed_view_mut::<3, 3>(0, 0).copy_from(&k);
        let mut projection_right = projection_left;
        projection_right[(0, 3)] = eye.fx * translation.x;
        let disparity_to_depth = Matrix4::new(
            1.0,
            0.0,
            0.0,
            -eye.cx, //
            0.0,
            1.0,
            0.0,
            -eye.cy, //
            0.0,
            0.0,
            0.0,
            eye.fx, //
            0.0,
            0.0,
            -1.0 / translation.x,
            0.0,
        );
        Self {
            left: eye.clone(),
            stereo: Some(StereoExtrinsics {
                right: eye,
                rotation: Matrix3::identity(),
                translation,
                rectification_left: Matrix3::identity(),
                rectification_right: Matrix3::identity(),
                projection_left,
                projection_right,
                disparity_to_depth,
            }),
            rms_reprojection_error_px: 0.0,
            source: source.into(),
        }
    }

    /// Projects a point of the left eye's frame into the right eye, if this is a stereo camera.
    pub fn project_right(&self, point_in_left: &Vector3<f64>) -> Option<Point2<f64>> {
        let stereo = self.stereo.as_ref()?;
        stereo
            .right
            .project(&(stereo.rotation * point_in_left + stereo.translation))
    }
}

#[cfg(test)]
mod tests {
    use opencv::core::{Mat, Rect, Size};
    use opencv::prelude::*;

    use super::*;
    use crate::test_support::bumblebee_eye;

    fn to_mat(values: &[f64], rows: i32) -> Mat {
        Mat::from_slice(values)
            .unwrap()
            .reshape(1, rows)
            .unwrap()
            .try_clone()
            .unwrap()
    }

    fn to_vec(mat: &Mat) -> Vec<f64> {
        mat.data_typed::<f64>().unwrap().to_vec()
    }

    #[test]
    fn ideal_rig_matches_opencv_stereo_rectify() {
        let calibration = CameraCalibration::ideal_stereo(bumblebee_eye(), 0.12, "test");
        let stereo = calibration.stereo.as_ref().unwrap();
        let k = to_mat(calibration.left.camera_matrix().transpose().as_slice(), 3);
        let no_distortion = Mat::zeros(1, 5, opencv::core::CV_64F)
            .unwrap()
            .to_mat()
            .unwrap();
        let r = to_mat(Matrix3::<f64>::identity().as_slice(), 3);
        let t = to_mat(stereo.translation.as_slice(), 3);
        let (mut r1, mut r2, mut p1, mut p2, mut q) = (
            Mat::default(),
            Mat::default(),
            Mat::default(),
            Mat::default(),
            Mat::default(),
        );
        opencv::calib3d::stereo_rectify(
            &k,
            &no_distortion,
            &k,
            &no_distortion,
            Size::new(1024, 768),
            &r,
            &t,
            &mut r1,
            &mut r2,
            &mut p1,
            &mut p2,
            &mut q,
            opencv::calib3d::CALIB_ZERO_DISPARITY,
            0.0,
            Size::new(1024, 768),
            None::<&mut Rect>,
            None::<&mut Rect>,
        )
        .unwrap();
        let close = |ours: &[f64], theirs: &[f64]| {
            assert_eq!(ours.len(), theirs.len());
            for (a, b) in ours.iter().zip(theirs) {
                assert!(
                    (a - b).abs() < 1e-6 * (1.0 + b.abs()),
                    "ours {ours:?}\nopencv {theirs:?}"
                );
            }
        };
        // nalgebra is column-major; OpenCV row-major: compare the transposes' storage.
        close(stereo.projection_left.transpose().as_slice(), &to_vec(&p1));
        close(stereo.projection_right.transpose().as_slice(), &to_vec(&p2));
        close(
            stereo.disparity_to_depth.transpose().as_slice(),
            &to_vec(&q),
        );
        close(
            stereo.rectification_left.transpose().as_slice(),
            &to_vec(&r1),
        );
    }

    #[test]
    fn projection_and_disparity_are_consistent() {
        let calibration = CameraCalibration::ideal_stereo(bumblebee_eye(), 0.12, "test");
        let point = Vector3::new(0.1, -0.05, 1.0);
        let left = calibration.left.project(&point).unwrap();
        let right = calibration.project_right(&point).unwrap();
        assert!((left.y - right.y).abs() < 1e-12, "rectified rows agree");
        let disparity = left.x - right.x;
        assert!((disparity - 800.0 * 0.12 / 1.0).abs() < 1e-9);
        let q = calibration.stereo.unwrap().disparity_to_depth;
        let homogeneous = q * nalgebra::Vector4::new(left.x, left.y, disparity, 1.0);
        let reconstructed = homogeneous.xyz() / homogeneous.w;
        assert!((reconstructed - point).norm() < 1e-9, "{reconstructed}");
        assert!(
            calibration
                .left
                .project(&Vector3::new(0.0, 0.0, -1.0))
                .is_none()
        );
    }
}
