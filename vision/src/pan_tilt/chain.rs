//! A pan-tilt head as a two-axis chain: where its camera is at a given pan and tilt when the
//! axes do not pass through the camera's optical centre (no real head's do: the camera sits
//! on a bracket in front of and above its axes).
//!
//! The head frame is the left eye's optical frame at pan 0, tilt 0. Each axis is a line in
//! it (a direction and a point); the camera at (pan, tilt) is turned about the tilt axis, then
//! with the tilt link about the pan axis: `head_T_camera = G_pan(pan) · G_tilt(tilt)`, the
//! product of exponentials with the zero pose as home. An encoder's zero offset is absorbed by
//! the definition of the head frame; eight numbers (two per direction, two per point) are all
//! a calibration has to find.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use super::PanTilt;

/// A rotation axis: a unit direction and its point nearest the head frame's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub direction: Unit<Vector3<f64>>,
    pub point: Vector3<f64>,
}

impl Axis {
    /// The axis through `point` along `direction`, its point moved to the line's nearest to
    /// the origin.
    pub fn new(direction: Vector3<f64>, point: Vector3<f64>) -> Self {
        let direction = Unit::new_normalize(direction);
        Self {
            direction,
            point: point - direction.into_inner() * direction.dot(&point),
        }
    }

    /// A turn by `angle_rad` about the axis (right-handed): `x ↦ R (x − o) + o`.
    pub fn turn(&self, angle_rad: f64) -> Isometry3<f64> {
        let rotation = UnitQuaternion::from_axis_angle(&self.direction, angle_rad);
        Isometry3::from_parts(
            Translation3::from(self.point - rotation * self.point),
            rotation,
        )
    }

    /// Two unit vectors perpendicular to the direction and to each other.
    fn perpendiculars(&self) -> (Vector3<f64>, Vector3<f64>) {
        let d = self.direction.into_inner();
        let least = if d.x.abs() <= d.y.abs() && d.x.abs() <= d.z.abs() {
            Vector3::x()
        } else if d.y.abs() <= d.z.abs() {
            Vector3::y()
        } else {
            Vector3::z()
        };
        let first = d.cross(&least).normalize();
        (first, d.cross(&first))
    }

    /// The axis moved by four numbers: its direction turned about its two perpendiculars, its
    /// point shifted along them.
    fn moved(&self, step: &[f64]) -> Self {
        let (first, second) = self.perpendiculars();
        let turn = UnitQuaternion::from_scaled_axis(first * step[0] + second * step[1]);
        Axis::new(
            turn * self.direction.into_inner(),
            self.point + first * step[2] + second * step[3],
        )
    }
}

/// Where the camera is at every pose of its head.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTiltChain {
    pub pan: Axis,
    pub tilt: Axis,
}

impl PanTiltChain {
    /// Numbers that move a chain: four per axis.
    pub const PARAMETERS: usize = 8;

    /// Both axes through the optical centre, pan about the camera's vertical (positive turns
    /// right), tilt about its horizontal (positive looks down): [`PanTilt::camera_to_head`].
    pub fn ideal() -> Self {
        Self {
            pan: Axis::new(Vector3::y(), Vector3::zeros()),
            tilt: Axis::new(-Vector3::x(), Vector3::zeros()),
        }
    }

    /// `head_T_camera` at `pose`: the left eye's optical frame in the head frame.
    pub fn head_t_camera(&self, pose: PanTilt) -> Isometry3<f64> {
        self.pan.turn(pose.pan_deg.to_radians()) * self.tilt.turn(pose.tilt_deg.to_radians())
    }

    /// The chain moved by [`Self::PARAMETERS`] numbers, the pan axis's first.
    pub fn moved(&self, step: &[f64]) -> Self {
        Self {
            pan: self.pan.moved(&step[..4]),
            tilt: self.tilt.moved(&step[4..8]),
        }
    }

    /// The camera's optical centre's distance from each axis at the zero pose (metres): how far
    /// this head is from the ideal one.
    pub fn offsets_m(&self) -> (f64, f64) {
        (self.pan.point.norm(), self.tilt.point.norm())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ideal_chain_is_the_ideal_heads_rotation() {
        for (pan_deg, tilt_deg) in [(0.0, 0.0), (30.0, 0.0), (0.0, 20.0), (-45.0, 35.0)] {
            let pose = PanTilt { pan_deg, tilt_deg };
            let chain = PanTiltChain::ideal().head_t_camera(pose);
            assert!(chain.translation.vector.norm() < 1e-15);
            let ideal = UnitQuaternion::from_rotation_matrix(&pose.camera_to_head());
            assert!(chain.rotation.angle_to(&ideal) < 1e-12, "{pose:?}");
        }
    }

    /// A camera 8 cm in front of the pan axis swings on that radius: its centre after a
    /// quarter pan is 8 cm beside the axis, and stays on the tilt axis's circle when tilted.
    #[test]
    fn an_offset_axis_swings_the_camera_around_it() {
        let chain = PanTiltChain {
            pan: Axis::new(Vector3::y(), Vector3::new(0.0, 0.0, -0.08)),
            tilt: Axis::new(-Vector3::x(), Vector3::new(0.0, 0.05, 0.0)),
        };
        let quarter = chain.head_t_camera(PanTilt {
            pan_deg: 90.0,
            tilt_deg: 0.0,
        });
        // Turning right about +y carries the camera's z (forward) to +x.
        assert!((quarter.translation.vector - Vector3::new(0.08, 0.0, -0.08)).norm() < 1e-12);
        let tilted = chain.head_t_camera(PanTilt {
            pan_deg: 0.0,
            tilt_deg: 40.0,
        });
        let from_tilt_axis = tilted.translation.vector - chain.tilt.point;
        let radius = from_tilt_axis - Vector3::x() * from_tilt_axis.x;
        assert!((radius.norm() - 0.05).abs() < 1e-12);
        assert_eq!(chain.offsets_m(), (0.08, 0.05));
    }

    #[test]
    fn a_moved_axis_keeps_its_point_nearest_the_origin() {
        let axis = Axis::new(Vector3::new(0.1, 1.0, 0.0), Vector3::new(0.3, 0.2, -0.1));
        let moved = axis.moved(&[0.01, -0.02, 0.005, 0.003]);
        assert!(moved.point.dot(&moved.direction).abs() < 1e-15);
        assert!((moved.direction.angle(&axis.direction) - 0.01f64.hypot(0.02)).abs() < 1e-9);
    }
}
