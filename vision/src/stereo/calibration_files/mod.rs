//! Calibration in the formats robot users already have: OpenCV FileStorage YAML as OpenCV's
//! stereo_calib sample writes it (`intrinsics.yml`: M1, D1, M2, D2; `extrinsics.yml`: R, T, R1,
//! R2, P1, P2, Q; here also `image_width` and `image_height`), and ROS camera_info YAML (one
//! file per camera). Text in, text out: reading and writing files is the caller's business.
//!
//! The OpenCV form goes through OpenCV's own FileStorage, so what is written is byte for byte
//! what OpenCV writes and what OpenCV reads is what is accepted.

use nalgebra::DMatrix;
use opencv::core::{FileStorage, FileStorage_MEMORY, FileStorage_READ};
use opencv::prelude::*;

use crate::stereo::camera_model::{CameraCalibration, PinholeIntrinsics};

mod opencv_yaml;
mod ros;

pub use opencv_yaml::{from_opencv_yaml, to_opencv_yaml};
pub use ros::{from_ros_camera_info, is_ros_camera_info};

/// A calibration text that cannot be used, with the key at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct CalibrationFileError {
    pub key: String,
    pub reason: String,
}

fn fault(key: &str, reason: impl Into<String>) -> CalibrationFileError {
    CalibrationFileError {
        key: key.to_owned(),
        reason: reason.into(),
    }
}

impl From<opencv::Error> for CalibrationFileError {
    fn from(error: opencv::Error) -> Self {
        fault(
            "file",
            format!("not readable as OpenCV YAML: {}", error.message),
        )
    }
}

/// A calibration from the files of a folder or a single file, by name: `intrinsics.yml` (with
/// `extrinsics.yml` for a stereo camera) in OpenCV's form; `left.yaml` (with `right.yaml`) in
/// ROS camera_info form; or one file of either form with every key. Names may end in `.yml`
/// or `.yaml`. `files` are (file name, text) pairs; other names are ignored.
pub fn from_named_texts(
    files: &[(String, String)],
    image_size: Option<(u32, u32)>,
    source: &str,
) -> Result<CameraCalibration, CalibrationFileError> {
    let find = |stem: &str| {
        files
            .iter()
            .find(|(name, _)| name == &format!("{stem}.yml") || name == &format!("{stem}.yaml"))
            .map(|(_, text)| text.as_str())
    };
    if let Some(intrinsics) = find("intrinsics") {
        let mut texts = vec![intrinsics];
        texts.extend(find("extrinsics"));
        return from_opencv_yaml(&texts, image_size, source);
    }
    if let Some(left) = find("left") {
        return from_ros_camera_info(left, find("right"), source);
    }
    let yaml: Vec<&(String, String)> = files
        .iter()
        .filter(|(name, _)| name.ends_with(".yml") || name.ends_with(".yaml"))
        .collect();
    match yaml.as_slice() {
        [(_, text)] if is_ros_camera_info(text) => from_ros_camera_info(text, None, source),
        [(_, text)] => from_opencv_yaml(&[text], image_size, source),
        _ => Err(fault(
            "file",
            "expected intrinsics.yml (+ extrinsics.yml), left.yaml (+ right.yaml), or a single YAML file",
        )),
    }
}

fn reader(text: &str) -> Result<FileStorage, CalibrationFileError> {
    let storage = FileStorage::new(text, FileStorage_READ | FileStorage_MEMORY, "")
        .map_err(|error| fault("file", format!("not readable as YAML: {}", error.message)))?;
    if !storage.is_opened()? {
        return Err(fault("file", "not readable as YAML"));
    }
    Ok(storage)
}

fn intrinsics(
    key: &str,
    k: &DMatrix<f64>,
    distortion: Vec<f64>,
    (width, height): (u32, u32),
) -> Result<PinholeIntrinsics, CalibrationFileError> {
    let (fx, fy, cx, cy) = (k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]);
    if !(fx > 0.0 && fy > 0.0)
        || k[(2, 2)] != 1.0
        || k[(1, 0)] != 0.0
        || k[(2, 0)] != 0.0
        || k[(2, 1)] != 0.0
    {
        return Err(fault(
            key,
            "is not a camera matrix [fx 0 cx; 0 fy cy; 0 0 1] with positive focal lengths",
        ));
    }
    Ok(PinholeIntrinsics {
        width,
        height,
        fx,
        fy,
        cx,
        cy,
        distortion,
    })
}

fn distortion(key: &str, matrix: Option<DMatrix<f64>>) -> Result<Vec<f64>, CalibrationFileError> {
    let Some(matrix) = matrix else {
        return Ok(Vec::new());
    };
    if matrix.nrows() != 1 && matrix.ncols() != 1 {
        return Err(fault(key, "must be a row or a column of coefficients"));
    }
    let values: Vec<f64> = matrix.iter().copied().collect();
    // All zeros is how OpenCV writes "no distortion"; keep it as none.
    if values.iter().all(|value| *value == 0.0) {
        return Ok(Vec::new());
    }
    crate::stereo::camera_model::supported_distortion(&values).map_err(|reason| fault(key, reason))
}

fn fixed_from<const R: usize, const C: usize>(
    matrix: &DMatrix<f64>,
) -> nalgebra::SMatrix<f64, R, C> {
    nalgebra::SMatrix::<f64, R, C>::from_iterator(matrix.iter().copied())
}

#[cfg(test)]
mod tests;
