//! A camera's plain values as the rest of the service sees them: eyes, frames, health and
//! what a driver describes. They live below the conversions and the camera domain so that
//! both can use them without depending on each other.

use std::time::SystemTime;

use opencv::core::Mat;
#[cfg(feature = "sim")]
use rovis_sim::{GroundTruthObject, Illumination};
use rovis_vision::pan_tilt::{PanTilt, PanTiltLimits};
use rovis_vision::stereo::camera_model::CameraCalibration;

use crate::error::ServiceError;

/// An eye of a camera; HTTP queries write it `eye=left` or `eye=right` (left when left out,
/// the only eye of a mono camera).
///
/// Eyes are ordered from the left, and a frame holds them from the left: the left eye alone,
/// or both. So one eye also says which eyes a reader needs a frame to hold ("through the
/// right eye" is the stereo pair). A camera that renders its frames exposes the right eye only
/// while someone needs it, since it costs as much as the left; a real stereo device delivers
/// both anyway.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Eye {
    #[default]
    Left,
    Right,
}

impl Eye {
    pub fn index(self) -> usize {
        match self {
            Eye::Left => 0,
            Eye::Right => 1,
        }
    }

    /// The eye a frame must hold for every one of `eyes`: the rightmost (left when none).
    pub fn rightmost(eyes: &[Eye]) -> Eye {
        eyes.iter().copied().max().unwrap_or_default()
    }
}

/// One published capture. Stereo eyes were exposed together and share the timestamp.
#[derive(Debug)]
pub struct Frame {
    pub sequence: u64,
    pub captured_at: SystemTime,
    /// Left (or only) eye first; 8-bit BGR. Only the left eye when the camera renders on
    /// demand and nobody wanted the right one (see [`Eye`]).
    pub eyes: Vec<Mat>,
    pub metadata: CaptureMetadata,
}

impl Frame {
    /// True when the frame holds the eye `through` and those left of it. A frame a renderer
    /// exposed for left-eye readers has no right eye, and a reader of both waits for the next.
    pub fn has(&self, through: Eye) -> bool {
        self.eyes.len() > through.index()
    }

    /// The eye's image; a frame without it is a driver bug (INTERNAL), since requests are
    /// checked against the camera's eyes before they wait for a frame.
    pub fn eye(&self, eye: Eye) -> Result<&Mat, ServiceError> {
        self.eyes.get(eye.index()).ok_or_else(|| {
            ServiceError::Internal(format!("frame {} lacks eye {eye:?}", self.sequence))
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CameraState {
    Starting,
    Streaming,
    Reconnecting,
    Stopped,
}

impl CameraState {
    /// The state's name in /readyz and logs (the gRPC contract has its own enum).
    pub fn name(self) -> &'static str {
        match self {
            CameraState::Starting => "starting",
            CameraState::Streaming => "streaming",
            CameraState::Reconnecting => "reconnecting",
            CameraState::Stopped => "stopped",
        }
    }
}

/// How a camera is doing, as its actor last reported.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraHealth {
    pub state: CameraState,
    pub last_error: Option<String>,
    pub frames_captured: u64,
    pub frames_dropped: u64,
    /// Frames the device delivered incomplete (lost packets), skipped: never inspected.
    pub frames_incomplete: u64,
    pub reconnect_attempts: u32,
    pub last_frame_time: Option<SystemTime>,
    pub last_sequence: u64,
    /// An on-demand camera parked until someone wants frames: it captures nothing while set
    /// (tests wait on it instead of watching a counter stand still for a while).
    pub idle: bool,
}

impl Default for CameraHealth {
    fn default() -> Self {
        Self {
            state: CameraState::Starting,
            last_error: None,
            frames_captured: 0,
            frames_dropped: 0,
            frames_incomplete: 0,
            reconnect_attempts: 0,
            last_frame_time: None,
            last_sequence: 0,
            idle: false,
        }
    }
}

/// Which eyes a frame request wants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EyeSelection {
    /// Every eye the camera has.
    All,
    One(Eye),
}

/// The robot's base frame's name in every answer.
pub const BASE_FRAME: &str = "base";

/// The frames of a 3D answer: the camera's optical frame, and `base_T_camera` at capture or
/// why it is not known (`cameras::placement` finds them).
#[derive(Debug, Clone)]
pub struct Frames {
    pub camera_frame: String,
    pub base_t_camera: Result<rovis_vision::frames::UncertainTransform, String>,
}

/// Where a camera is on or beside the robot, from CalibrateHandEye: kept with the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraMount {
    pub mount: rovis_vision::hand_eye::Mount,
    /// `flange_T_CAMERA_optical` or `base_T_CAMERA_optical`, with its frames.
    pub transform: rovis_vision::hand_eye::ros::StaticTransform,
    /// Of a perturbation on the transform's right: rotation vector (rad), translation (m).
    pub covariance: nalgebra::Matrix6<f64>,
    pub rms_px: f64,
    /// For an eye-to-hand camera on a pan-tilt head: the head's pose the transform holds at.
    pub head_pose: Option<PanTilt>,
}

/// A pan-tilt camera's head from CalibratePanTilt: its two axes and their covariance, kept
/// with the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadChain {
    pub chain: rovis_vision::pan_tilt::chain::PanTiltChain,
    pub covariance: nalgebra::SMatrix<f64, 8, 8>,
    pub rms_px: f64,
}

