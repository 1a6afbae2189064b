//! Pan-tilt head calibration accuracy on simulated views with known truth, beside the ideal
//! head (both axes through the optical centre, what rovisd assumed before) and OpenCV's
//! `calibrateHandEye` with the head taken as a robot whose two axes meet at one point:
//!
//!     cargo run --release -p rovis-sim --example pan_tilt_experiment -- [SEEDS] [POSES]
//!
//! For each of SEEDS seeds (default 50, from 1000: none of them a test's), POSES views
//! (default 15) of a 9x6 board of 25 mm squares 0.65 m in front of the FRIEND-like head
//! (`PanTiltRig::standard`: axes 6 and 4 cm off the optical centre, a fraction of a degree off
//! square), taken within ±16° of pan and ±12° of tilt, corners with 0.3 px of noise. The error
//! is the camera's pose error at every 10° of the head's whole range (±60° pan, -30..45°
//! tilt): the mean over seeds of the worst pose, and the worst of all. Prints Markdown, and how
//! often the true error at each pose lies inside the 2σ the calibration reports for it.

use std::process::ExitCode;

use nalgebra::{Isometry3, UnitQuaternion};
use rovis_sim::hand_eye::{PoseErrors, seeds_and_poses};
use rovis_sim::pan_tilt::PanTiltRig;
use rovis_vision::frames::CHI_SQUARED_6_95;
use rovis_vision::hand_eye::{ClosedForm, HandEyeSample, HandEyeSetup, Mount, closed_form, sigma};
use rovis_vision::pan_tilt::calibrate::{PanTiltSample, calibrate};
use rovis_vision::pan_tilt::chain::{Axis, PanTiltChain};

/// The chain OpenCV's hand-eye answer implies: `head_T_camera(p) = X⁻¹ · R(p) · X`, both axes
/// through the pivot `X⁻¹ · 0`, along the ideal head's axes turned by `X⁻¹`.
fn pivot_chain(flange_t_camera: &Isometry3<f64>) -> PanTiltChain {
    let inverse = flange_t_camera.inverse();
    let ideal = PanTiltChain::ideal();
    let pivot = inverse.translation.vector;
    PanTiltChain {
        pan: Axis::new(inverse.rotation * ideal.pan.direction.into_inner(), pivot),
        tilt: Axis::new(inverse.rotation * ideal.tilt.direction.into_inner(), pivot),
    }
}

fn main() -> ExitCode {
    let (seeds, poses) = match seeds_and_poses("pan_tilt_experiment") {
        Ok(counts) => counts,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::from(2);
        }
    };
    let rig = PanTiltRig::standard();
    let setup = rig.setup();
    let mut ours = PoseErrors::default();
    let mut ideal = PoseErrors::default();
    let mut theirs: Vec<PoseErrors> = ClosedForm::ALL
        .iter()
        .map(|_| PoseErrors::default())
        .collect();
    let (mut inside_rotation, mut inside_translation, mut inside_ellipsoid, mut judged) =
        (0, 0, 0, 0);
    for seed in 1000..1000 + seeds as u64 {
        let samples: Vec<PanTiltSample> = match rig.views(poses, seed) {
            Ok(views) => views.into_iter().map(|view| view.sample).collect(),
            Err(error) => {
                eprintln!("pan_tilt_experiment: {error}");
                return ExitCode::FAILURE;
            }
        };
        let calibration = match calibrate(&setup, &samples) {
            Ok(calibration) => calibration,
            Err(error) => {
                eprintln!("pan_tilt_experiment: seed {seed}: {error}");
                return ExitCode::FAILURE;
            }
        };
        ours.push(rig.error_of(&calibration.chain));
        ideal.push(rig.error_of(&PanTiltChain::ideal()));
        // The 2σ ball around the largest axis' σ at each pose (three axes: √3 of it).
        for (pose, mm, deg) in rig.errors_over_range(&calibration.chain) {
            let placed = calibration.head_t_camera(pose);
            let (sigma_rad, sigma_m) = sigma(&placed.covariance);
            inside_ellipsoid += usize::from(
                placed.mahalanobis_squared(&rig.truth.head_t_camera(pose)) <= CHI_SQUARED_6_95,
            );
            inside_rotation += usize::from(deg.to_radians() <= 2.0 * 3f64.sqrt() * sigma_rad);
            inside_translation += usize::from(mm / 1e3 <= 2.0 * 3f64.sqrt() * sigma_m);
            judged += 1;
        }
        // OpenCV: the head as a robot, its "flange" turned by the ideal head's rotation.
        let hand_eye = HandEyeSetup {
            mount: Mount::EyeInHand,
            intrinsics: setup.intrinsics.clone(),
            board_points: setup.board_points.clone(),
            corner_sigma_px: setup.corner_sigma_px,
            robot_sigma_m: 1e-6,
            robot_sigma_rad: 1e-6,
        };
        let robot_samples: Vec<HandEyeSample> = samples
            .iter()
            .map(|sample| HandEyeSample {
                base_t_flange: Isometry3::from_parts(
                    nalgebra::Translation3::identity(),
                    UnitQuaternion::from_rotation_matrix(&sample.pose.camera_to_head()),
                ),
                corners: sample.corners.clone(),
            })
            .collect();
        for (method, errors) in ClosedForm::ALL.into_iter().zip(&mut theirs) {
            match closed_form(&hand_eye, &robot_samples, method) {
                Ok(estimate) => errors.push(rig.error_of(&pivot_chain(&estimate))),
                Err(error) if seed == 1000 => {
                    eprintln!("pan_tilt_experiment: {method:?}: {error}")
                }
                Err(_) => {}
            }
        }
    }
    println!("\nPan-tilt head, {seeds} seeds x {poses} poses; worst pose over the whole range\n");
    println!("| method | mean mm | max mm | mean ° | max ° |");
    println!("| --- | --- | --- | --- | --- |");
    println!(
        "{}",
        ours.row("rovis (two-axis chain, refined on the corners)")
    );
    for (method, errors) in ClosedForm::ALL.into_iter().zip(&theirs) {
        println!(
            "{}",
            errors.row(&format!("OpenCV {method:?} (axes through one point)"))
        );
    }
    println!(
        "{}",
        ideal.row("ideal head (axes through the optical centre)")
    );
    println!(
        "\ntrue error inside the reported 2σ: rotation {inside_rotation}/{judged}, translation {inside_translation}/{judged}; inside the covariance's 95 % ellipsoid (six axes): {inside_ellipsoid}/{judged} (every pose of every seed)"
    );
    ExitCode::SUCCESS
}
