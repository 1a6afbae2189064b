//! The joint refinement: the mount `X`, the board `B` and each view's robot pose moved
//! together to minimise every corner's reprojection error (Levenberg–Marquardt), starting from
//! a closed form. The closed forms fit the board poses, which PnP has already reduced to six
//! numbers per view; the corners carry the information those numbers lose.
//!
//! A robot reports its pose only as well as it knows it (0.1 mm, 0.02° for a good arm), and at
//! half a metre from the board that is as large as the corner noise. Treating the poses as
//! exact makes the fit bend `X` and `B` together to absorb each view's pose error (a tenth of
//! a degree off on simulated views where the fit with exact poses is a hundredth off), so each
//! view's pose gets a correction of its own, held to the robot's stated accuracy by a prior:
//! errors in variables, as a bundle adjustment with pose priors does it.

use nalgebra::{DMatrix, Isometry3, Matrix6};

use crate::frames::exp;
use crate::least_squares::{self, Problem, Solution, levenberg_marquardt};

use super::{HandEyeCalibration, HandEyeSetup, Mount, View};
use crate::VisionError;

/// Parameters of the mount and the board: X's rotation and translation perturbation, then B's.
const GLOBAL: usize = 12;
/// Each view's robot-pose correction.
const PER_VIEW: usize = 6;
const MAX_ITERATIONS: usize = 100;
/// A corner behind the camera at some trial pose costs this much per coordinate (pixels).
const BEHIND: f64 = 1e4;

/// The current estimate: the mount, the board and each view's robot-pose correction.
#[derive(Debug, Clone)]
struct State {
    transform: Isometry3<f64>,
    board: Isometry3<f64>,
    corrections: Vec<[f64; PER_VIEW]>,
}

impl State {
    /// The state moved by `step` (global parameters on the right of X and B, corrections added).
    fn moved(&self, step: &[f64]) -> State {
        State {
            transform: self.transform * exp(&step[..6]),
            board: self.board * exp(&step[6..GLOBAL]),
            corrections: self
                .corrections
                .iter()
                .enumerate()
                .map(|(k, correction)| {
                    let at = GLOBAL + k * PER_VIEW;
                    std::array::from_fn(|i| correction[i] + step[at + i])
                })
                .collect(),
        }
    }

    /// View k's robot pose `A_k` corrected. The robot's error is on the flange
    /// (`base_T_flange · E`), which is on the left of `A_k = flange_T_base` for an arm-carried
    /// camera and on the right of `A_k = base_T_flange` for one beside the arm.
    fn robot(&self, mount: Mount, view: &View, k: usize) -> Isometry3<f64> {
        let correction = exp(&self.corrections[k]);
        match mount {
            Mount::EyeInHand => correction * view.robot,
            Mount::EyeToHand => view.robot * correction,
        }
    }
}

/// How the residuals are weighed: corners in pixels; each correction's prior in pixels too,
/// scaled by the corner noise over the robot's accuracy, so both count as what they are.
#[derive(Debug, Clone, Copy)]
struct Weights {
    rotation: f64,
    translation: f64,
}

fn weights(setup: &HandEyeSetup) -> Weights {
    Weights {
        rotation: setup.corner_sigma_px / setup.robot_sigma_rad.max(1e-12),
        translation: setup.corner_sigma_px / setup.robot_sigma_m.max(1e-12),
    }
}

/// View k's corner residuals, x then y (pixels).
fn view_residuals(setup: &HandEyeSetup, state: &State, view: &View, k: usize, out: &mut Vec<f64>) {
    let camera_t_board =
        state.transform.inverse() * state.robot(setup.mount, view, k) * state.board;
    for (point, seen) in setup.board_points.iter().zip(&view.corners) {
        match setup.intrinsics.project(&(camera_t_board * point).coords) {
            Some(pixel) => out.extend([pixel.x - seen.x, pixel.y - seen.y]),
            None => out.extend([BEHIND, BEHIND]),
        }
    }
}

/// Every view's corner residuals, then every correction's prior residuals.
fn residuals(setup: &HandEyeSetup, views: &[View], state: &State, weights: Weights) -> Vec<f64> {
    let mut out = Vec::with_capacity(views.len() * (setup.board_points.len() * 2 + PER_VIEW));
    for (k, view) in views.iter().enumerate() {
        view_residuals(setup, state, view, k, &mut out);
    }
    for correction in &state.corrections {
        out.extend(correction[..3].iter().map(|value| value * weights.rotation));
        out.extend(
            correction[3..]
                .iter()
                .map(|value| value * weights.translation),
        );
    }
    out
}

