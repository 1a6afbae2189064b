//! The robust Gauss-Newton fit both models use, and the geometry of rays and axes.

use nalgebra::{DMatrix, DVector, Vector3};

/// Tukey's constant, in robust standard deviations.
pub(super) const TUKEY: f64 = 4.685;

/// Gauss-Newton iterations of a robust fit (the weights are renewed at each).
pub(super) const ITERATIONS: usize = 12;

/// The smallest residual scale assumed: edges are never located better than this.
pub(super) const MIN_SCALE_PX: f64 = 0.05;

/// A fitted model's result: the named points (rectified left-camera frame, metres) and the
/// standard error of the depth of the first.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fitted {
    pub points: Vec<(&'static str, Vector3<f64>)>,
    pub depth_sigma_m: f64,
    /// Share of the edges within three residual scales of the model (the rest were occluded
    /// or noise).
    pub inliers: f64,
}

/// How a robust fit weighs a residual of `u` robust standard deviations.
#[derive(Debug, Clone, Copy)]
pub(super) enum Loss {
    /// Quadratic near zero, linear beyond: convex, so a fit from a rough start cannot lose
    /// the answer; for edges that all belong to the object.
    Huber,
    /// Redescending: far residuals weigh nothing; for edges some of which may belong to an
    /// occluding object, from a start that is already near.
    Tukey,
}

impl Loss {
    fn weight(self, u: f64) -> f64 {
        match self {
            Loss::Huber => {
                const K: f64 = 1.345;
                if u.abs() <= K { 1.0 } else { K / u.abs() }
            }
            Loss::Tukey => {
                let v = u / TUKEY;
                if v.abs() < 1.0 {
                    (1.0 - v * v).powi(2)
                } else {
                    0.0
                }
            }
        }
    }
}

/// Robust Gauss-Newton: minimises Σ importance ρ(residual / scale) over `parameters`, the
/// scale re-estimated (MAD) every iteration. Returns the parameters, the residual scale, the
/// weighted normal matrix's inverse (the parameters' covariance over the scale squared) and
/// the share of residuals within three scales.
pub(super) fn robust_fit(
    mut parameters: DVector<f64>,
    residuals: impl Fn(&DVector<f64>) -> Vec<f64>,
    importance: &[f64],
    loss: Loss,
) -> Option<(DVector<f64>, f64, DMatrix<f64>, f64)> {
    let unknowns = parameters.len();
    let mut scale = f64::INFINITY;
    let mut inverse = DMatrix::identity(unknowns, unknowns);
    let mut r0 = Vec::new();
    for iteration in 0..ITERATIONS {
        r0 = residuals(&parameters);
        if r0.len() < unknowns + 2 || r0.len() != importance.len() {
            return None;
        }
        let mut sorted: Vec<f64> = r0.iter().map(|value| value.abs()).collect();
        sorted.sort_by(f64::total_cmp);
        let mad = sorted[sorted.len() / 2] * 1.4826;
        // The first pass takes every residual at a generous scale so that a far start still
        // sees where the majority lies.
        scale = if iteration == 0 {
            (mad * 3.0).max(MIN_SCALE_PX)
        } else {
            mad.max(MIN_SCALE_PX)
        };
        let weights: Vec<f64> = r0
            .iter()
            .zip(importance)
            .map(|(value, importance)| importance * loss.weight(value / scale))
            .collect();
        let mut jacobian = DMatrix::zeros(r0.len(), unknowns);
        for column in 0..unknowns {
            let step = 1e-7 * (1.0 + parameters[column].abs());
            let mut moved = parameters.clone();
            moved[column] += step;
            let r1 = residuals(&moved);
            if r1.len() != r0.len() {
                return None;
            }
            for row in 0..r0.len() {
                jacobian[(row, column)] = (r1[row] - r0[row]) / step;
            }
        }
        let mut normal = DMatrix::zeros(unknowns, unknowns);
        let mut gradient = DVector::zeros(unknowns);
        for row in 0..r0.len() {
            let j = jacobian.row(row);
            normal += weights[row] * j.transpose() * j;
            gradient += weights[row] * r0[row] * j.transpose();
        }
        // A little damping keeps directions the data do not constrain where they started.
        let damped = &normal + DMatrix::identity(unknowns, unknowns) * (normal.trace() * 1e-9);
        inverse = damped.clone().try_inverse()?;
        let update = &inverse * gradient;
        parameters -= &update;
        if update.norm() < 1e-10 {
            break;
        }
    }
    let inliers =
        r0.iter().filter(|value| value.abs() < 3.0 * scale).count() as f64 / r0.len().max(1) as f64;
    Some((parameters, scale, inverse, inliers))
}

/// The closest point on the line (point, direction) to the ray from `centre` along `ray`, and
/// the distance between the two lines.
pub(super) fn closest_on_line(
    point: &Vector3<f64>,
    direction: &Vector3<f64>,
    centre: &Vector3<f64>,
    ray: &Vector3<f64>,
) -> (f64, f64) {
    let w = point - centre;
    let (a, b, c) = (direction.dot(direction), direction.dot(ray), ray.dot(ray));
    let (d, e) = (direction.dot(&w), ray.dot(&w));
    let denominator = a * c - b * b;
    let t = if denominator.abs() > 1e-15 {
        (b * e - c * d) / denominator
    } else {
        0.0
    };
    let cross = direction.cross(ray);
    let distance = if cross.norm() > 1e-15 {
        w.dot(&cross).abs() / cross.norm()
    } else {
        (w - ray * (e / c)).norm()
    };
    (t, distance)
}
