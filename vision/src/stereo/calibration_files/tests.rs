use nalgebra::{Matrix3, Matrix3x4};

use super::*;
use crate::test_support::bumblebee_eye;

fn bumblebee() -> CameraCalibration {
    let mut eye = bumblebee_eye();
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
    let error =
        from_opencv_yaml(&[STEREO_CALIB_INTRINSICS, &shaped], Some((640, 480)), "x").unwrap_err();
    assert_eq!(error.key, "P1", "{error}");
    let nan = STEREO_CALIB_INTRINSICS.replacen("5.3480326845051309e+02", ".nan", 1);
    let error =
        from_opencv_yaml(&[&nan, STEREO_CALIB_EXTRINSICS], Some((640, 480)), "x").unwrap_err();
    assert_eq!(error.key, "M1", "{error}");
    let error = from_opencv_yaml(&[&intrinsics, &extrinsics], Some((640, 480)), "x").unwrap_err();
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
