//! Calibration of a pan-tilt head's chain from views of a fixed board at several head poses:
//! the two axes (eight numbers) and the board's pose in the head frame, fitted to every
//! corner's reprojection error (Levenberg–Marquardt from the ideal head), with the chain's
//! covariance from the fit's Jacobian.
//!
//! Unlike an arm's, a head's encoders are exact enough (a few thousandths of a degree) that
//! the poses are taken as given; the unknowns are the axes, which the ideal model puts through
//! the optical centre.

use nalgebra::{Isometry3, Matrix6, Point2, Point3, SMatrix};

use super::PanTilt;
use super::chain::PanTiltChain;
use crate::VisionError;
use crate::frames::{UncertainTransform, exp, log};
use crate::hand_eye::{board_in_camera, check_size, checked_corners};
use crate::least_squares::{Problem, levenberg_marquardt};
use crate::stereo::camera_model::PinholeIntrinsics;

/// Fewer views than this cannot separate eight axis numbers from the board's six.
pub const MIN_VIEWS: usize = 6;
/// Each axis must turn over at least this range (degrees) among at least three angles: an
/// axis's offset shows as the camera's swing, which needs room to show.
pub const MIN_SPAN_DEG: f64 = 10.0;
const MAX_ITERATIONS: usize = 100;
/// A corner behind the camera at some trial state costs this much per coordinate (pixels).
const BEHIND: f64 = 1e4;

/// One view: the head's pose as its encoders read it, the board's corners as found.
#[derive(Debug, Clone, PartialEq)]
pub struct PanTiltSample {
    pub pose: PanTilt,
    /// `None` when the board was not found in the view.
    pub corners: Option<Vec<Point2<f64>>>,
}

