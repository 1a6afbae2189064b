//! Rigid transforms between named frames with their uncertainty, and points carried through
//! them: what turns a point in a camera's optical frame, with its stereo covariance, into the
//! same point in the robot's base frame with a covariance that also holds the hand-eye
//! calibration's and the robot pose's.
//!
//! A transform's covariance is that of a small perturbation on its right, rotation vector
//! (rad) then translation (m), in the child frame's axes: `a_T_b = â_T_b · exp(δ)` with
//! `exp(δ) x = R(δ_ω) x + δ_v`. That is the hand-eye refinement's convention, so a calibrated
//! mount's covariance is used as it comes. Propagation is first order: the rotations' errors
//! here are hundredths of a degree, where it is exact to far below a micrometre.

use nalgebra::{
    Isometry3, Matrix3, Matrix3x6, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6,
};

/// The right perturbation of six numbers, rotation vector (rad) then translation (m):
/// `exp(δ) x = R(δ_ω) x + δ_v`, the convention of every covariance here.
pub fn exp(delta: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(delta[3], delta[4], delta[5]),
        UnitQuaternion::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2])),
    )
}

/// The six numbers of a perturbation: [`exp`]'s inverse.
pub fn log(perturbation: &Isometry3<f64>) -> Vector6<f64> {
    let rotation = perturbation.rotation.scaled_axis();
    let translation = perturbation.translation.vector;
    Vector6::new(
        rotation.x,
        rotation.y,
        rotation.z,
        translation.x,
        translation.y,
        translation.z,
    )
}

/// `parent_T_child` with the covariance of its right perturbation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertainTransform {
    pub transform: Isometry3<f64>,
    pub covariance: Matrix6<f64>,
}

impl UncertainTransform {
    /// A transform known exactly (a frame defined by it, or an uncertainty not known).
    pub fn exact(transform: Isometry3<f64>) -> Self {
        Self {
            transform,
            covariance: Matrix6::zeros(),
        }
    }

    /// A pose whose every axis is off by about `sigma_rad` and `sigma_m`, independently: how a
    /// robot controller's accuracy is stated.
    pub fn isotropic(transform: Isometry3<f64>, sigma_rad: f64, sigma_m: f64) -> Self {
        let mut covariance = Matrix6::zeros();
        for axis in 0..3 {
            covariance[(axis, axis)] = sigma_rad * sigma_rad;
            covariance[(axis + 3, axis + 3)] = sigma_m * sigma_m;
        }
        Self {
            transform,
            covariance,
        }
    }

    /// `a_T_b · b_T_c = a_T_c`, the two errors independent. `exp(δ₁) · T₂ = T₂ · exp(Ad(T₂⁻¹) δ₁)`
    /// moves the left transform's perturbation to the right of the product.
    pub fn then(&self, next: &UncertainTransform) -> UncertainTransform {
        let moved = adjoint(&next.transform.inverse());
        UncertainTransform {
            transform: self.transform * next.transform,
            covariance: symmetric(moved * self.covariance * moved.transpose() + next.covariance),
        }
    }

    /// The squared Mahalanobis distance of `truth` from this estimate, all six axes at once
    /// (`truth = T̂ · exp(δ)`): below [`CHI_SQUARED_6_95`] for 95 % of true poses when the
    /// covariance is honest, axis by axis and in their correlations.
    pub fn mahalanobis_squared(&self, truth: &Isometry3<f64>) -> f64 {
        let delta = log(&(self.transform.inverse() * truth));
        match self.covariance.try_inverse() {
            Some(inverse) => (delta.transpose() * inverse * delta)[(0, 0)],
            None => f64::INFINITY,
        }
    }

    /// A point in the child frame with its covariance, in the parent frame with its covariance:
    /// the point's own, turned, plus what the transform's error moves it by.
    pub fn point(&self, point: &Vector3<f64>, covariance: &Matrix3<f64>) -> UncertainPoint {
        let rotation = self.transform.rotation.to_rotation_matrix().into_inner();
        // d(R̂ (R(ω) p + v) + t̂) / d(ω, v) at 0 = R̂ [-[p]×, I].
        let mut jacobian = Matrix3x6::zeros();
        jacobian
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(-rotation * point.cross_matrix()));
        jacobian.fixed_view_mut::<3, 3>(0, 3).copy_from(&rotation);
        UncertainPoint {
            position: self.transform.transform_point(&(*point).into()).coords,
            covariance: symmetric(
                rotation * covariance * rotation.transpose()
                    + jacobian * self.covariance * jacobian.transpose(),
            ),
        }
    }
}

