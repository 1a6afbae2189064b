//! The synthetic stereo camera driver over `rovis_sim`.

use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera};
use rovis_vision::pan_tilt::PanTilt;

use crate::cameras::driver::{
    CameraDescription, CameraDriver, Capture, CaptureMetadata, ControlError, Eye, SceneTruth,
};
use crate::config::SyntheticCameraConfig;

/// The fixed exposure the sensor model assumes (reported in frame metadata).
const EXPOSURE_US: u32 = 20_000;

#[derive(Debug)]
pub struct SyntheticDriver {
    camera: SyntheticStereoCamera,
    description: String,
    frame_index: u64,
}

impl SyntheticDriver {
    pub fn new(config: &SyntheticCameraConfig, description: &str) -> Result<Self, String> {
        let rig = StereoRig {
            width: config.width,
            height: config.height,
            supersampling: config.supersampling,
            ..StereoRig::default()
        };
        let illumination = Illumination {
            illuminance_lux: config.illuminance_lux,
            color_temperature_k: config.color_temperature_k,
        };
        let pose = PanTilt {
            pan_deg: config.pan_deg,
            tilt_deg: config.tilt_deg,
        };
        let camera = SyntheticStereoCamera::new(rig, illumination, pose, config.seed)
            .map_err(|error| error.to_string())?;
        Ok(Self {
            camera,
            description: description.to_owned(),
            frame_index: 0,
        })
    }
}

impl CameraDriver for SyntheticDriver {
    /// Renders each frame: nothing to keep fresh while nobody looks.
    fn renders_on_demand(&self) -> bool {
        true
    }

    fn describe(&self) -> CameraDescription {
        let rig = self.camera.rig();
        CameraDescription {
            driver: "synthetic",
            description: self.description.clone(),
            width: rig.width,
            height: rig.height,
            eyes: 2,
            pan_tilt: Some(self.camera.pan_tilt_limits()),
            calibration: Some(self.camera.calibration().clone()),
        }
    }

    fn open(&mut self) -> Result<(), String> {
        Ok(())
    }

    /// Exposes the right eye only when someone reads it: a left eye alone is half the work,
    /// and the pixels are the same either way (each eye's noise has its own seed).
    fn capture(&mut self, needed: Eye) -> Result<Option<Capture>, String> {
        self.frame_index += 1;
        let eyes = match needed {
            Eye::Left => self
                .camera
                .render_left(self.frame_index)
                .map(|left| vec![left]),
            Eye::Right => self
                .camera
                .render(self.frame_index)
                .map(|pair| vec![pair.left, pair.right]),
        }
        .map_err(|error| error.to_string())?;
        Ok(Some(Capture {
            eyes,
            metadata: CaptureMetadata {
                exposure_us: EXPOSURE_US,
                gain_db: 0.0,
                illumination: Some(self.camera.illumination()),
                pan_tilt: Some(self.camera.pan_tilt()),
                source: None,
                device: None,
            },
            captured_at: None,
        }))
    }

    fn set_pan_tilt(&mut self, pose: PanTilt) -> Result<(), ControlError> {
        Ok(self.camera.set_pan_tilt(pose)?)
    }

    fn pan_tilt(&self) -> Option<PanTilt> {
        Some(self.camera.pan_tilt())
    }

    fn set_illumination(&mut self, illumination: Illumination) -> Result<(), ControlError> {
        Ok(self.camera.set_illumination(illumination)?)
    }

    fn scene_truth(&self) -> Result<SceneTruth, ControlError> {
        Ok(SceneTruth {
            objects: self.camera.ground_truth()?,
            containers: self.camera.container_truth(),
            left_eye: self.camera.calibration().left.clone(),
            pan_tilt: self.camera.pan_tilt(),
            illumination: self.camera.illumination(),
        })
    }
}