/// What the views are of: the left eye's intrinsics, the board's corners on the board
/// (metres, in the order they are found) and how well a corner is found (pixels).
#[derive(Debug, Clone)]
pub struct PanTiltSetup {
    pub intrinsics: PinholeIntrinsics,
    pub board_points: Vec<Point3<f64>>,
    pub corner_sigma_px: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PanTiltCalibration {
    pub chain: PanTiltChain,
    /// `head_T_board`.
    pub board: Isometry3<f64>,
    /// Of the chain's [`PanTiltChain::moved`] parameters.
    pub covariance: SMatrix<f64, 8, 8>,
    pub sample_rms_px: Vec<f64>,
    pub rms_px: f64,
}

impl PanTiltCalibration {
    /// `head_T_camera` at `pose` with its covariance (a perturbation on its right), from the
    /// chain's: what places a point seen at that pose.
    pub fn head_t_camera(&self, pose: PanTilt) -> UncertainTransform {
        camera_motion(&self.chain, &self.covariance, PanTilt::default(), pose)
    }
}

/// How the camera moves when the head turns from `from` to `to`: `camera(from)_T_camera(to)
/// = head_T_camera(from)⁻¹ · head_T_camera(to)`, for a chain known to `covariance`, whose
/// parameters' uncertainty is carried to it by central differences (both poses' errors come
/// from the same eight numbers, so they are not independent). From the zero pose it is
/// `head_T_camera(to)`.
pub fn camera_motion(
    chain: &PanTiltChain,
    covariance: &SMatrix<f64, 8, 8>,
    from: PanTilt,
    to: PanTilt,
) -> UncertainTransform {
    const STEP: f64 = 1e-7;
    let motion =
        |chain: &PanTiltChain| chain.head_t_camera(from).inverse() * chain.head_t_camera(to);
    let transform = motion(chain);
    let inverse = transform.inverse();
    let mut jacobian = SMatrix::<f64, 6, 8>::zeros();
    let mut step = [0.0; PanTiltChain::PARAMETERS];
    for parameter in 0..PanTiltChain::PARAMETERS {
        let mut side = |sign: f64| {
            step[parameter] = sign * STEP;
            let moved = log(&(inverse * motion(&chain.moved(&step))));
            step[parameter] = 0.0;
            moved
        };
        let (up, down) = (side(1.0), side(-1.0));
        for row in 0..6 {
            jacobian[(row, parameter)] = (up[row] - down[row]) / (2.0 * STEP);
        }
    }
    let covariance: Matrix6<f64> =
        crate::frames::symmetric(jacobian * covariance * jacobian.transpose());
    UncertainTransform {
        transform,
        covariance,
    }
}

/// Calibrates the chain from `samples`: checks each sample and the pose set first (naming
/// the sample or what the set lacks), then fits.
pub fn calibrate(
    setup: &PanTiltSetup,
    samples: &[PanTiltSample],
) -> Result<PanTiltCalibration, VisionError> {
    check_size(samples.len(), &setup.board_points)?;
    let mut views = Vec::with_capacity(samples.len());
    for (index, sample) in samples.iter().enumerate() {
        if !(sample.pose.pan_deg.is_finite() && sample.pose.tilt_deg.is_finite()) {
            return Err(VisionError::InvalidSample {
                index,
                reason: "its pan or tilt is not a finite angle".into(),
            });
        }
        let corners = checked_corners(index, sample.corners.as_deref(), &setup.board_points)?;
        views.push((sample.pose, corners.to_vec()));
    }
    check_diversity(samples)?;
    // The board from the view nearest the zero pose, where the ideal head is least wrong.
    let (nearest_pose, nearest_corners) = views
        .iter()
        .min_by(|a, b| {
            let size = |pose: &PanTilt| pose.pan_deg.hypot(pose.tilt_deg);
            size(&a.0).total_cmp(&size(&b.0))
        })
        .ok_or_else(|| VisionError::DegenerateSamples {
            reason: "no views".into(),
        })?;
    let ideal = PanTiltChain::ideal();
    let board = ideal.head_t_camera(*nearest_pose)
        * board_in_camera(&setup.intrinsics, &setup.board_points, nearest_corners)?;
    let problem = ChainFit {
        setup,
        views: &views,
    };
    let solution = levenberg_marquardt(&problem, (ideal, board), MAX_ITERATIONS);
    let (chain, board) = solution.state;
    let inverse = (solution.jacobian.transpose() * &solution.jacobian)
        .try_inverse()
        .ok_or_else(|| VisionError::DegenerateSamples {
            reason: "the views do not determine the head's axes (a singular fit)".into(),
        })?;
    let rows = solution.residuals.len();
    let observed = solution.residuals.norm_squared() / rows as f64;
    // Views noisier than stated widen the covariance by as much, never narrow it.
    let variance = observed.max(setup.corner_sigma_px.powi(2));
    let covariance: SMatrix<f64, 8, 8> = (inverse.fixed_view::<8, 8>(0, 0) * variance).into_owned();
    let per_view = setup.board_points.len() * 2;
    let sample_rms_px = solution
        .residuals
        .as_slice()
        .chunks(per_view)
        .map(|chunk| (chunk.iter().map(|r| r * r).sum::<f64>() / (chunk.len() / 2) as f64).sqrt())
        .collect();
    Ok(PanTiltCalibration {
        chain,
        board,
        covariance,
        sample_rms_px,
        rms_px: (solution.residuals.norm_squared() / (rows / 2) as f64).sqrt(),
    })
}

/// Refuses a pose set that cannot determine both axes: too few views, or an axis that does
/// not turn over [`MIN_SPAN_DEG`] among three angles.
fn check_diversity(samples: &[PanTiltSample]) -> Result<(), VisionError> {
    if samples.len() < MIN_VIEWS {
        return Err(VisionError::DegenerateSamples {
            reason: format!(
                "{} views; at least {MIN_VIEWS} are needed (15 or so at pans and tilts spread over the head's range are plenty)",
                samples.len()
            ),
        });
    }
    for (name, angle) in [
        (
            "pan",
            (|pose: &PanTilt| pose.pan_deg) as fn(&PanTilt) -> f64,
        ),
        ("tilt", |pose: &PanTilt| pose.tilt_deg),
    ] {
        let mut angles: Vec<f64> = samples.iter().map(|sample| angle(&sample.pose)).collect();
        angles.sort_by(f64::total_cmp);
        angles.dedup_by(|a, b| (*a - *b).abs() < 0.5);
        let span = angles.last().copied().unwrap_or(0.0) - angles.first().copied().unwrap_or(0.0);
        if angles.len() < 3 || span < MIN_SPAN_DEG {
            return Err(VisionError::DegenerateSamples {
                reason: format!(
                    "the {name} turns over {span:.1}° among {} different angles; it needs at least 3 angles over {MIN_SPAN_DEG}° so its axis shows (take views at several {name}s)",
                    angles.len()
                ),
            });
        }
    }
    Ok(())
}

/// The fit as a least-squares problem: the chain's eight numbers, then the board's pose (its
/// right perturbation: rotation vector, translation). Fourteen columns over every corner: the
/// numerical Jacobian is cheap enough.
struct ChainFit<'a> {
    setup: &'a PanTiltSetup,
    views: &'a [(PanTilt, Vec<Point2<f64>>)],
}

impl Problem for ChainFit<'_> {
    type State = (PanTiltChain, Isometry3<f64>);

    fn parameters(&self) -> usize {
        PanTiltChain::PARAMETERS + 6
    }

    fn residuals(&self, (chain, board): &Self::State) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.views.len() * self.setup.board_points.len() * 2);
        for (pose, corners) in self.views {
            let camera_t_board = chain.head_t_camera(*pose).inverse() * board;
            for (point, seen) in self.setup.board_points.iter().zip(corners) {
                match self
                    .setup
                    .intrinsics
                    .project(&(camera_t_board * point).coords)
                {
                    Some(pixel) => out.extend([pixel.x - seen.x, pixel.y - seen.y]),
                    None => out.extend([BEHIND, BEHIND]),
                }
            }
        }
        out
    }

    fn moved(&self, (chain, board): &Self::State, step: &[f64]) -> Self::State {
        let at = PanTiltChain::PARAMETERS;
        (chain.moved(&step[..at]), board * exp(&step[at..]))
    }
}
