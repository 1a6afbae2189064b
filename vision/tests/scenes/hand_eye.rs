//! Hand-eye calibration on the simulator's views with known truth: corners projected through a
//! distorting lens with 0.3 px of noise and robot poses reported with a good arm's error
//! (0.1 mm, 0.02° per axis), against OpenCV's five closed forms on the same views; and from
//! rendered images through the corner finder.

use nalgebra::{UnitQuaternion, Vector3};
use rovis_sim::hand_eye::{HandEyeRig, ViewNoise};
use rovis_vision::hand_eye::{
    ClosedForm, HandEyeSample, Mount, board_corners, calibrate, closed_form,
};

/// Seeds of these tests; the accuracy experiment uses others.
const SEEDS: std::ops::Range<u64> = 100..106;

fn distorting(mount: Mount) -> HandEyeRig {
    HandEyeRig::standard(mount, vec![-0.12, 0.05, 0.0005, -0.0003, 0.0])
}

fn compare_with_opencv(mount: Mount) {
    let rig = distorting(mount);
    let setup = rig.setup();
    let mut ours = (0.0, 0.0);
    let mut theirs = [(0.0, 0.0); 5];
    let mut inside = 0;
    for seed in SEEDS {
        let samples: Vec<HandEyeSample> = rig
            .views(15, seed)
            .unwrap()
            .into_iter()
            .map(|view| view.sample)
            .collect();
        let calibration = calibrate(&setup, &samples).unwrap();
        let (mm, deg) = rig.error_of(&calibration.transform);
        ours = (ours.0 + mm, ours.1 + deg);
        let (_, sigma_m) = calibration.sigma();
        inside += usize::from(mm <= 2.0 * 3f64.sqrt() * sigma_m * 1e3);
        assert!(calibration.rms_px < 1.0, "{}", calibration.rms_px);
        for (index, method) in ClosedForm::ALL.into_iter().enumerate() {
            let estimate = closed_form(&setup, &samples, method).unwrap();
            let (mm, deg) = rig.error_of(&estimate);
            theirs[index] = (theirs[index].0 + mm, theirs[index].1 + deg);
        }
    }
    let seeds = SEEDS.count();
    let count = seeds as f64;
    let best_mm = theirs.iter().map(|e| e.0).fold(f64::INFINITY, f64::min) / count;
    let best_deg = theirs.iter().map(|e| e.1).fold(f64::INFINITY, f64::min) / count;
    let (ours_mm, ours_deg) = (ours.0 / count, ours.1 / count);
    println!(
        "{mount:?}: refined {ours_mm:.3} mm {ours_deg:.4}°; OpenCV's best {best_mm:.3} mm {best_deg:.4}°; inside 2σ {inside}/{seeds}"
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
    // millimetre; OpenCV's closed forms are about three times off on them.
    assert!(ours_mm < 1.0 && ours_deg < 0.1, "{ours_mm} mm, {ours_deg}°");
    // The covariance is honest: the true error inside the reported 2σ (the ball around the
    // largest axis' σ) on all but at most one seed.
    assert!(inside + 1 >= seeds, "{inside} of {seeds} inside 2σ");
}

#[test]
fn an_arm_carried_camera_is_found_better_than_by_opencvs_best_closed_form() {
    compare_with_opencv(Mount::EyeInHand);
}

#[test]
fn a_camera_beside_the_arm_is_found_better_than_by_opencvs_best_closed_form() {
    compare_with_opencv(Mount::EyeToHand);
}

#[test]
fn rendered_views_through_the_corner_finder_calibrate_within_a_millimetre() {
    let mut rig = HandEyeRig::standard(Mount::EyeInHand, Vec::new());
    rig.noise = ViewNoise {
        corner_px: 0.3,
        ..ViewNoise::TYPICAL
    };
    let pattern = rig.pattern();
    let samples: Vec<HandEyeSample> = rig
        .views(15, 7)
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(index, view)| {
            let image = rig.render(&view.camera_t_board, 2.0, index as u64).unwrap();
            let corners = board_corners(&image, &pattern).unwrap();
            HandEyeSample {
                base_t_flange: view.sample.base_t_flange,
                corners,
            }
        })
        .collect();
    let calibration = calibrate(&rig.setup(), &samples).unwrap();
    let (mm, deg) = rig.error_of(&calibration.transform);
    let opencv: Vec<(f64, f64)> = ClosedForm::ALL
        .into_iter()
        .map(|method| rig.error_of(&closed_form(&rig.setup(), &samples, method).unwrap()))
        .collect();
    println!(
        "rendered: {mm:.3} mm {deg:.4}°, rms {:.3} px, sigma {:?}; OpenCV {opencv:?}",
        calibration.rms_px,
        calibration.sigma()
    );
    assert!(
        mm < 1.0 && deg < 0.1,
        "{mm} mm, {deg}°, rms {} px",
        calibration.rms_px
    );
    assert!(calibration.rms_px < 0.6, "{}", calibration.rms_px);
}

fn refusal(samples: &[HandEyeSample]) -> String {
    calibrate(&distorting(Mount::EyeInHand).setup(), samples)
        .unwrap_err()
        .to_string()
}

fn samples(count: usize, seed: u64) -> Vec<HandEyeSample> {
    distorting(Mount::EyeInHand)
        .views(count, seed)
        .unwrap()
        .into_iter()
        .map(|view| view.sample)
        .collect()
}

#[test]
fn a_view_without_the_board_is_named() {
    let mut samples = samples(8, 7);
    samples[3].corners = None;
    let message = refusal(&samples);
    assert!(
        message.starts_with("sample 3: the board was not found"),
        "{message}"
    );
}

#[test]
fn poses_in_millimetres_and_too_few_samples_are_refused() {
    let mut many = samples(8, 8);
    many[5].base_t_flange.translation.vector *= 1000.0;
    let message = refusal(&many);
    assert!(
        message.contains("sample 5") && message.contains("millimetres"),
        "{message}"
    );
    let message = refusal(&samples(4, 9));
    assert!(message.contains("4 samples, at least 5"), "{message}");
    // The refinement's cost is bounded before it starts.
    let message = refusal(&samples(61, 9));
    assert!(message.contains("at most 60 views"), "{message}");
}

#[test]
fn turns_about_one_axis_or_barely_any_are_refused_before_solving() {
    let template = samples(1, 10).remove(0);
    let turned = |axis: Vector3<f64>, step_deg: f64| -> Vec<HandEyeSample> {
        (0..8)
            .map(|k| HandEyeSample {
                base_t_flange: template.base_t_flange
                    * UnitQuaternion::from_scaled_axis(axis * (k as f64 * step_deg).to_radians()),
                corners: template.corners.clone(),
            })
            .collect()
    };
    let message = refusal(&turned(Vector3::z(), 20.0));
    assert!(message.contains("about nearly one axis"), "{message}");
    let message = refusal(&turned(Vector3::new(1.0, 1.0, 0.0).normalize(), 1.0));
    assert!(message.contains("hardly changes"), "{message}");
}
