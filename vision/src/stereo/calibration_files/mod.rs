//! Calibration in the formats robot users already have: OpenCV FileStorage YAML as OpenCV's
//! stereo_calib sample writes it (`intrinsics.yml`: M1, D1, M2, D2; `extrinsics.yml`: R, T, R1,
//! R2, P1, P2, Q; here also `image_width` and `image_height`), and ROS camera_info YAML (one
//! file per camera). Text in, text out: reading and writing files is the caller's business.
//!
//! The OpenCV form goes through OpenCV's own FileStorage, so what is written is byte for byte
//! what OpenCV writes and what OpenCV reads is what is accepted.

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4, Vector3};
use opencv::core::{FileStorage, FileStorage_MEMORY, FileStorage_READ, FileStorage_WRITE, Mat};
use opencv::prelude::*;

use crate::stereo::camera_model::{CameraCalibration, PinholeIntrinsics, StereoExtrinsics, to_opencv};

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

/// Whether a text is ROS camera_info (it has `camera_matrix`) rather than OpenCV's form.
pub fn is_ros_camera_info(text: &str) -> bool {
    text.lines()
        .any(|line| line.trim_start().starts_with("camera_matrix:"))
}

struct RosCamera {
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

fn writer() -> Result<FileStorage, CalibrationFileError> {
    Ok(FileStorage::new(
        ".yml",
        FileStorage_WRITE | FileStorage_MEMORY,
        "",
    )?)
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

fn required_vector(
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
fn to_dmatrix(key: &str, value: &Mat) -> Result<DMatrix<f64>, CalibrationFileError> {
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

fn fixed_from<const R: usize, const C: usize>(
    matrix: &DMatrix<f64>,
) -> nalgebra::SMatrix<f64, R, C> {
    nalgebra::SMatrix::<f64, R, C>::from_iterator(matrix.iter().copied())
}

/// Distortion coefficients as OpenCV writes them: one row (five zeros for none).
fn row(values: &[f64]) -> Result<Mat, CalibrationFileError> {
    let values = if values.is_empty() {
        vec![0.0; 5]
    } else {
        values.to_vec()
    };
    Ok(Mat::from_slice_2d(&[values])?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bumblebee() -> CameraCalibration {
        let mut eye = PinholeIntrinsics {
            width: 1024,
            height: 768,
            fx: 800.0,
            fy: 800.0,
            cx: 511.5,
            cy: 383.5,
            distortion: vec![],
        };
        eye.distortion = vec![-0.1, 0.02, 0.0, 0.0, 0.0];
        CameraCalibration::ideal_stereo(eye, 0.12, "test")
    }

    /// intrinsics.yml in the layout OpenCV's C++ stereo_calib sample writes (rational model,
    /// eight coefficients), without image size.
    const STEREO_CALIB_INTRINSICS: &str = "%YAML:1.0
---
M1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3480326845051309e+02, 0., 3.3398670590961904e+02, 0.,
       5.3480326845051309e+02, 2.4307648744824455e+02, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 8
   dt: d
   data: [ -2.7572088740811716e-01, -1.8337095993418279e-02, 0., 0., 0.,
       0., 0., -2.4587370014853301e-01 ]
M2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3480326845051309e+02, 0., 3.3398670590961904e+02, 0.,
       5.3480326845051309e+02, 2.4307648744824455e+02, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 8
   dt: d
   data: [ -2.8006561787938722e-01, 9.3354029271616856e-02, 0., 0., 0.,
       0., 0., 1.3856290296108393e-02 ]
";

    const STEREO_CALIB_EXTRINSICS: &str = "%YAML:1.0
---
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.9975845371254277e-01, 5.2938494283428179e-03,
       -2.1330152112245705e-02, -4.9128856640086869e-03,
       9.9976250458054224e-01, 2.1224544474606624e-02,
       2.1440328722740349e-02, -2.1118059601592788e-02,
       9.9954708730853183e-01 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -3.3385161440338040e+00, 4.8487316108614064e-02,
       -1.1063138131085108e-02 ]
R1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.9995430993302016e-01, -8.0839658815733398e-03,
       -4.9458097048271049e-03, 8.0318766227316002e-03,
       9.9990452005493271e-01, -1.0942853339458693e-02,
       5.0338851564000218e-03, 1.0902678862543012e-02,
       9.9992789287734963e-01 ]
R2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.9989005101112839e-01, -1.4521948209097040e-02,
       3.3125766418580788e-03, 1.4485580573893738e-02,
       9.9982710418939659e-01, 1.1620106598584606e-02,
       -3.4807094862713262e-03, -1.1570836815262848e-02,
       9.9992699948693766e-01 ]
P1: !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [ 4.2708168067681201e+02, 0., 3.2782213592529297e+02, 0., 0.,
       4.2708168067681201e+02, 2.4893720245361328e+02, 0., 0., 0., 1.,
       0. ]
P2: !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [ 4.2708168067681201e+02, 0., 3.2782213592529297e+02,
       -1.4260040006036693e+03, 0., 4.2708168067681201e+02,
       2.4893720245361328e+02, 0., 0., 0., 1., 0. ]
Q: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ 1., 0., 0., -3.2782213592529297e+02, 0., 1., 0.,
       -2.4893720245361328e+02, 0., 0., 0., 4.2708168067681201e+02, 0.,
       0., 2.9950047223823601e-01, 0. ]
";

    #[test]
    fn what_opencv_writes_round_trips() {
        let calibration = bumblebee();
        let (intrinsics, extrinsics) = to_opencv_yaml(&calibration).unwrap();
        assert!(intrinsics.starts_with("%YAML:1.0\n---\n"), "{intrinsics}");
        assert!(intrinsics.contains("M1: !!opencv-matrix"), "{intrinsics}");
        let extrinsics = extrinsics.unwrap();
        assert!(extrinsics.contains("Q: !!opencv-matrix"), "{extrinsics}");
        let read = from_opencv_yaml(&[&intrinsics, &extrinsics], None, "test").unwrap();
        assert_eq!(read, calibration);
        // One file with every key works too.
        let joined = format!(
            "{intrinsics}{}",
            extrinsics.trim_start_matches("%YAML:1.0\n---\n")
        );
        assert_eq!(
            from_opencv_yaml(&[&joined], None, "test").unwrap(),
            calibration
        );
    }

    #[test]
    fn the_stereo_calib_samples_files_are_read() {
        let calibration = from_opencv_yaml(
            &[STEREO_CALIB_INTRINSICS, STEREO_CALIB_EXTRINSICS],
            Some((640, 480)),
            "stereo_calib",
        )
        .unwrap();
        assert_eq!(
            (calibration.left.width, calibration.left.height),
            (640, 480)
        );
        assert!((calibration.left.fx - 534.803_268_450_513_1).abs() < 1e-9);
        assert_eq!(calibration.left.distortion.len(), 8);
        let stereo = calibration.stereo.unwrap();
        assert!((stereo.translation.x + 3.338_516_144_033_804).abs() < 1e-12);
        assert!((stereo.projection_right[(0, 3)] + 1426.0040006036693).abs() < 1e-9);
        assert!((stereo.disparity_to_depth[(3, 2)] - 0.299_500_472_238_236).abs() < 1e-12);
        // Without a size in the file or from the images there is no calibration.
        let error = from_opencv_yaml(
            &[STEREO_CALIB_INTRINSICS, STEREO_CALIB_EXTRINSICS],
            None,
            "x",
        )
        .unwrap_err();
        assert_eq!(error.key, "image_width");
    }

    #[test]
    fn bad_files_name_the_key_at_fault() {
        let (intrinsics, extrinsics) = to_opencv_yaml(&bumblebee()).unwrap();
        let extrinsics = extrinsics.unwrap();
        let missing = extrinsics.replace("\nQ:", "\nQQ:");
        let error = from_opencv_yaml(&[&intrinsics, &missing], None, "x").unwrap_err();
        assert_eq!(error.key, "Q", "{error}");
        let shaped =
            STEREO_CALIB_EXTRINSICS.replace("   rows: 3\n   cols: 4", "   rows: 4\n   cols: 3");
        let error = from_opencv_yaml(&[STEREO_CALIB_INTRINSICS, &shaped], Some((640, 480)), "x")
            .unwrap_err();
        assert_eq!(error.key, "P1", "{error}");
        let nan = STEREO_CALIB_INTRINSICS.replacen("5.3480326845051309e+02", ".nan", 1);
        let error =
            from_opencv_yaml(&[&nan, STEREO_CALIB_EXTRINSICS], Some((640, 480)), "x").unwrap_err();
        assert_eq!(error.key, "M1", "{error}");
        let error =
            from_opencv_yaml(&[&intrinsics, &extrinsics], Some((640, 480)), "x").unwrap_err();
        assert_eq!(error.key, "image_width", "{error}");
        assert!(error.reason.contains("1024x768"), "{error}");
        let error = from_opencv_yaml(&["this: [is not yaml"], None, "x").unwrap_err();
        assert_eq!(error.key, "file", "{error}");
    }

    /// A ROS camera_info file for one eye of `calibration`, as camera_calibration writes it.
    fn ros_text(
        eye: &PinholeIntrinsics,
        rectification: &Matrix3<f64>,
        projection: &Matrix3x4<f64>,
    ) -> String {
        let list = |values: Vec<f64>| {
            values
                .iter()
                .map(|value| format!("{value:e}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        // Transposed, nalgebra's column-major storage reads row by row.
        format!(
            "image_width: {}\nimage_height: {}\ncamera_name: narrow_stereo/left\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [{}]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [{}]\n",
            eye.width,
            eye.height,
            list(eye.camera_matrix().transpose().as_slice().to_vec()),
            list(eye.distortion.clone()),
            list(rectification.transpose().as_slice().to_vec()),
            list(projection.transpose().as_slice().to_vec()),
        )
    }

    #[test]
    fn ros_camera_info_gives_the_same_stereo_geometry() {
        let calibration = bumblebee();
        let stereo = calibration.stereo.clone().unwrap();
        let left = ros_text(
            &calibration.left,
            &stereo.rectification_left,
            &stereo.projection_left,
        );
        let right = ros_text(
            &stereo.right,
            &stereo.rectification_right,
            &stereo.projection_right,
        );
        assert!(is_ros_camera_info(&left) && !is_ros_camera_info(STEREO_CALIB_INTRINSICS));
        let read = from_ros_camera_info(&left, Some(&right), "ros").unwrap();
        let read_stereo = read.stereo.clone().unwrap();
        assert_eq!(read.left, calibration.left);
        assert!((read_stereo.translation - stereo.translation).norm() < 1e-12);
        assert!((read_stereo.rotation - stereo.rotation).norm() < 1e-12);
        assert!((read_stereo.disparity_to_depth - stereo.disparity_to_depth).norm() < 1e-9);
        // Mono: one file.
        assert!(
            from_ros_camera_info(&left, None, "ros")
                .unwrap()
                .stereo
                .is_none()
        );
        let error = from_ros_camera_info(
            &left.replace("camera_matrix:", "camera_matrx:"),
            None,
            "ros",
        )
        .unwrap_err();
        assert_eq!(error.key, "left.camera_matrix", "{error}");
        let error =
            from_ros_camera_info(&left.replace("plumb_bob", "fisheye"), None, "ros").unwrap_err();
        assert_eq!(error.key, "left.distortion_model", "{error}");
        let error = from_ros_camera_info(&left, Some(&left), "ros").unwrap_err();
        assert_eq!(error.key, "right.projection_matrix", "{error}");
    }
}
