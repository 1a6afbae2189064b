//! Hand-eye calibration on simulated views with known truth: the board's corners projected
//! through a distorting lens with 0.3 px of noise, and robot poses reported with the robot's
//! own error (0.1 mm, 0.02° per axis), against OpenCV's closed forms on the same views.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::*;
use crate::test_support::bumblebee_eye;

const CORNER_NOISE_PX: f64 = 0.3;
const ROBOT_NOISE_M: f64 = 0.0001;
const ROBOT_NOISE_DEG: f64 = 0.02;

fn setup(mount: Mount) -> HandEyeSetup {
    let mut intrinsics = bumblebee_eye();
    intrinsics.distortion = vec![-0.12, 0.05, 0.0005, -0.0003, 0.0];
    HandEyeSetup {
        mount,
        intrinsics,
        board_points: (0..6)
            .flat_map(|row| {
                (0..9).map(move |column| {
                    Point3::new(f64::from(column) * 0.025, f64::from(row) * 0.025, 0.0)
                })
            })
            .collect(),
        corner_sigma_px: CORNER_NOISE_PX,
        robot_sigma_m: ROBOT_NOISE_M,
        robot_sigma_rad: ROBOT_NOISE_DEG.to_radians(),
    }
}

/// The board's centre on the board.
fn board_centre() -> Point3<f64> {
    Point3::new(0.1, 0.0625, 0.0)
}

