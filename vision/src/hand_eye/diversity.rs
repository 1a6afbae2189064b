//! Is a pose set able to determine a hand-eye transform? The closed forms solve `A X = X B`
//! from the robot's relative motions between views, and the rotation part needs two motions
//! about different axes: with every turn about one axis (a robot that only spins its last
//! joint) the translation along that axis is undetermined, and with small turns the noise
//! wins. Refused before any solve, with what to change.

use nalgebra::Isometry3;

use crate::VisionError;

/// Fewer views leave the problem without redundancy (the closed forms need 3; refinement and
/// its covariance need more).
pub const MIN_SAMPLES: usize = 5;
/// The largest relative turn between two views must be at least this (degrees).
pub const MIN_TURN_DEG: f64 = 10.0;
/// Turns of at least [`MIN_TURN_DEG`] must have axes at least this far apart (degrees).
pub const MIN_AXIS_SPREAD_DEG: f64 = 15.0;

/// Checks the robot's poses (`A_k`, in the order of the samples).
pub fn check(robots: &[Isometry3<f64>]) -> Result<(), VisionError> {
    if robots.len() < MIN_SAMPLES {
        return Err(VisionError::DegenerateSamples {
            reason: format!(
                "{} samples, at least {MIN_SAMPLES} are needed (15 or more at well spread poses give a good calibration)",
                robots.len()
            ),
        });
    }
    let mut largest_turn: f64 = 0.0;
    let mut axes = Vec::new();
    for (i, first) in robots.iter().enumerate() {
        for second in &robots[i + 1..] {
            let motion = first.inverse() * second;
            let turn = motion.rotation.angle().to_degrees();
            largest_turn = largest_turn.max(turn);
            if turn >= MIN_TURN_DEG
                && let Some(axis) = motion.rotation.axis()
            {
                axes.push(axis.into_inner());
            }
        }
    }
    if largest_turn < MIN_TURN_DEG {
        return Err(VisionError::DegenerateSamples {
            reason: format!(
                "the orientation hardly changes between samples (the largest turn between two is {largest_turn:.1}°, at least {MIN_TURN_DEG}° is needed): tilt and turn the flange between views"
            ),
        });
    }
    // Axes are lines: a and -a are the same axis.
    let spread = axes
        .iter()
        .enumerate()
        .flat_map(|(i, a)| {
            axes[i + 1..]
                .iter()
                .map(move |b| a.dot(b).abs().min(1.0).acos())
        })
        .fold(0.0, f64::max)
        .to_degrees();
    if spread < MIN_AXIS_SPREAD_DEG {
        return Err(VisionError::DegenerateSamples {
            reason: format!(
                "every turn between samples is about nearly one axis (they differ by at most {spread:.1}°, at least {MIN_AXIS_SPREAD_DEG}° is needed): rotate about at least two different axes, not only the last joint"
            ),
        });
    }
    Ok(())
}