/// The sum of squared reprojection errors with the robot's poses as reported (pixels²).
pub(super) fn cost(
    setup: &HandEyeSetup,
    views: &[View],
    transform: &Isometry3<f64>,
    board: &Isometry3<f64>,
) -> f64 {
    let state = State {
        transform: *transform,
        board: *board,
        corrections: vec![[0.0; PER_VIEW]; views.len()],
    };
    let mut out = Vec::new();
    for (k, view) in views.iter().enumerate() {
        view_residuals(setup, &state, view, k, &mut out);
    }
    out.iter().map(|r| r * r).sum()
}

/// The refinement as a least-squares problem.
struct Refinement<'a> {
    setup: &'a HandEyeSetup,
    views: &'a [View],
    weights: Weights,
}

impl Problem for Refinement<'_> {
    type State = State;

    fn parameters(&self) -> usize {
        GLOBAL + self.views.len() * PER_VIEW
    }

    fn residuals(&self, state: &State) -> Vec<f64> {
        residuals(self.setup, self.views, state, self.weights)
    }

    fn moved(&self, state: &State, step: &[f64]) -> State {
        state.moved(step)
    }

    /// The mount's and board's columns over every corner, each correction's over its own
    /// view's corners and its prior (it touches nothing else).
    fn jacobian(&self, state: &State) -> DMatrix<f64> {
        let (setup, views, weights) = (self.setup, self.views, self.weights);
        let per_view_rows = setup.board_points.len() * 2;
        let corner_rows = views.len() * per_view_rows;
        let parameters = GLOBAL + views.len() * PER_VIEW;
        let rows = corner_rows + views.len() * PER_VIEW;
        let mut jacobian = DMatrix::zeros(rows, parameters);
        let mut step = vec![0.0; parameters];
        let mut plus = Vec::new();
        let mut minus = Vec::new();
        for parameter in 0..parameters {
            step[parameter] = least_squares::STEP;
            let up = state.moved(&step);
            step[parameter] = -least_squares::STEP;
            let down = state.moved(&step);
            step[parameter] = 0.0;
            let range = if parameter < GLOBAL {
                0..views.len()
            } else {
                let k = (parameter - GLOBAL) / PER_VIEW;
                k..k + 1
            };
            for k in range {
                plus.clear();
                minus.clear();
                view_residuals(setup, &up, &views[k], k, &mut plus);
                view_residuals(setup, &down, &views[k], k, &mut minus);
                for (i, (p, m)) in plus.iter().zip(&minus).enumerate() {
                    jacobian[(k * per_view_rows + i, parameter)] =
                        (p - m) / (2.0 * least_squares::STEP);
                }
            }
            if parameter >= GLOBAL {
                let index = parameter - GLOBAL;
                let weight = if index % PER_VIEW < 3 {
                    weights.rotation
                } else {
                    weights.translation
                };
                jacobian[(corner_rows + index, parameter)] = weight;
            }
        }
        jacobian
    }
}

pub(super) fn refine(
    setup: &HandEyeSetup,
    views: &[View],
    transform: Isometry3<f64>,
    board: Isometry3<f64>,
) -> Result<HandEyeCalibration, VisionError> {
    let problem = Refinement {
        setup,
        views,
        weights: weights(setup),
    };
    let initial = State {
        transform,
        board,
        corrections: vec![[0.0; PER_VIEW]; views.len()],
    };
    let Solution {
        state,
        residuals: current,
        jacobian,
    } = levenberg_marquardt(&problem, initial, MAX_ITERATIONS);
    let inverse = (jacobian.transpose() * &jacobian)
        .try_inverse()
        .ok_or_else(|| VisionError::DegenerateSamples {
            reason: "the views do not determine the mount (a singular refinement)".into(),
        })?;
    // The residuals are in units of the stated corner noise; views noisier than stated
    // widen the covariance by as much, never narrow it.
    let per_view_rows = setup.board_points.len() * 2;
    let corner_rows = views.len() * per_view_rows;
    let observed = current.rows(0, corner_rows).norm_squared() / corner_rows as f64;
    let variance = observed.max(setup.corner_sigma_px.powi(2));
    let covariance: Matrix6<f64> = (inverse.fixed_view::<6, 6>(0, 0) * variance).into_owned();
    let sample_rms_px = current
        .rows(0, corner_rows)
        .as_slice()
        .chunks(per_view_rows)
        .map(|chunk| (chunk.iter().map(|r| r * r).sum::<f64>() / (chunk.len() / 2) as f64).sqrt())
        .collect();
    Ok(HandEyeCalibration {
        mount: setup.mount,
        transform: state.transform,
        board: state.board,
        covariance,
        sample_rms_px,
        rms_px: (current.rows(0, corner_rows).norm_squared() / (corner_rows / 2) as f64).sqrt(),
    })
}
