use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use super::*;
use crate::segment::{DEFAULT_NOISE_DISTANCE, built_in_references};
use crate::sim::{Illumination, PanTilt, StereoRig, SyntheticStereoCamera};
use crate::stereo::camera_model::PinholeIntrinsics;

fn bumblebee() -> CameraCalibration {
    CameraCalibration::ideal_stereo(
        PinholeIntrinsics {
            width: 1024,
            height: 768,
            fx: 800.0,
            fy: 800.0,
            cx: 511.5,
            cy: 383.5,
            distortion: vec![],
        },
        0.12,
        "test",
    )
}

#[test]
fn triangulation_recovers_known_points_and_degrades_with_noise_as_expected() {
    let calibration = bumblebee();
    let stereo = calibration.stereo.clone().unwrap();
    let projections = (stereo.projection_left, stereo.projection_right);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.3).unwrap();
    let mut depth_errors = Vec::new();
    for index in 0..200 {
        let point = Vector3::new(
            -0.3 + 0.003 * f64::from(index),
            -0.2 + 0.002 * f64::from(index),
            0.6 + 0.004 * f64::from(index),
        );
        let left = project(&projections.0, &point);
        let right = project(&projections.1, &point);
        let exact = triangulate(&projections, left, right);
        assert!((exact - point).norm() < 1e-9, "{exact} vs {point}");
        let noisy = |pixel: Point2<f64>, rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
            Point2::new(pixel.x + noise.sample(rng), pixel.y + noise.sample(rng))
        };
        let estimate = triangulate(&projections, noisy(left, &mut rng), noisy(right, &mut rng));
        depth_errors.push(((estimate.z - point.z) / (point.z * point.z)).powi(2));
    }
    // Depth error over Z^2 has standard deviation sqrt(2) sigma / (f B).
    let measured = (depth_errors.iter().sum::<f64>() / depth_errors.len() as f64).sqrt();
    let expected = std::f64::consts::SQRT_2 * 0.3 / (800.0 * 0.12);
    assert!(
        (measured / expected - 1.0).abs() < 0.25,
        "{measured} vs {expected}"
    );
}

#[test]
fn the_synthetic_scene_is_reconstructed_within_millimetres() {
    let mut camera = SyntheticStereoCamera::new(
        StereoRig::default(),
        Illumination::OFFICE,
        PanTilt::FRIDGE_VIEW,
        3,
    )
    .unwrap();
    let pair = camera.render(1).unwrap();
    let truth = camera.ground_truth().unwrap();
    let classifier = ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE);
    let union = truth
        .iter()
        .filter_map(|object| object.left_bbox)
        .reduce(|a, b| a | b)
        .unwrap();
    let roi = expand_within(union, 30, pair.left.cols(), pair.left.rows());
    let result = reconstruct(
        &pair.left,
        &pair.right,
        camera.calibration(),
        roi,
        &SegmentParams::default(),
        &classifier,
    )
    .unwrap();
    assert!(result.unmatched.is_empty(), "{:?}", result.unmatched);
    for object in &truth {
        let found = result
            .objects
            .iter()
            .find(|found| (found.left.object.bbox & object.left_bbox.unwrap()).area() > 0)
            .unwrap_or_else(|| panic!("{} not reconstructed", object.name));
        let error = (found.position_m - object.position_m).abs();
        assert!(error.max() < 0.006, "{}: {error} off", object.name);
        if let Some(height) = found.height_m {
            assert!(
                (height - object.height_m).abs() < 0.006,
                "{} height {height}",
                object.name
            );
        }
        if let Some(width) = found.width_m {
            assert!(
                (width - object.width_m).abs() < 0.006,
                "{} width {width}",
                object.name
            );
        }
        assert!(found.reprojection_error_px < 2.0);
        assert!(found.depth_sigma_m > 0.0 && found.depth_sigma_m < 0.02);
    }
}