impl HeadChain {
    /// How the camera moves when the head turns from `from` to `to`, with its covariance.
    pub fn motion(&self, from: PanTilt, to: PanTilt) -> rovis_vision::frames::UncertainTransform {
        rovis_vision::pan_tilt::calibrate::camera_motion(&self.chain, &self.covariance, from, to)
    }

    /// The camera's pose's one σ (rotation rad, translation m; the largest axis of each) at
    /// the worst pose of `limits`, every 10°: how well the chain places the camera anywhere.
    pub fn worst_sigma(&self, limits: PanTiltLimits) -> (f64, f64) {
        let steps = |from: f64, to: f64| {
            (0..)
                .map(move |step| from + 10.0 * f64::from(step))
                .take_while(move |angle| *angle <= to)
                .chain([to])
        };
        let mut worst: (f64, f64) = (0.0, 0.0);
        for pan_deg in steps(limits.min_pan_deg, limits.max_pan_deg) {
            for tilt_deg in steps(limits.min_tilt_deg, limits.max_tilt_deg) {
                let motion = self.motion(PanTilt::default(), PanTilt { pan_deg, tilt_deg });
                let (rad, m) = rovis_vision::hand_eye::sigma(&motion.covariance);
                worst = (worst.0.max(rad), worst.1.max(m));
            }
        }
        worst
    }
}

impl CameraMount {
    /// A calibration's result as camera `camera_id` keeps it: the transform between its
    /// frames (the parent, "flange" or "base", and the camera's optical frame), its covariance
    /// and fit (the board and each view's fit are the call's alone).
    pub fn of(
        result: &rovis_vision::hand_eye::HandEyeCalibration,
        camera_id: &str,
        head_pose: Option<PanTilt>,
    ) -> Self {
        let parent = match result.mount {
            rovis_vision::hand_eye::Mount::EyeInHand => "flange",
            rovis_vision::hand_eye::Mount::EyeToHand => "base",
        };
        CameraMount {
            mount: result.mount,
            transform: rovis_vision::hand_eye::ros::StaticTransform {
                parent: parent.to_owned(),
                child: format!("{camera_id}_optical"),
                transform: result.transform,
            },
            covariance: result.covariance,
            rms_px: result.rms_px,
            head_pose,
        }
    }

    /// The transform with its covariance: what places the camera's points.
    pub fn uncertain(&self) -> rovis_vision::frames::UncertainTransform {
        rovis_vision::frames::UncertainTransform {
            transform: self.transform.transform,
            covariance: self.covariance,
        }
    }

    /// The ROS static transform's YAML, with a comment naming it and its fit: what
    /// `rovis hand-eye -o` writes and the database keeps.
    pub fn yaml(&self) -> String {
        let (sigma_rad, sigma_m) = rovis_vision::hand_eye::sigma(&self.covariance);
        self.transform.to_yaml(&format!(
            "{}_T_{} from rovis CalibrateHandEye (RMS {:.3} px; 1σ {:.4}°, {:.3} mm)",
            self.transform.parent,
            self.transform.child,
            self.rms_px,
            sigma_rad.to_degrees(),
            sigma_m * 1e3
        ))
    }
}

/// What a driver knows about its camera; may change when the device is (re)opened.
#[derive(Debug, Clone)]
pub struct CameraDescription {
    /// "synthetic", "workcell", "files" or "opencv".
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
    #[cfg(feature = "sim")]
    pub illumination: Option<Illumination>,
    pub pan_tilt: Option<PanTilt>,
    /// The file a frame was replayed from.
    pub source: Option<String>,
    /// What a GenICam device says of the frame.
    pub device: Option<DeviceFrame>,
}

/// A GenICam frame's own identity, beside the host's sequence and time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeviceFrame {
    /// The device's frame (block) id.
    pub frame_id: u64,
    /// The device clock's nanoseconds at exposure (its own epoch, not the host's).
    pub timestamp_ns: u64,
    /// As the PixelFormat feature names it ("BayerRG8").
    pub pixel_format: String,
    /// Where the frame's region starts on the sensor.
    pub offset_x: u32,
    pub offset_y: u32,
    /// The input line whose signal exposed the frame (a hardware trigger, `trigger = "Line0"`):
    /// each such frame is a part, inspected by the camera's trigger-mode monitors.
    pub trigger_line: Option<String>,
}

/// A request about a GenICam camera's features, answered on its camera's thread.
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureRequest {
    /// Every feature under the device's Root category.
    List,
    Get(String),
    /// Checked against the device's declaration, then written.
    Set(String, rovis_genicam::FeatureValue),
    /// A command feature (TriggerSoftware).
    Execute(String),
}

/// What a network camera's transport has counted over the driver's life.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TransportCounters {
    pub incomplete_frames: u64,
    pub missing_packets: u64,
    pub resend_requests: u64,
    pub resent_packets: u64,
}

/// Synthetic-scene state reported for debugging and tests.
#[cfg(feature = "sim")]
#[derive(Debug, Clone)]
pub struct SceneTruth {
    pub objects: Vec<GroundTruthObject>,
    pub containers: Vec<rovis_sim::ContainerTruth>,
    /// The left eye's model, to project the containers' boxes with.
    pub left_eye: rovis_vision::stereo::camera_model::PinholeIntrinsics,
    pub pan_tilt: PanTilt,
    pub illumination: Illumination,
}