/// A camera pose in the board's frame: looking at the board's centre from `distance`, within
/// `cone` of the board's normal (the board faces -z: the camera sits at negative z), with a
/// random roll about its optical axis.
fn board_t_camera(rng: &mut Xoshiro256PlusPlus, distance: f64, cone_deg: f64) -> Isometry3<f64> {
    let tilt = rng.random_range(0.0..cone_deg).to_radians();
    let heading = rng.random_range(0.0..std::f64::consts::TAU);
    let direction = Vector3::new(
        tilt.sin() * heading.cos(),
        tilt.sin() * heading.sin(),
        -tilt.cos(),
    );
    let eye = board_centre() + direction * distance;
    let z = (board_centre() - eye).normalize();
    let roll = rng.random_range(-0.6..0.6_f64);
    let up = Vector3::new(roll.sin(), roll.cos(), 0.0);
    let x = up.cross(&z).normalize();
    let y = z.cross(&x);
    let rotation = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

fn noisy(pose: &Isometry3<f64>, rng: &mut Xoshiro256PlusPlus) -> Isometry3<f64> {
    let metres = Normal::new(0.0, ROBOT_NOISE_M).unwrap();
    let radians = Normal::new(0.0, ROBOT_NOISE_DEG.to_radians()).unwrap();
    let mut draw = |normal: &Normal<f64>| {
        Vector3::new(normal.sample(rng), normal.sample(rng), normal.sample(rng))
    };
    let rotation = UnitQuaternion::from_scaled_axis(draw(&radians));
    pose * Isometry3::from_parts(Translation3::from(draw(&metres)), rotation)
}

fn corners(
    setup: &HandEyeSetup,
    camera_t_board: &Isometry3<f64>,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<Point2<f64>> {
    let noise = Normal::new(0.0, CORNER_NOISE_PX).unwrap();
    setup
        .board_points
        .iter()
        .map(|point| {
            let pixel = setup
                .intrinsics
                .project(&(camera_t_board * point).coords)
                .expect("the board in front of the camera");
            assert!(
                (0.0..1024.0).contains(&pixel.x) && (0.0..768.0).contains(&pixel.y),
                "{pixel:?}"
            );
            Point2::new(pixel.x + noise.sample(rng), pixel.y + noise.sample(rng))
        })
        .collect()
}

/// The true mount and `views` simulated samples of it, seeded.
fn simulate(mount: Mount, views: usize, seed: u64) -> (Isometry3<f64>, Vec<HandEyeSample>) {
    let setup = setup(mount);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    // A camera 12 cm out from the flange, turned; a board 0.6 m in front of the base, or on
    // the flange's tool plate.
    let truth = Isometry3::from_parts(
        Translation3::new(0.03, -0.05, 0.12),
        UnitQuaternion::from_euler_angles(0.2, -0.1, 1.2),
    );
    let fixed = Isometry3::from_parts(
        Translation3::new(0.6, 0.1, 0.05),
        UnitQuaternion::from_euler_angles(3.0, 0.1, 0.4),
    );
    let samples = (0..views)
        .map(|_| {
            let distance = rng.random_range(0.45..0.6);
            let board_t_camera = board_t_camera(&mut rng, distance, 35.0);
            let camera_t_board = board_t_camera.inverse();
            let base_t_flange = match mount {
                // base_T_camera = base_T_board · board_T_camera = base_T_flange · X.
                Mount::EyeInHand => fixed * board_t_camera * truth.inverse(),
                // base_T_camera · camera_T_board = base_T_flange · flange_T_board.
                Mount::EyeToHand => truth * camera_t_board * fixed.inverse(),
            };
            HandEyeSample {
                base_t_flange: noisy(&base_t_flange, &mut rng),
                corners: Some(corners(&setup, &camera_t_board, &mut rng)),
            }
        })
        .collect();
    (truth, samples)
}

/// Translation error (mm) and rotation error (degrees) of an estimate.
fn error(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let difference = truth.inverse() * estimate;
    (
        difference.translation.vector.norm() * 1e3,
        difference.rotation.angle().to_degrees(),
    )
}

fn compare_with_opencv(mount: Mount) {
    let setup = setup(mount);
    let seeds = 0..6u64;
    let mut ours = (0.0, 0.0);
    let mut theirs = [(0.0, 0.0); 5];
    let mut inside = 0;
    for seed in seeds.clone() {
        let (truth, samples) = simulate(mount, 15, 100 + seed);
        let calibration = calibrate(&setup, &samples).unwrap();
        let (mm, deg) = error(&calibration.transform, &truth);
        ours = (ours.0 + mm, ours.1 + deg);
        let (_, sigma_m) = calibration.sigma();
        inside += usize::from(mm <= 2.0 * 3f64.sqrt() * sigma_m * 1e3);
        assert!(calibration.rms_px < 1.0, "{}", calibration.rms_px);
        for (index, method) in ClosedForm::ALL.into_iter().enumerate() {
            let estimate = closed_form(&setup, &samples, method).unwrap();
            let (mm, deg) = error(&estimate, &truth);
            theirs[index] = (theirs[index].0 + mm, theirs[index].1 + deg);
        }
    }
    let seeds_run = seeds.count();
    let count = seeds_run as f64;
    let best_mm = theirs.iter().map(|e| e.0).fold(f64::INFINITY, f64::min) / count;
    let best_deg = theirs.iter().map(|e| e.1).fold(f64::INFINITY, f64::min) / count;
    let (ours_mm, ours_deg) = (ours.0 / count, ours.1 / count);
    println!(
        "{mount:?}: refined {ours_mm:.3} mm {ours_deg:.4}°; OpenCV's best {best_mm:.3} mm {best_deg:.4}°; {theirs:?}; within the 2σ ball {inside}/{count}"
    );
    assert!(
        ours_mm <= best_mm,
        "{ours_mm} mm against OpenCV's best {best_mm}"
    );
    assert!(
        ours_deg <= best_deg,
        "{ours_deg}° against OpenCV's best {best_deg}"
    );
    // These views (a 20x12.5 cm board at half a metre, f = 800 px) give about half a
    // millimetre; OpenCV's closed forms are three times off on them.
    assert!(ours_mm < 1.0 && ours_deg < 0.1, "{ours_mm} mm, {ours_deg}°");
    // The covariance is honest: the true error inside the reported 2σ (the ball around the
    // largest axis' σ) on all but at most one seed.
    assert!(inside + 1 >= seeds_run, "{inside} of {seeds_run} inside 2σ");
}

#[test]
fn an_arm_carried_camera_is_found_better_than_by_opencvs_best_closed_form() {
    compare_with_opencv(Mount::EyeInHand);
}

#[test]
fn a_camera_beside_the_arm_is_found_better_than_by_opencvs_best_closed_form() {
    compare_with_opencv(Mount::EyeToHand);
}

fn refusal(samples: &[HandEyeSample]) -> String {
    calibrate(&setup(Mount::EyeInHand), samples)
        .unwrap_err()
        .to_string()
}

#[test]
fn a_view_without_the_board_is_named() {
    let (_, mut samples) = simulate(Mount::EyeInHand, 8, 7);
    samples[3].corners = None;
    let message = refusal(&samples);
    assert!(
        message.starts_with("sample 3: the board was not found"),
        "{message}"
    );
}

#[test]
fn poses_in_millimetres_and_too_few_samples_are_refused() {
    let (_, mut samples) = simulate(Mount::EyeInHand, 8, 8);
    samples[5].base_t_flange.translation.vector *= 1000.0;
    let message = refusal(&samples);
    assert!(
        message.contains("sample 5") && message.contains("millimetres"),
        "{message}"
    );
    let (_, samples) = simulate(Mount::EyeInHand, 4, 9);
    let message = refusal(&samples);
    assert!(message.contains("4 samples, at least 5"), "{message}");
}

#[test]
fn turns_about_one_axis_or_barely_any_are_refused_before_solving() {
    let (_, template) = simulate(Mount::EyeInHand, 1, 10);
    let start = template[0].base_t_flange;
    let turned = |axis: Vector3<f64>, step_deg: f64| -> Vec<HandEyeSample> {
        (0..8)
            .map(|k| HandEyeSample {
                base_t_flange: start
                    * UnitQuaternion::from_scaled_axis(axis * (k as f64 * step_deg).to_radians()),
                corners: template[0].corners.clone(),
            })
            .collect()
    };
    let message = refusal(&turned(Vector3::z(), 20.0));
    assert!(message.contains("about nearly one axis"), "{message}");
    let message = refusal(&turned(Vector3::new(1.0, 1.0, 0.0).normalize(), 1.0));
    assert!(message.contains("hardly changes"), "{message}");
}

#[test]
fn a_matrix_that_is_not_a_rigid_transform_is_refused() {
    let mut rows = [
        1.0, 0.0, 0.0, 0.1, 0.0, 1.0, 0.0, 0.2, 0.0, 0.0, 1.0, 0.3, 0.0, 0.0, 0.0, 1.0,
    ];
    assert!(poses::from_matrix(&rows).is_ok());
    rows[0] = 1.01;
    let message = poses::from_matrix(&rows).unwrap_err();
    assert!(message.contains("not orthonormal"), "{message}");
    rows[0] = -1.0;
    let message = poses::from_matrix(&rows).unwrap_err();
    assert!(message.contains("determinant"), "{message}");
    rows[0] = 1.0;
    rows[12] = 0.5;
    assert!(poses::from_matrix(&rows).unwrap_err().contains("last row"));
    rows[12] = 0.0;
    rows[3] = f64::NAN;
    assert!(
        poses::from_matrix(&rows)
            .unwrap_err()
            .contains("non-finite")
    );
}
