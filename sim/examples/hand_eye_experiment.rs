//! Hand-eye calibration accuracy on simulated views with known truth, side by side with
//! OpenCV's five closed forms on the same views:
//!
//!     cargo run --release -p rovis-sim --example hand_eye_experiment -- [SEEDS] [POSES]
//!
//! For each mount (eye in hand, eye to hand) and each of SEEDS seeds (default 50, from 1000:
//! none of them a test's), POSES views (default 15) of a 9x6 board of 25 mm squares at about
//! half a metre, corners with 0.3 px of noise through a distorting lens, robot poses reported
//! with 0.1 mm and 0.02° of error per axis. Prints, as Markdown, the mean and largest
//! translation and rotation error of the refined result and of each closed form, and how
//! often the true error lies inside the reported 2σ.

use std::process::ExitCode;

use rovis_sim::hand_eye::{HandEyeRig, PoseErrors, seeds_and_poses};
use rovis_vision::frames::{CHI_SQUARED_6_95, UncertainTransform};
use rovis_vision::hand_eye::{ClosedForm, HandEyeSample, Mount, calibrate, closed_form};

fn main() -> ExitCode {
    let (seeds, poses) = match seeds_and_poses("hand_eye_experiment") {
        Ok(counts) => counts,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(2);
        }
    };
    for mount in [Mount::EyeInHand, Mount::EyeToHand] {
        let rig = HandEyeRig::standard(mount, vec![-0.12, 0.05, 0.0005, -0.0003, 0.0]);
        let setup = rig.setup();
        let mut ours = PoseErrors::default();
        let mut theirs: Vec<PoseErrors> = ClosedForm::ALL
            .iter()
            .map(|_| PoseErrors::default())
            .collect();
        let (mut inside_rotation, mut inside_translation, mut inside_ellipsoid) = (0, 0, 0);
        for seed in 1000..1000 + seeds as u64 {
            let samples: Vec<HandEyeSample> = match rig.views(poses, seed) {
                Ok(views) => views.into_iter().map(|view| view.sample).collect(),
                Err(error) => {
                    eprintln!("hand_eye_experiment: {error}");
                    return ExitCode::FAILURE;
                }
            };
            let calibration = match calibrate(&setup, &samples) {
                Ok(calibration) => calibration,
                Err(error) => {
                    eprintln!("hand_eye_experiment: seed {seed}: {error}");
                    return ExitCode::FAILURE;
                }
            };
            let (mm, deg) = rig.error_of(&calibration.transform);
            ours.push((mm, deg));
            // The 2σ ball around the largest axis' σ (three axes: √3 of it).
            let (sigma_rad, sigma_m) = calibration.sigma();
            inside_rotation += usize::from(deg.to_radians() <= 2.0 * 3f64.sqrt() * sigma_rad);
            inside_translation += usize::from(mm / 1e3 <= 2.0 * 3f64.sqrt() * sigma_m);
            // All six axes with their correlations.
            let estimate = UncertainTransform {
                transform: calibration.transform,
                covariance: calibration.covariance,
            };
            inside_ellipsoid +=
                usize::from(estimate.mahalanobis_squared(&rig.truth) <= CHI_SQUARED_6_95);
            for (method, errors) in ClosedForm::ALL.into_iter().zip(&mut theirs) {
                match closed_form(&setup, &samples, method) {
                    Ok(estimate) => errors.push(rig.error_of(&estimate)),
                    Err(error) => {
                        eprintln!("hand_eye_experiment: {method:?}, seed {seed}: {error}")
                    }
                }
            }
        }
        println!("\n{mount:?}, {seeds} seeds x {poses} poses\n");
        println!("| method | mean mm | max mm | mean ° | max ° |");
        println!("| --- | --- | --- | --- | --- |");
        println!("{}", ours.row("rovis (refined, robot poses as variables)"));
        for (method, errors) in ClosedForm::ALL.into_iter().zip(&theirs) {
            println!("{}", errors.row(&format!("OpenCV {method:?}")));
        }
        println!(
            "\ntrue error inside the reported 2σ: rotation {inside_rotation}/{seeds}, translation {inside_translation}/{seeds}; inside the covariance's 95 % ellipsoid (six axes): {inside_ellipsoid}/{seeds}"
        );
    }
    ExitCode::SUCCESS
}
