//! ROS camera_info YAML, one file per camera (`left.yaml`, `right.yaml`).

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, Vector3};
use opencv::prelude::*;

use crate::stereo::camera_model::{CameraCalibration, PinholeIntrinsics, StereoExtrinsics};

use super::{CalibrationFileError, distortion, fault, fixed_from, intrinsics, reader};

/// Reads ROS camera_info YAML: the left (or only) camera's file and, for a stereo camera, the
/// right one's. The stereo geometry follows from the rectification and projection matrices.
pub fn from_ros_camera_info(
    left: &str,
    right: Option<&str>,
    source: &str,
) -> Result<CameraCalibration, CalibrationFileError> {
    let left = RosCamera::parse(left, "left")?;
    let Some(right) = right else {
        return Ok(CameraCalibration {
            left: left.intrinsics,
            stereo: None,
            rms_reprojection_error_px: 0.0,
            source: source.to_owned(),
        });
    };
    let right = RosCamera::parse(right, "right")?;
    if (left.intrinsics.width, left.intrinsics.height)
        != (right.intrinsics.width, right.intrinsics.height)
    {
        return Err(fault(
            "right.image_width",
            "the two cameras' images differ in size",
        ));
    }
    // Rectified frames: x_rect = R_i x_i; the right rectified camera sits at -Tx along x,
    // with P2[0][3] = fx' Tx.
    let fx = right.projection[(0, 0)];
    if fx.abs() < f64::EPSILON {
        return Err(fault("right.projection_matrix", "has a zero focal length"));
    }
    let baseline_x = right.projection[(0, 3)] / fx;
    let rotation = right.rectification.transpose() * left.rectification;
    let translation = right.rectification.transpose() * Vector3::new(baseline_x, 0.0, 0.0);
    let (cx1, cy, cx2, f) = (
        left.projection[(0, 2)],
        left.projection[(1, 2)],
        right.projection[(0, 2)],
        left.projection[(0, 0)],
    );
    if baseline_x.abs() < f64::EPSILON {
        return Err(fault(
            "right.projection_matrix",
            "has no baseline (P[0][3] is 0): this is not the right camera of a stereo pair",
        ));
    }
    let disparity_to_depth = Matrix4::new(
        1.0,
        0.0,
        0.0,
        -cx1,
        0.0,
        1.0,
        0.0,
        -cy,
        0.0,
        0.0,
        0.0,
        f,
        0.0,
        0.0,
        -1.0 / baseline_x,
        (cx1 - cx2) / baseline_x,
    );
    Ok(CameraCalibration {
        left: left.intrinsics,
        stereo: Some(StereoExtrinsics {
            right: right.intrinsics,
            rotation,
            translation,
            rectification_left: left.rectification,
            rectification_right: right.rectification,
            projection_left: left.projection,
            projection_right: right.projection,
            disparity_to_depth,
        }),
        rms_reprojection_error_px: 0.0,
        source: source.to_owned(),
    })
}

/// Whether a text is ROS camera_info (it has `camera_matrix`) rather than OpenCV's form.
pub fn is_ros_camera_info(text: &str) -> bool {
    text.lines()
        .any(|line| line.trim_start().starts_with("camera_matrix:"))
}

pub(super) struct RosCamera {
    intrinsics: PinholeIntrinsics,
    rectification: Matrix3<f64>,
    projection: Matrix3x4<f64>,
}

impl RosCamera {
    fn parse(text: &str, which: &str) -> Result<Self, CalibrationFileError> {
        // ROS writes plain YAML; OpenCV's reader wants its directive first.
        let text = if text.trim_start().starts_with("%YAML") {
            text.to_owned()
        } else {
            format!("%YAML:1.0\n---\n{text}")
        };
        let storage = reader(&text)?;
        let key = |name: &str| format!("{which}.{name}");
        let size = |name: &str| -> Result<u32, CalibrationFileError> {
            let node = storage.get(name)?;
            if node.is_int()? && node.to_i32()? > 0 {
                Ok(node.to_i32()? as u32)
            } else {
                Err(fault(
                    &key(name),
                    "must be a positive whole number of pixels",
                ))
            }
        };
        let width = size("image_width")?;
        let height = size("image_height")?;
        let matrix = |name: &str,
                      rows: usize,
                      columns: usize|
         -> Result<DMatrix<f64>, CalibrationFileError> {
            let node = storage.get(name)?;
            if node.is_none()? {
                return Err(fault(&key(name), "is missing"));
            }
            let data = node.get("data")?;
            let count = data.size()?;
            let mut values = Vec::with_capacity(count);
            for index in 0..count {
                let value = data.at(index as i32)?;
                if !(value.is_real()? || value.is_int()?) {
                    return Err(fault(&key(name), "data must be numbers"));
                }
                values.push(value.real()?);
            }
            if columns > 0 && values.len() != rows * columns {
                return Err(fault(
                    &key(name),
                    format!("has {} values, expected {rows}x{columns}", values.len()),
                ));
            }
            if values.iter().any(|value| !value.is_finite()) {
                return Err(fault(&key(name), "holds NaN or infinite values"));
            }
            let columns = if columns == 0 { values.len() } else { columns };
            Ok(DMatrix::from_row_slice(
                values.len() / columns.max(1),
                columns,
                &values,
            ))
        };
        let model = storage.get("distortion_model")?;
        let model = if model.is_none()? {
            "plumb_bob".to_owned()
        } else {
            model.string()?
        };
        if !matches!(model.as_str(), "plumb_bob" | "rational_polynomial") {
            return Err(fault(
                &key("distortion_model"),
                format!("'{model}' is not supported; use plumb_bob or rational_polynomial"),
            ));
        }
        let k = matrix("camera_matrix", 3, 3)?;
        let distortion = distortion(
            &key("distortion_coefficients"),
            Some(matrix("distortion_coefficients", 1, 0)?),
        )?;
        Ok(Self {
            intrinsics: intrinsics(&key("camera_matrix"), &k, distortion, (width, height))?,
            rectification: fixed_from(&matrix("rectification_matrix", 3, 3)?),
            projection: fixed_from(&matrix("projection_matrix", 3, 4)?),
        })
    }
}
