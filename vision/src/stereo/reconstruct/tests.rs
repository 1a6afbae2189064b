use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use super::*;
use crate::test_support::bumblebee_eye;

fn bumblebee() -> CameraCalibration {
    CameraCalibration::ideal_stereo(bumblebee_eye(), 0.12, "test")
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
