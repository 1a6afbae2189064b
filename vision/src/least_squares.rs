//! Levenberg–Marquardt for the calibrations' bundle adjustments (hand-eye, the pan-tilt head):
//! one loop, the problem saying what its state, residuals and steps are. States move on their
//! own manifolds (a pose by a perturbation on its right), so a step is applied by the problem,
//! not added.

use nalgebra::{DMatrix, DVector};

/// Central-difference step for a numerical Jacobian (radians or metres).
pub const STEP: f64 = 1e-7;

/// A least-squares problem over a state moved by steps of `parameters()` numbers.
pub trait Problem {
    type State: Clone;

    fn parameters(&self) -> usize;

    fn residuals(&self, state: &Self::State) -> Vec<f64>;

    /// The state moved by `step`.
    fn moved(&self, state: &Self::State, step: &[f64]) -> Self::State;

    /// d residuals / d step at `state`: central differences unless the problem knows better
    /// (its sparsity, say).
    fn jacobian(&self, state: &Self::State) -> DMatrix<f64> {
        let parameters = self.parameters();
        let mut step = vec![0.0; parameters];
        let mut columns = Vec::with_capacity(parameters);
        for parameter in 0..parameters {
            step[parameter] = STEP;
            let up = self.residuals(&self.moved(state, &step));
            step[parameter] = -STEP;
            let down = self.residuals(&self.moved(state, &step));
            step[parameter] = 0.0;
            columns.push(DVector::from_iterator(
                up.len(),
                up.iter().zip(&down).map(|(u, d)| (u - d) / (2.0 * STEP)),
            ));
        }
        DMatrix::from_columns(&columns)
    }
}

/// Where the descent stopped: the state, its residuals, and the Jacobian there (for the
/// covariance).
#[derive(Debug, Clone)]
pub struct Solution<S> {
    pub state: S,
    pub residuals: DVector<f64>,
    pub jacobian: DMatrix<f64>,
}

/// Descends from `initial` until a step no longer lowers the cost by a relative 1e-12, or
/// after `max_iterations` steps. The damping scales the normal matrix's diagonal, so parameters
/// in radians and in metres are damped alike.
pub fn levenberg_marquardt<P: Problem>(
    problem: &P,
    initial: P::State,
    max_iterations: usize,
) -> Solution<P::State> {
    let parameters = problem.parameters();
    let mut state = initial;
    let mut current = DVector::from_vec(problem.residuals(&state));
    let mut cost = current.norm_squared();
    let mut damping = 1e-3;
    for _ in 0..max_iterations {
        let jacobian = problem.jacobian(&state);
        let normal = jacobian.transpose() * &jacobian;
        let gradient = jacobian.transpose() * &current;
        let mut improved = false;
        while damping < 1e12 {
            let mut damped = normal.clone();
            for i in 0..parameters {
                damped[(i, i)] += damping * normal[(i, i)].max(1e-12);
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&(-&gradient))) else {
                damping *= 10.0;
                continue;
            };
            let trial_state = problem.moved(&state, step.as_slice());
            let trial = DVector::from_vec(problem.residuals(&trial_state));
            let trial_cost = trial.norm_squared();
            if trial_cost < cost {
                let relative = (cost - trial_cost) / cost.max(f64::MIN_POSITIVE);
                (state, current, cost) = (trial_state, trial, trial_cost);
                damping = (damping / 10.0).max(1e-12);
                improved = relative > 1e-12;
                break;
            }
            damping *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let jacobian = problem.jacobian(&state);
    Solution {
        state,
        residuals: current,
        jacobian,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fitting y = a·exp(b·x) to exact samples recovers a and b from far off.
    struct Exponential {
        samples: Vec<(f64, f64)>,
    }

    impl Problem for Exponential {
        type State = [f64; 2];

        fn parameters(&self) -> usize {
            2
        }

        fn residuals(&self, state: &[f64; 2]) -> Vec<f64> {
            self.samples
                .iter()
                .map(|(x, y)| state[0] * (state[1] * x).exp() - y)
                .collect()
        }

        fn moved(&self, state: &[f64; 2], step: &[f64]) -> [f64; 2] {
            [state[0] + step[0], state[1] + step[1]]
        }
    }

    #[test]
    fn a_curve_fit_converges_from_far_off_with_a_numerical_jacobian() {
        let samples = (0..20)
            .map(|i| {
                let x = f64::from(i) * 0.1;
                (x, 2.5 * (-1.3 * x).exp())
            })
            .collect();
        let problem = Exponential { samples };
        let solution = levenberg_marquardt(&problem, [1.0, 0.5], 200);
        assert!(
            (solution.state[0] - 2.5).abs() < 1e-8,
            "{:?}",
            solution.state
        );
        assert!(
            (solution.state[1] + 1.3).abs() < 1e-8,
            "{:?}",
            solution.state
        );
        assert!(solution.residuals.norm() < 1e-8);
        assert_eq!(solution.jacobian.shape(), (20, 2));
    }
}
