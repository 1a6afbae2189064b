//! OpenCV FileStorage YAML, as OpenCV's stereo_calib sample writes it, through OpenCV's own
//! FileStorage: what is written is byte for byte what OpenCV writes.

use nalgebra::{DMatrix, Vector3};
use opencv::core::{FileStorage, FileStorage_MEMORY, FileStorage_WRITE, Mat};
use opencv::prelude::*;

use crate::stereo::camera_model::{
    CameraCalibration, PinholeIntrinsics, StereoExtrinsics, to_opencv,
};

use super::{CalibrationFileError, distortion, fault, fixed_from, intrinsics, reader};

/// `intrinsics.yml` and, for a stereo camera, `extrinsics.yml`.
pub fn to_opencv_yaml(
    calibration: &CameraCalibration,
) -> Result<(String, Option<String>), CalibrationFileError> {
    let mut intrinsics = writer()?;
    let left = &calibration.left;
    intrinsics.write_i32("image_width", left.width as i32)?;
    intrinsics.write_i32("image_height", left.height as i32)?;
    intrinsics.write_mat("M1", &to_opencv(&left.camera_matrix())?)?;
    intrinsics.write_mat("D1", &row(&left.distortion)?)?;
    let Some(stereo) = &calibration.stereo else {
        return Ok((intrinsics.release_and_get_string()?, None));
    };
    intrinsics.write_mat("M2", &to_opencv(&stereo.right.camera_matrix())?)?;
    intrinsics.write_mat("D2", &row(&stereo.right.distortion)?)?;
    let mut extrinsics = writer()?;
    extrinsics.write_mat("R", &to_opencv(&stereo.rotation)?)?;
    extrinsics.write_mat("T", &to_opencv(&stereo.translation)?)?;
    extrinsics.write_mat("R1", &to_opencv(&stereo.rectification_left)?)?;
    extrinsics.write_mat("R2", &to_opencv(&stereo.rectification_right)?)?;
    extrinsics.write_mat("P1", &to_opencv(&stereo.projection_left)?)?;
    extrinsics.write_mat("P2", &to_opencv(&stereo.projection_right)?)?;
    extrinsics.write_mat("Q", &to_opencv(&stereo.disparity_to_depth)?)?;
    Ok((
        intrinsics.release_and_get_string()?,
        Some(extrinsics.release_and_get_string()?),
    ))
}

