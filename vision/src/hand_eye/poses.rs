//! Robot poses as they arrive from a controller: checked before anything is solved, since a
//! pose in millimetres gives a wrong calibration, not an error. (A rotation that is not one is
//! refused where it arrives: the API's unit quaternion, checked by its conversion.)

use nalgebra::Isometry3;

/// Farther than this from the base is not a robot cell in metres (a pose in millimetres is).
pub const MAX_TRANSLATION_M: f64 = 20.0;

/// A pose's own problems, as a phrase ("has a non-finite value", "...looks like millimetres").
pub fn check(pose: &Isometry3<f64>) -> Result<(), String> {
    let values = pose
        .translation
        .vector
        .iter()
        .chain(pose.rotation.coords.iter());
    if values.into_iter().any(|value| !value.is_finite()) {
        return Err("has a non-finite value".into());
    }
    let distance = pose.translation.vector.norm();
    if distance > MAX_TRANSLATION_M {
        return Err(format!(
            "is {distance:.1} m from the origin, farther than {MAX_TRANSLATION_M} m: translations are in metres (this looks like millimetres)"
        ));
    }
    Ok(())
}
