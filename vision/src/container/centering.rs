//! Pan-tilt feedback: turning the head until a target (a container's centre) sits at the image
//! centre, and a search pattern for when the target is not in view.
//!
//! The head model is the usual pan-tilt unit's, the one the synthetic camera simulates: pan
//! about the head's vertical axis, then tilt about the panned horizontal axis, both through the
//! (left) eye's optical centre ([`PanTilt::camera_to_head`]). With it, the pose that looks
//! straight at a point is closed-form, so one step centres an exactly measured target; a real
//! head whose axes miss the optical centre a little needs a second or third step, which the
//! loop gives it.
//!
//! Search pattern, when the target is not seen: a grid over the head's whole range, spaced at
//! 80% of the field of view in each direction so that neighbouring views overlap, visited
//! nearest-first (by angle) from the pose the search started at, skipping that pose itself.

use nalgebra::{Point2, Vector2, Vector3};

use crate::pan_tilt::{PanTilt, PanTiltLimits};
use crate::stereo::camera_model::PinholeIntrinsics;

/// Fraction of the field of view between neighbouring search poses.
const SEARCH_OVERLAP: f64 = 0.8;
/// Poses closer than this (degrees) count as the same.
const SAME_POSE_DEG: f64 = 1e-3;

/// What to do next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// The target is within the tolerance of the image centre.
    Centred,
    /// Turn to this pose (towards the target) and look again.
    Turn(PanTilt),
    /// The target is seen but centring it needs a pose beyond the head's range; the head is as
    /// close as it can get.
    AtLimit,
    /// The target is not in view: look at the next pose of the search pattern.
    Search(PanTilt),
    /// Every pose of the search pattern has been looked at without seeing the target.
    NotFound,
}

/// The feedback loop's state: the head's limits, the tolerance and the remaining search poses.
#[derive(Debug, Clone)]
pub struct Centering {
    limits: PanTiltLimits,
    tolerance_px: f64,
    search: std::vec::IntoIter<PanTilt>,
}

impl Centering {
    /// `start` is where the head is when the loop begins; the search pattern is ordered from it.
    pub fn new(
        limits: PanTiltLimits,
        intrinsics: &PinholeIntrinsics,
        start: PanTilt,
        tolerance_px: f64,
    ) -> Self {
        Self {
            limits,
            tolerance_px,
            search: search_pattern(&limits, field_of_view_deg(intrinsics), start).into_iter(),
        }
    }

    /// The target (in the eye's frame, metres) was seen with the head at `current`.
    pub fn seen(
        &mut self,
        current: PanTilt,
        target_in_eye: &Vector3<f64>,
        intrinsics: &PinholeIntrinsics,
    ) -> Step {
        if pixel_error(intrinsics, target_in_eye)
            .is_some_and(|error| error.norm() <= self.tolerance_px)
        {
            return Step::Centred;
        }
        let wanted = self.limits.clamp(aim(current, target_in_eye));
        if same_pose(wanted, current) {
            Step::AtLimit
        } else {
            Step::Turn(wanted)
        }
    }

    /// The target was not seen: the next search pose, or the end of the search.
    pub fn missed(&mut self) -> Step {
        self.search.next().map_or(Step::NotFound, Step::Search)
    }
}

/// Where `point` (eye frame) appears relative to the principal point, in pixels (distortion
/// included); `None` when it is behind the camera.
pub fn pixel_error(intrinsics: &PinholeIntrinsics, point: &Vector3<f64>) -> Option<Vector2<f64>> {
    intrinsics
        .project(point)
        .map(|pixel| pixel - Point2::new(intrinsics.cx, intrinsics.cy))
}

/// The head pose whose optical axis goes through `point`, seen from the head at `current`.
pub fn aim(current: PanTilt, point: &Vector3<f64>) -> PanTilt {
    let direction = (current.camera_to_head() * point).normalize();
    PanTilt {
        pan_deg: direction.x.atan2(direction.z).to_degrees(),
        tilt_deg: direction.y.clamp(-1.0, 1.0).asin().to_degrees(),
    }
}

/// Horizontal and vertical field of view, degrees.
fn field_of_view_deg(intrinsics: &PinholeIntrinsics) -> (f64, f64) {
    let angle = |half_extent: f64, focal: f64| 2.0 * (half_extent / focal).atan().to_degrees();
    (
        angle(f64::from(intrinsics.width) / 2.0, intrinsics.fx),
        angle(f64::from(intrinsics.height) / 2.0, intrinsics.fy),
    )
}