/// Reads the OpenCV form: the intrinsics text and, for a stereo camera, the extrinsics text
/// (or one text with every key). `image_size` is used when the text has no `image_width` and
/// `image_height`, and must agree with them when it has.
pub fn from_opencv_yaml(
    texts: &[&str],
    image_size: Option<(u32, u32)>,
    source: &str,
) -> Result<CameraCalibration, CalibrationFileError> {
    let storages = texts
        .iter()
        .map(|text| reader(text))
        .collect::<Result<Vec<_>, _>>()?;
    let node = |key: &str| -> Result<Option<opencv::core::FileNode>, CalibrationFileError> {
        for storage in &storages {
            let node = storage.get(key)?;
            if !node.is_none()? {
                return Ok(Some(node));
            }
        }
        Ok(None)
    };
    let matrix = |key: &str,
                  rows: usize,
                  columns: usize|
     -> Result<Option<DMatrix<f64>>, CalibrationFileError> {
        let Some(node) = node(key)? else {
            return Ok(None);
        };
        let value = node
            .mat()
            .map_err(|_| fault(key, "is not an !!opencv-matrix"))?;
        let matrix = to_dmatrix(key, &value)?;
        if rows > 0 && (matrix.nrows(), matrix.ncols()) != (rows, columns) {
            return Err(fault(
                key,
                format!(
                    "is {}x{}, expected {rows}x{columns}",
                    matrix.nrows(),
                    matrix.ncols()
                ),
            ));
        }
        Ok(Some(matrix))
    };
    let required = |key: &str, rows: usize, columns: usize| {
        matrix(key, rows, columns)?.ok_or_else(|| fault(key, "is missing"))
    };
    let size_key = |key: &str| -> Result<Option<u32>, CalibrationFileError> {
        match node(key)? {
            None => Ok(None),
            Some(node) if node.is_int()? && node.to_i32()? > 0 => Ok(Some(node.to_i32()? as u32)),
            Some(_) => Err(fault(key, "must be a positive whole number of pixels")),
        }
    };
    let size = match (
        size_key("image_width")?,
        size_key("image_height")?,
        image_size,
    ) {
        (Some(width), Some(height), Some(given)) if (width, height) != given => {
            return Err(fault(
                "image_width",
                format!(
                    "the file says {width}x{height} but the images are {}x{}",
                    given.0, given.1
                ),
            ));
        }
        (Some(width), Some(height), _) => (width, height),
        (None, None, Some(given)) => given,
        _ => {
            return Err(fault(
                "image_width",
                "image_width and image_height are missing, and no image gives the size",
            ));
        }
    };
    let eye = |matrix_key: &str,
               distortion_key: &str|
     -> Result<PinholeIntrinsics, CalibrationFileError> {
        let k = required(matrix_key, 3, 3)?;
        let distortion = distortion(distortion_key, matrix(distortion_key, 0, 0)?)?;
        intrinsics(matrix_key, &k, distortion, size)
    };
    let left = eye("M1", "D1")?;
    let stereo = if node("M2")?.is_some() || node("R")?.is_some() {
        Some(StereoExtrinsics {
            right: eye("M2", "D2")?,
            rotation: fixed_from(&required("R", 3, 3)?),
            translation: {
                let t = required_vector(&matrix("T", 0, 0)?, "T")?;
                Vector3::new(t[0], t[1], t[2])
            },
            rectification_left: fixed_from(&required("R1", 3, 3)?),
            rectification_right: fixed_from(&required("R2", 3, 3)?),
            projection_left: fixed_from(&required("P1", 3, 4)?),
            projection_right: fixed_from(&required("P2", 3, 4)?),
            disparity_to_depth: fixed_from(&required("Q", 4, 4)?),
        })
    } else {
        None
    };
    Ok(CameraCalibration {
        left,
        stereo,
        rms_reprojection_error_px: 0.0,
        source: source.to_owned(),
    })
}

pub(super) fn writer() -> Result<FileStorage, CalibrationFileError> {
    Ok(FileStorage::new(
        ".yml",
        FileStorage_WRITE | FileStorage_MEMORY,
        "",
    )?)
}

pub(super) fn required_vector(
    matrix: &Option<DMatrix<f64>>,
    key: &str,
) -> Result<Vec<f64>, CalibrationFileError> {
    let matrix = matrix.as_ref().ok_or_else(|| fault(key, "is missing"))?;
    if matrix.len() != 3 || (matrix.nrows() != 1 && matrix.ncols() != 1) {
        return Err(fault(
            key,
            format!("is {}x{}, expected 3x1", matrix.nrows(), matrix.ncols()),
        ));
    }
    Ok(matrix.iter().copied().collect())
}

/// An OpenCV matrix of doubles (or floats) as a checked nalgebra matrix.
pub(super) fn to_dmatrix(key: &str, value: &Mat) -> Result<DMatrix<f64>, CalibrationFileError> {
    let mut doubles = Mat::default();
    value
        .convert_to(&mut doubles, opencv::core::CV_64F, 1.0, 0.0)
        .map_err(|_| fault(key, "is not a numeric matrix"))?;
    if doubles.channels() != 1 {
        return Err(fault(key, "must have one channel"));
    }
    let (rows, columns) = (
        doubles.rows().max(0) as usize,
        doubles.cols().max(0) as usize,
    );
    let continuous = doubles.try_clone()?;
    let values = continuous.data_typed::<f64>()?;
    if values.iter().any(|value| !value.is_finite()) {
        return Err(fault(key, "holds NaN or infinite values"));
    }
    Ok(DMatrix::from_row_slice(rows, columns, values))
}

/// Distortion coefficients as OpenCV writes them: one row (five zeros for none).
pub(super) fn row(values: &[f64]) -> Result<Mat, CalibrationFileError> {
    let values = if values.is_empty() {
        vec![0.0; 5]
    } else {
        values.to_vec()
    };
    Ok(Mat::from_slice_2d(&[values])?)
}
