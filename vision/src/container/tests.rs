//! Marker detection on OpenCV's box sample and on the synthetic fridge, homography checks, and
//! the marker's pose and container box against the simulation's ground truth.

use crate::Cancel;
use nalgebra::{Matrix3, Point2};
use opencv::core::{CV_8UC3, Mat, Rect, Scalar};
use opencv::imgcodecs::IMREAD_COLOR;

use super::marker::check_homography;
use super::*;
use crate::VisionError;
use crate::test_support::opencv_sample;

/// Where box.png lies in box_in_scene.png: the four corners of the book cover, checked by eye
/// on an overlay of the detection (top-left, top-right, bottom-right, bottom-left).
const BOX_CORNERS_IN_SCENE: [(f64, f64); 4] = [
    (119.0, 161.0),
    (284.0, 175.0),
    (268.0, 298.0),
    (89.0, 272.0),
];

#[test]
fn the_box_is_found_in_the_cluttered_scene_where_it_lies() {
    let model = MarkerModel::new(&opencv_sample("box.png", IMREAD_COLOR)).unwrap();
    let scene = opencv_sample("box_in_scene.png", IMREAD_COLOR);
    let found = model
        .detect(&scene, None, &Cancel::never())
        .unwrap()
        .unwrap();
    assert!(found.inliers.len() >= 40, "{} inliers", found.inliers.len());
    assert!(found.homography_rms_px < 1.5, "{}", found.homography_rms_px);
    for (corner, (x, y)) in found.corners.iter().zip(BOX_CORNERS_IN_SCENE) {
        let off = (corner - Point2::new(x, y)).norm();
        assert!(
            off < 4.0,
            "corner {corner:?} is {off:.1} px from ({x}, {y})"
        );
    }
    // Also when only a region around the box is searched; a region without it finds nothing.
    let near = model
        .detect(&scene, Some(Rect::new(60, 120, 260, 220)), &Cancel::never())
        .unwrap()
        .unwrap();
    assert!((near.corners[0] - found.corners[0]).norm() < 2.0);
    assert!(
        model
            .detect(&scene, Some(Rect::new(300, 0, 212, 150)), &Cancel::never())
            .unwrap()
            .is_err()
    );
    assert!(matches!(
        model.detect(
            &scene,
            Some(Rect::new(400, 300, 200, 200)),
            &Cancel::never()
        ),
        Err(VisionError::RoiOutOfBounds { .. })
    ));
}

/// A 14 MP frame is searched at a quarter of its size (SIFT on all of it took ~3.5 GB and
/// 15 s); a marker four times the model's size is found there, its corners where it was put.
#[test]
fn a_marker_in_a_14_mp_frame_is_found_within_the_pixel_budget() {
    use opencv::core::Size;
    use opencv::prelude::*;
    let label = opencv_sample("box.png", IMREAD_COLOR);
    let model = MarkerModel::new(&label).unwrap();
    let mut frame = Mat::new_rows_cols_with_default(3288, 4608, CV_8UC3, Scalar::all(0.0)).unwrap();
    opencv::core::randu(&mut frame, &Scalar::all(60.0), &Scalar::all(200.0)).unwrap();
    let mut big = Mat::default();
    opencv::imgproc::resize(
        &label,
        &mut big,
        Size::new(label.cols() * 4, label.rows() * 4),
        0.0,
        0.0,
        opencv::imgproc::INTER_CUBIC,
    )
    .unwrap();
    let (x, y) = (1800, 1100);
    big.copy_to(&mut Mat::roi_mut(&mut frame, Rect::new(x, y, big.cols(), big.rows())).unwrap())
        .unwrap();
    let found = model
        .detect(&frame, None, &Cancel::never())
        .unwrap()
        .unwrap();
    let expected_top_left = Point2::new(f64::from(x) - 0.5, f64::from(y) - 0.5);
    assert!(
        (found.corners[0] - expected_top_left).norm() < 4.0,
        "{:?} vs {expected_top_left:?}",
        found.corners[0]
    );
}

#[test]
fn a_model_image_over_the_size_limit_is_refused_with_its_size() {
    let huge = Mat::new_rows_cols_with_default(1500, 1500, CV_8UC3, Scalar::all(90.0)).unwrap();
    let error = MarkerModel::new(&huge).unwrap_err().to_string();
    assert!(
        error.contains("1500x1500") && error.contains("2000000"),
        "{error}"
    );
}

#[test]
fn a_wrong_model_image_is_not_detected() {
    let model = MarkerModel::new(&opencv_sample("pic1.png", IMREAD_COLOR)).unwrap();
    let scene = opencv_sample("box_in_scene.png", IMREAD_COLOR);
    let rejection = model
        .detect(&scene, None, &Cancel::never())
        .unwrap()
        .unwrap_err();
    assert!(
        matches!(
            rejection,
            Rejection::TooFewMatches { .. } | Rejection::TooFewInliers { .. }
        ),
        "{rejection}"
    );
}

#[test]
fn a_model_without_texture_is_refused_with_the_count() {
    let mut plain = Mat::new_rows_cols_with_default(300, 400, CV_8UC3, Scalar::all(128.0)).unwrap();
    opencv::imgproc::rectangle(
        &mut plain,
        Rect::new(100, 100, 200, 100),
        Scalar::all(20.0),
        -1,
        opencv::imgproc::LINE_8,
        0,
    )
    .unwrap();
    match MarkerModel::new(&plain) {
        Err(VisionError::TooFewModelFeatures { found, minimum }) => {
            assert!(found < minimum);
            assert_eq!(minimum, MIN_MODEL_FEATURES);
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn homographies_no_view_of_a_plane_produces_are_refused() {
    let corners = [
        Point2::new(-0.5, -0.5),
        Point2::new(199.5, -0.5),
        Point2::new(199.5, 99.5),
        Point2::new(-0.5, 99.5),
    ];
    // A perspective view: fine.
    let view = Matrix3::new(0.9, 0.1, 50.0, -0.05, 0.8, 40.0, 0.0004, 0.0002, 1.0);
    assert!(check_homography(&view, &corners).is_ok());
    // A mirror image (x flipped).
    let mirror = Matrix3::new(-1.0, 0.0, 300.0, 0.0, 1.0, 10.0, 0.0, 0.0, 1.0);
    assert_eq!(
        check_homography(&mirror, &corners),
        Err(Rejection::Mirrored)
    );
    // A corner beyond the horizon.
    let horizon = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -0.01, 0.0, 1.0);
    assert!(matches!(
        check_homography(&horizon, &corners),
        Err(Rejection::Degenerate(_))
    ));
    // A few pixels across.
    let tiny = Matrix3::new(0.05, 0.0, 10.0, 0.0, 0.05, 10.0, 0.0, 0.0, 1.0);
    assert!(matches!(
        check_homography(&tiny, &corners),
        Err(Rejection::Degenerate(_))
    ));
}
