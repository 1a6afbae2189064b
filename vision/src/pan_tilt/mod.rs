//! A pan-tilt head's pose and range: where the stereo camera looks, in the simulator, the
//! centring loop and the camera drivers alike.

pub mod calibrate;
pub mod chain;

use nalgebra::{Rotation3, Vector3};

use crate::VisionError;

/// Orientation of a pan-tilt head: positive pan turns right, positive tilt looks down.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PanTilt {
    pub pan_deg: f64,
    pub tilt_deg: f64,
}

impl PanTilt {
    /// The head's rotation: eye frame to head frame (the eye's frame at pan 0, tilt 0). Pan
    /// turns about the head's vertical axis, then tilt (downwards positive) about the panned
    /// horizontal axis, both through the left eye's optical centre.
    pub fn camera_to_head(self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::y_axis(), self.pan_deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::x_axis(), -self.tilt_deg.to_radians())
    }
}

/// How far a pan-tilt head can turn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTiltLimits {
    pub min_pan_deg: f64,
    pub max_pan_deg: f64,
    pub min_tilt_deg: f64,
    pub max_tilt_deg: f64,
}

impl PanTiltLimits {
    /// The simulated head: like the pan-tilt unit of FRIEND's Bumblebee camera.
    pub const SIMULATED_HEAD: Self = Self {
        min_pan_deg: -60.0,
        max_pan_deg: 60.0,
        min_tilt_deg: -30.0,
        max_tilt_deg: 45.0,
    };

    /// The nearest pose within the range.
    pub fn clamp(&self, pose: PanTilt) -> PanTilt {
        PanTilt {
            pan_deg: pose.pan_deg.clamp(self.min_pan_deg, self.max_pan_deg),
            tilt_deg: pose.tilt_deg.clamp(self.min_tilt_deg, self.max_tilt_deg),
        }
    }

    /// Refuses poses outside the head's range (NaN included).
    pub fn check(&self, pose: PanTilt) -> Result<PanTilt, VisionError> {
        if !(self.min_pan_deg..=self.max_pan_deg).contains(&pose.pan_deg) {
            return Err(VisionError::out_of_range(
                "pan_deg",
                pose.pan_deg,
                format!(
                    "the head pans from {} to {} degrees",
                    self.min_pan_deg, self.max_pan_deg
                ),
            ));
        }
        if !(self.min_tilt_deg..=self.max_tilt_deg).contains(&pose.tilt_deg) {
            return Err(VisionError::out_of_range(
                "tilt_deg",
                pose.tilt_deg,
                format!(
                    "the head tilts from {} to {} degrees",
                    self.min_tilt_deg, self.max_tilt_deg
                ),
            ));
        }
        Ok(pose)
    }
}