/// A point and its 3x3 covariance (m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UncertainPoint {
    pub position: Vector3<f64>,
    pub covariance: Matrix3<f64>,
}

impl UncertainPoint {
    /// The squared Mahalanobis distance of `truth` from the point: below 7.81 for 95 % of
    /// true positions when the covariance is honest (χ² with three degrees of freedom).
    pub fn mahalanobis_squared(&self, truth: &Vector3<f64>) -> f64 {
        let error = truth - self.position;
        match self.covariance.try_inverse() {
            Some(inverse) => (error.transpose() * inverse * error)[(0, 0)],
            None => f64::INFINITY,
        }
    }
}

/// `m` made exactly symmetric: products like `J Σ Jᵀ` are symmetric only to rounding, and a
/// consumer's Cholesky (or an equality check) should not see the difference.
pub fn symmetric<const N: usize>(m: nalgebra::SMatrix<f64, N, N>) -> nalgebra::SMatrix<f64, N, N> {
    (m + m.transpose()) * 0.5
}

/// The χ² quantile with three degrees of freedom that 95 % of honest errors stay below.
pub const CHI_SQUARED_3_95: f64 = 7.815;
/// With six (a pose's).
pub const CHI_SQUARED_6_95: f64 = 12.592;

/// How a transform's adjoint moves a right perturbation (ω, v) through it:
/// `T exp(δ) T⁻¹ = exp(Ad(T) δ)`, `Ad(T) = [R 0; [t]×R R]`.
fn adjoint(transform: &Isometry3<f64>) -> Matrix6<f64> {
    let rotation = transform.rotation.to_rotation_matrix().into_inner();
    let translation = transform.translation.vector;
    let mut adjoint = Matrix6::zeros();
    adjoint.fixed_view_mut::<3, 3>(0, 0).copy_from(&rotation);
    adjoint
        .fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(translation.cross_matrix() * rotation));
    adjoint.fixed_view_mut::<3, 3>(3, 3).copy_from(&rotation);
    adjoint
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    use super::*;

    fn pose(roll: f64, pitch: f64, yaw: f64, x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    /// A covariance with correlations between every pair of axes.
    fn covariance(scale_rad: f64, scale_m: f64) -> Matrix6<f64> {
        // Lower triangular with a positive diagonal: a valid Cholesky factor.
        let factor = Matrix6::from_fn(|row, column| {
            let scale = if row < 3 { scale_rad } else { scale_m };
            match row.cmp(&column) {
                std::cmp::Ordering::Less => 0.0,
                std::cmp::Ordering::Equal => scale,
                std::cmp::Ordering::Greater => scale * ((row * 7 + column * 3) % 5) as f64 * 0.2,
            }
        });
        factor * factor.transpose()
    }

    /// Sampled errors on both transforms and the point give the covariances `then` and `point`
    /// predict: the check that the adjoint's order and signs are right.
    #[test]
    fn sampled_errors_spread_as_the_propagated_covariance_says() {
        let base_t_flange = UncertainTransform {
            transform: pose(0.4, -1.1, 2.0, 0.5, -0.2, 0.9),
            covariance: covariance(2e-4, 1e-4),
        };
        let flange_t_camera = UncertainTransform {
            transform: pose(-0.2, 0.3, 1.4, 0.03, 0.08, 0.12),
            covariance: covariance(5e-4, 3e-4),
        };
        let point = Vector3::new(0.1, -0.05, 0.8);
        let point_covariance = Matrix3::new(4e-7, 1e-7, 0.0, 1e-7, 3e-7, 2e-7, 0.0, 2e-7, 9e-7);
        let predicted = base_t_flange
            .then(&flange_t_camera)
            .point(&point, &point_covariance);

        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let standard = Normal::new(0.0, 1.0).unwrap();
        let draw = |covariance: &Matrix6<f64>, rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
            let factor = covariance.cholesky().unwrap().l();
            let unit = nalgebra::Vector6::from_fn(|_, _| standard.sample(rng));
            let delta = factor * unit;
            exp(delta.as_slice())
        };
        let point_factor = point_covariance.cholesky().unwrap().l();
        let count = 40_000;
        let samples: Vec<Vector3<f64>> = (0..count)
            .map(|_| {
                let a = base_t_flange.transform * draw(&base_t_flange.covariance, &mut rng);
                let x = flange_t_camera.transform * draw(&flange_t_camera.covariance, &mut rng);
                let p = point + point_factor * Vector3::from_fn(|_, _| standard.sample(&mut rng));
                (a * x).transform_point(&p.into()).coords
            })
            .collect();
        let mean = samples.iter().sum::<Vector3<f64>>() / count as f64;
        let sampled = samples
            .iter()
            .map(|sample| (sample - mean) * (sample - mean).transpose())
            .sum::<Matrix3<f64>>()
            / count as f64;
        assert!(
            (mean - predicted.position).norm() < 1e-4,
            "{mean} {}",
            predicted.position
        );
        let difference = (sampled - predicted.covariance).norm() / predicted.covariance.norm();
        assert!(
            difference < 0.03,
            "sampled {sampled}\npredicted {}",
            predicted.covariance
        );
        // Honest: about 95 % of the sampled points lie inside the 95 % ellipsoid.
        let inside = samples
            .iter()
            .filter(|sample| predicted.mahalanobis_squared(sample) <= CHI_SQUARED_3_95)
            .count() as f64
            / count as f64;
        assert!((0.94..0.96).contains(&inside), "{inside}");
    }

    /// Poses drawn from a covariance land inside its 95 % ellipsoid 95 % of the time.
    #[test]
    fn sampled_poses_lie_inside_the_six_axis_ellipsoid_as_often_as_stated() {
        let estimate = UncertainTransform {
            transform: pose(0.4, -1.1, 2.0, 0.5, -0.2, 0.9),
            covariance: covariance(2e-3, 1e-3),
        };
        let factor = estimate.covariance.cholesky().unwrap().l();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
        let standard = Normal::new(0.0, 1.0).unwrap();
        let count = 20_000;
        let inside = (0..count)
            .filter(|_| {
                let delta = factor * nalgebra::Vector6::from_fn(|_, _| standard.sample(&mut rng));
                let truth = estimate.transform * exp(delta.as_slice());
                estimate.mahalanobis_squared(&truth) <= CHI_SQUARED_6_95
            })
            .count() as f64
            / f64::from(count);
        assert!((0.94..0.96).contains(&inside), "{inside}");
    }

    #[test]
    fn an_exact_transform_only_turns_the_points_covariance() {
        let transform =
            UncertainTransform::exact(pose(0.0, 0.0, std::f64::consts::FRAC_PI_2, 1.0, 2.0, 3.0));
        let covariance = Matrix3::from_diagonal(&Vector3::new(1e-6, 4e-6, 9e-6));
        let moved = transform.point(&Vector3::new(1.0, 0.0, 0.0), &covariance);
        assert!((moved.position - Vector3::new(1.0, 3.0, 3.0)).norm() < 1e-12);
        // A quarter turn about z swaps the x and y variances.
        let expected = Matrix3::from_diagonal(&Vector3::new(4e-6, 1e-6, 9e-6));
        assert!(
            (moved.covariance - expected).norm() < 1e-18,
            "{}",
            moved.covariance
        );
    }

    #[test]
    fn a_stated_robot_accuracy_is_independent_per_axis() {
        let robot = UncertainTransform::isotropic(Isometry3::identity(), 3.5e-4, 1e-4);
        let moved = robot.point(&Vector3::zeros(), &Matrix3::zeros());
        // At the flange's origin only the translation's error moves the point.
        assert!((moved.covariance - Matrix3::identity() * 1e-8).norm() < 1e-20);
        assert_eq!(
            UncertainPoint {
                position: Vector3::zeros(),
                covariance: Matrix3::zeros()
            }
            .mahalanobis_squared(&Vector3::x()),
            f64::INFINITY
        );
    }
}
