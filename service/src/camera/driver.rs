//! What a camera driver must do. Drivers are synchronous and run on their camera's own thread;
//! the actor around them handles pacing, health, reconnection and panics.

use std::time::SystemTime;

use opencv::core::Mat;
use rovis_vision::VisionError;
use rovis_vision::camera_model::CameraCalibration;
use rovis_vision::sim::{GroundTruthObject, Illumination, PanTilt, PanTiltLimits};

/// What a driver knows about its camera; may change when the device is (re)opened.
#[derive(Debug, Clone)]
pub struct CameraDescription {
    /// "synthetic", "files" or "opencv".
    pub driver: &'static str,
    pub description: String,
    /// One eye's size; 0 while unknown (before a device has been opened).
    pub width: u32,
    pub height: u32,
    /// 1 (mono) or 2 (stereo).
    pub eyes: usize,
    pub pan_tilt: Option<PanTiltLimits>,
    pub calibration: Option<CameraCalibration>,
}

/// Capture conditions reported with a frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CaptureMetadata {
    pub exposure_us: u32,
    pub gain_db: f64,
    /// Known only for the synthetic camera.
    pub illumination: Option<Illumination>,
    pub pan_tilt: Option<PanTilt>,
    /// The file a frame was replayed from.
    pub source: Option<String>,
}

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
    /// The driver broke (panicked) while handling the request.
    #[error("{0}")]
    Failed(String),
}

/// Synthetic-scene state reported for debugging and tests.
#[derive(Debug, Clone)]
pub struct SceneTruth {
    pub objects: Vec<GroundTruthObject>,
    pub containers: Vec<rovis_vision::sim::ContainerTruth>,
    /// The left eye's model, to project the containers' boxes with.
    pub left_eye: rovis_vision::camera_model::PinholeIntrinsics,
    pub pan_tilt: PanTilt,
    pub illumination: Illumination,
}

/// A camera device. Errors are plain strings for the operator: the actor records them as the
/// camera's last error and reopens the device with backoff.
pub trait CameraDriver: Send {
    fn describe(&self) -> CameraDescription;
    /// Opens (or reopens) the device.
    fn open(&mut self) -> Result<(), String>;
    /// Captures the next frame; blocks at most about one frame period.
    fn capture(&mut self) -> Result<Capture, String>;
    /// Releases the device after a failure, before the next `open`.
    fn close(&mut self) {}
    fn set_pan_tilt(&mut self, _pose: PanTilt) -> Result<(), ControlError> {
        Err(ControlError::NotSupported)
    }
    fn pan_tilt(&self) -> Option<PanTilt> {
        None
    }
    fn set_illumination(&mut self, _illumination: Illumination) -> Result<(), ControlError> {
        Err(ControlError::NotSupported)
    }
    fn scene_truth(&self) -> Result<SceneTruth, ControlError> {
        Err(ControlError::NotSupported)
    }
}

/// Makes a fresh driver: used at start and after a driver panicked, when its state is suspect.
pub type DriverFactory = Box<dyn FnMut() -> Result<Box<dyn CameraDriver>, String> + Send>;
