//! Robot poses as they arrive from a controller: checked before anything is solved, since a
//! pose in millimetres or a rotation that is not one gives a wrong calibration, not an error.

use nalgebra::{Isometry3, Matrix3, Matrix4, Translation3, UnitQuaternion};

/// Farther than this from the base is not a robot cell in metres (a pose in millimetres is).
pub const MAX_TRANSLATION_M: f64 = 20.0;
/// How far a rotation matrix may be from orthonormal (Frobenius norm of RᵀR − I).
const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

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

/// A pose from a 4x4 homogeneous matrix (row-major, metres), refusing what is not a rigid
/// transform: a rotation that is not orthonormal with determinant +1, a last row other than
/// 0 0 0 1, non-finite values.
pub fn from_matrix(rows: &[f64; 16]) -> Result<Isometry3<f64>, String> {
    if rows.iter().any(|value| !value.is_finite()) {
        return Err("has a non-finite value".into());
    }
    let matrix = Matrix4::from_row_slice(rows);
    let last_row = [
        matrix[(3, 0)],
        matrix[(3, 1)],
        matrix[(3, 2)],
        matrix[(3, 3)],
    ];
    if last_row != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!("has the last row {last_row:?}, not [0, 0, 0, 1]"));
    }
    let rotation: Matrix3<f64> = matrix.fixed_view::<3, 3>(0, 0).into_owned();
    let error = (rotation.transpose() * rotation - Matrix3::identity()).norm();
    if error > ORTHONORMAL_TOLERANCE || rotation.determinant() < 0.0 {
        return Err(format!(
            "has a rotation that is not orthonormal with determinant +1 (|RᵀR − I| = {error:.2e}, det = {:.6}): give the controller's pose at full precision",
            rotation.determinant()
        ));
    }
    let pose = Isometry3::from_parts(
        Translation3::new(matrix[(0, 3)], matrix[(1, 3)], matrix[(2, 3)]),
        UnitQuaternion::from_matrix(&rotation),
    );
    check(&pose)?;
    Ok(pose)
}
