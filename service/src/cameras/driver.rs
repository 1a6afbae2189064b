//! What a camera driver must do. Drivers are synchronous and run on their camera's own thread;
//! the actor around them handles pacing, health, reconnection and panics.

use std::time::SystemTime;

use opencv::core::Mat;
#[cfg(feature = "sim")]
use rovis_sim::Illumination;
use rovis_vision::VisionError;
use rovis_vision::pan_tilt::PanTilt;

/// The values a driver reports, defined with the rest of a camera's plain values.
#[cfg(feature = "sim")]
pub use crate::model::camera::SceneTruth;
pub use crate::model::camera::{
    CameraDescription, CaptureMetadata, Eye, FeatureRequest, TransportCounters,
};

/// One capture from a driver: one image per eye (left first), 8-bit BGR.
#[derive(Debug)]
pub struct Capture {
    pub eyes: Vec<Mat>,
    pub metadata: CaptureMetadata,
    /// When the device exposed the frame, if it knows better than "now".
    pub captured_at: Option<SystemTime>,
}

/// Why a control request to a driver did not happen.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error("not supported by this camera")]
    NotSupported,
    #[error(transparent)]
    Rejected(#[from] VisionError),
    /// The device's declaration does not allow the request; `field` is the request's.
    #[error("{reason}")]
    Refused { field: &'static str, reason: String },
    /// The driver broke (panicked) while handling the request.
    #[error("{0}")]
    Failed(String),
    /// The camera's frames are triggered by this input line, not by software.
    #[error("triggered by its input line {0}")]
    LineTriggered(String),
}

/// A camera device. Errors are plain strings for the operator: the actor records them as the
/// camera's last error and reopens the device with backoff.
pub trait CameraDriver: Send {
    fn describe(&self) -> CameraDescription;
    /// Opens (or reopens) the device.
    fn open(&mut self) -> Result<(), String>;
    /// Captures the next frame; blocks at most about one frame period. It must hold at least
    /// the eye `needed` and those left of it; a device that exposes its eyes together returns all of them,
    /// while a renderer can skip the ones nobody reads. `None`: no frame this period, and
    /// nothing wrong (a triggered camera waiting for its trigger).
    fn capture(&mut self, needed: Eye) -> Result<Option<Capture>, String>;
    /// Releases the device after a failure, before the next `open`.
    fn close(&mut self) {}
    fn set_pan_tilt(&mut self, _pose: PanTilt) -> Result<(), ControlError> {
        Err(ControlError::NotSupported)
    }
    fn pan_tilt(&self) -> Option<PanTilt> {
        None
    }
    #[cfg(feature = "sim")]
    fn set_illumination(&mut self, _illumination: Illumination) -> Result<(), ControlError> {
        Err(ControlError::NotSupported)
    }
    #[cfg(feature = "sim")]
    fn scene_truth(&self) -> Result<SceneTruth, ControlError> {
        Err(ControlError::NotSupported)
    }
    /// A network camera's transport counters over the driver's life (lost and resent
    /// packets, incomplete frames), for metrics and health; None for other cameras.
    fn transport(&self) -> Option<TransportCounters> {
        None
    }
    /// Lists, reads, writes or executes GenICam features.
    fn features(
        &mut self,
        _request: &FeatureRequest,
    ) -> Result<Vec<rovis_genicam::Feature>, ControlError> {
        Err(ControlError::NotSupported)
    }
    /// Fires the camera's software trigger and answers exactly the frame it exposed; None for
    /// a camera that is not in software-trigger mode (a trigger then only tells the monitors,
    /// which take the next frame).
    fn software_trigger(&mut self) -> Result<Option<Capture>, ControlError> {
        Ok(None)
    }
    /// True for a camera that makes each frame when asked (a renderer): it then captures only
    /// while someone wants frames. A real device answers false and keeps grabbing, so its
    /// buffer never goes stale.
    fn renders_on_demand(&self) -> bool {
        false
    }
}

/// Makes a fresh driver: used at start and after a driver panicked, when its state is suspect.
pub type DriverFactory = Box<dyn FnMut() -> Result<Box<dyn CameraDriver>, String> + Send>;