/// The documented search grid (see the module docs), without `start` itself.
pub fn search_pattern(
    limits: &PanTiltLimits,
    field_of_view_deg: (f64, f64),
    start: PanTilt,
) -> Vec<PanTilt> {
    let axis = |min: f64, max: f64, fov: f64| -> Vec<f64> {
        let spacing = (fov * SEARCH_OVERLAP).max(1.0);
        let intervals = ((max - min) / spacing).ceil().max(0.0) as usize;
        if intervals == 0 {
            return vec![(min + max) / 2.0];
        }
        (0..=intervals)
            .map(|index| min + (max - min) * index as f64 / intervals as f64)
            .collect()
    };
    let pans = axis(limits.min_pan_deg, limits.max_pan_deg, field_of_view_deg.0);
    let tilts = axis(
        limits.min_tilt_deg,
        limits.max_tilt_deg,
        field_of_view_deg.1,
    );
    let mut poses: Vec<PanTilt> = pans
        .iter()
        .flat_map(|pan| {
            tilts.iter().map(move |tilt| PanTilt {
                pan_deg: *pan,
                tilt_deg: *tilt,
            })
        })
        .filter(|pose| !same_pose(*pose, start))
        .collect();
    let distance =
        |pose: &PanTilt| (pose.pan_deg - start.pan_deg).hypot(pose.tilt_deg - start.tilt_deg);
    poses.sort_by(|a, b| distance(a).total_cmp(&distance(b)));
    poses
}

fn same_pose(a: PanTilt, b: PanTilt) -> bool {
    (a.pan_deg - b.pan_deg).abs() < SAME_POSE_DEG && (a.tilt_deg - b.tilt_deg).abs() < SAME_POSE_DEG
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_support::bumblebee_eye as eye;

    /// Where a fixed point of the head frame lies in the eye frame with the head at `pose`.
    fn in_eye(pose: PanTilt, head_point: &Vector3<f64>) -> Vector3<f64> {
        pose.camera_to_head().inverse() * head_point
    }

    #[test]
    fn one_step_centres_an_exactly_measured_target() {
        let target = Vector3::new(0.4, -0.3, 1.2);
        let start = PanTilt {
            pan_deg: -10.0,
            tilt_deg: 15.0,
        };
        let mut centering = Centering::new(PanTiltLimits::SIMULATED_HEAD, &eye(), start, 2.0);
        let Step::Turn(next) = centering.seen(start, &in_eye(start, &target), &eye()) else {
            panic!("an off-centre target must make the head turn");
        };
        let error = pixel_error(&eye(), &in_eye(next, &target)).expect("in front");
        assert!(error.norm() < 1e-6, "left {error:?} px off centre");
        assert_eq!(
            centering.seen(next, &in_eye(next, &target), &eye()),
            Step::Centred
        );
    }

    #[test]
    fn a_target_beyond_the_range_ends_at_the_limit() {
        // 80° to the right: the head pans at most 60°.
        let target = Vector3::new(80f64.to_radians().sin(), 0.0, 80f64.to_radians().cos());
        let start = PanTilt::default();
        let limits = PanTiltLimits::SIMULATED_HEAD;
        let mut centering = Centering::new(limits, &eye(), start, 5.0);
        let Step::Turn(next) = centering.seen(start, &target, &eye()) else {
            panic!("the head should turn as far as it can");
        };
        assert_eq!(next.pan_deg, limits.max_pan_deg);
        assert_eq!(
            centering.seen(next, &in_eye(next, &target), &eye()),
            Step::AtLimit
        );
    }

    #[test]
    fn the_search_covers_the_range_nearest_first_and_then_gives_up() {
        let limits = PanTiltLimits::SIMULATED_HEAD;
        let start = PanTilt {
            pan_deg: 60.0,
            tilt_deg: -30.0,
        };
        let mut centering = Centering::new(limits, &eye(), start, 5.0);
        let mut visited = Vec::new();
        while let Step::Search(pose) = centering.missed() {
            visited.push(pose);
        }
        assert_eq!(centering.missed(), Step::NotFound);
        // 65° x 51° field of view over 120° x 75°: 4 pans x 3 tilts, less the start.
        assert_eq!(visited.len(), 11);
        assert!(visited.iter().all(|pose| limits.check(*pose).is_ok()));
        let distances: Vec<f64> = visited
            .iter()
            .map(|pose| (pose.pan_deg - 60.0).hypot(pose.tilt_deg + 30.0))
            .collect();
        assert!(distances.windows(2).all(|pair| pair[0] <= pair[1]));
        // Neighbouring poses overlap: every direction in range is within half a field of view
        // of some visited pose or the start.
        for pan in (-60..=60).step_by(5) {
            for tilt in (-30..=45).step_by(5) {
                let covered = visited.iter().chain([&start]).any(|pose| {
                    (pose.pan_deg - f64::from(pan)).abs() <= 65.0 / 2.0
                        && (pose.tilt_deg - f64::from(tilt)).abs() <= 51.0 / 2.0
                });
                assert!(covered, "pan {pan}, tilt {tilt} is never in view");
            }
        }
    }
}
