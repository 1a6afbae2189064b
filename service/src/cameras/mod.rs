//! The camera domain: CameraService's calls and everything that reads frames.
//!
//! Cameras are actors. Each camera is a thread that owns its device, publishes its newest frame
//! on a `watch` channel, counts frames and drops, reports health, and reopens the device with
//! exponential backoff when it fails. Request handlers only ever hold a [`CameraHandle`]. This
//! file is the registry and the handle; beside it:
//!
//! - `describe`: ListCameras, GetCalibration, GetPanTilt and SetPanTilt;
//! - `features`: DiscoverDevices and a GenICam camera's features;
//! - `frames`: GetFrame and StreamFrames, and the frame feed that streams of any domain use;
//! - `calibration`: Calibrate, and the stored calibrations applied at start;
//! - `sources`: the image a vision request names (a camera eye's frame or an upload);
//! - `live_view`: the MJPEG live view's shared encoders;
//! - `registry`: every configured camera by id, started and stopped together;
//! - `driver` and `drivers/`: what a device must do, the driver a config asks for, and the
//!   synthetic, workcell, files, OpenCV and GenICam drivers.

mod actor;
pub mod board_views;
pub mod calibration;
pub mod describe;
pub mod driver;
mod drivers;
pub mod features;
pub mod frames;
pub mod hand_eye;
pub mod head;
pub mod live_view;
pub mod placement;
mod registry;
pub mod sources;
pub mod uploads;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant, SystemTime};

use tokio::sync::{broadcast, oneshot, watch};

#[cfg(feature = "sim")]
use rovis_sim::Illumination;
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::stereo::camera_model::CameraCalibration;

pub use self::driver::{CameraDriver, Capture, ControlError, DriverFactory};
pub use self::drivers::driver_factory;
pub use self::registry::CameraRegistry;
use crate::error::ServiceError;
#[cfg(feature = "sim")]
pub use crate::model::camera::SceneTruth;
pub use crate::model::camera::{
    CameraDescription, CameraHealth, CameraMount, CameraState, CaptureMetadata, DeviceFrame, Eye,
    EyeSelection, FeatureRequest, Frame, HeadChain,
};
use crate::runtime::metrics::CameraMetrics;

/// Line-triggered frames a reader may fall behind by before it loses one.
pub const LINE_FRAME_QUEUE: usize = 64;

/// State the actor shares with handles; locked only for copies, never across I/O.
#[derive(Debug)]
struct Shared {
    health: Mutex<CameraHealth>,
    description: Mutex<CameraDescription>,
    /// Where the head points, for cameras with one.
    pan_tilt: Mutex<Option<PanTilt>>,
    /// Who holds the head (a centring run), while someone does: SetPanTilt and other runs are
    /// refused meanwhile instead of fighting over it.
    head_holder: Mutex<Option<String>>,
    /// A calibration made by the Calibrate RPC (or kept from one), which wins over the
    /// driver's (the configured file).
    calibration: Mutex<Option<CameraCalibration>>,
    /// Where the camera is on or beside the robot (CalibrateHandEye), when known.
    mount: Mutex<Option<CameraMount>>,
    /// The pan-tilt head's chain (CalibratePanTilt), when calibrated.
    head: Mutex<Option<HeadChain>>,
    /// Every frame an input line triggered, in order: unlike the newest-frame channel, none
    /// is passed over for a newer one, since each is a part.
    line_frames: broadcast::Sender<Arc<Frame>>,
    /// Readers that want frames now (open subscriptions and requests waiting for a frame):
    /// `[0]` counts all of them, `[1]` those that need both eyes. A camera that renders on
    /// demand captures only while someone wants frames, and exposes its right eye only while
    /// someone wants it.
    demand: [Wanted; 2],
}

/// How many readers want something of a camera, and when the last of them stopped.
#[derive(Debug, Default)]
struct Wanted {
    readers: AtomicUsize,
    last: Mutex<Option<Instant>>,
}

impl Wanted {
    /// Someone wants it now, or did within `keep_warm`: a client calling in a loop then finds
    /// a fresh frame without waiting for a render.
    fn now_or_within(&self, keep_warm: Duration) -> bool {
        self.readers.load(Ordering::SeqCst) > 0
            || lock(&self.last).is_some_and(|last| last.elapsed() < keep_warm)
    }

    /// Someone wanted it just now: the keep-warm time starts again.
    fn touch(&self) {
        *lock(&self.last) = Some(Instant::now());
    }
}

/// Requests to the actor, answered on its thread between captures.
#[derive(Debug)]
enum Command {
    SetPanTilt(PanTilt, oneshot::Sender<Result<u64, ControlError>>),
    #[cfg(feature = "sim")]
    SetIllumination(Illumination, oneshot::Sender<Result<u64, ControlError>>),
    #[cfg(feature = "sim")]
    SceneTruth(oneshot::Sender<Result<SceneTruth, ControlError>>),
    /// Answers the frame the trigger exposed, as published, or None when the camera has no
    /// software trigger.
    SoftwareTrigger(oneshot::Sender<Result<Option<Arc<Frame>>, ControlError>>),
    Features(
        FeatureRequest,
        oneshot::Sender<Result<Vec<rovis_genicam::Feature>, ControlError>>,
    ),
    /// Someone started wanting frames: an idle on-demand camera captures again.
    Wake,
}

/// Timing of one camera's actor.
#[derive(Debug, Clone, Copy)]
pub struct ActorTiming {
    pub frame_period: Duration,
    /// How long an on-demand camera keeps capturing after its last reader.
    pub keep_warm: Duration,
    pub reconnect_initial: Duration,
    pub reconnect_max: Duration,
}

/// What the rest of the service holds of a camera: cheap to clone, never blocks on the device.
#[derive(Debug, Clone)]
pub struct CameraHandle {
    id: Arc<str>,
    frame_rate_hz: f64,
    frames: watch::Receiver<Option<Arc<Frame>>>,
    shared: Arc<Shared>,
    commands: mpsc::Sender<Command>,
}

/// The pan-tilt head of one camera, held by one run (CenterContainer) until dropped.
#[derive(Debug)]
pub struct HeadLease {
    camera: CameraHandle,
}

impl HeadLease {
    /// Turns the held head, as [`CameraHandle::set_pan_tilt`] does for everyone else.
    pub async fn set_pan_tilt(&self, pose: PanTilt) -> Result<u64, ServiceError> {
        self.camera.turn(pose).await
    }
}

impl Drop for HeadLease {
    fn drop(&mut self) {
        *lock(&self.camera.shared.head_holder) = None;
    }
}

/// How long a control request may wait for the actor: it answers between captures, so one
/// slow capture plus margin.
const CONTROL_TIMEOUT: Duration = Duration::from_secs(5);

impl CameraHandle {
    pub fn id(&self) -> &str {
        &self.id
    }

    pub fn frame_rate_hz(&self) -> f64 {
        self.frame_rate_hz
    }

    pub fn description(&self) -> CameraDescription {
        let mut description = lock(&self.shared.description).clone();
        if let Some(calibration) = lock(&self.shared.calibration).clone() {
            description.calibration = Some(calibration);
        }
        description
    }

    /// Replaces the camera's calibration (with one from the Calibrate RPC) until restart.
    pub fn set_calibration(&self, calibration: CameraCalibration) {
        *lock(&self.shared.calibration) = Some(calibration);
    }

    /// Where the camera is on or beside the robot, when it has been hand-eye calibrated.
    pub fn mount(&self) -> Option<CameraMount> {
        lock(&self.shared.mount).clone()
    }

    /// Replaces the camera's mount (with one from CalibrateHandEye, or kept from one).
    pub fn set_mount(&self, mount: CameraMount) {
        *lock(&self.shared.mount) = Some(mount);
    }

    /// The pan-tilt head's chain, when it has been calibrated.
    pub fn head(&self) -> Option<HeadChain> {
        lock(&self.shared.head).clone()
    }

    /// Replaces the head's chain (with one from CalibratePanTilt, or kept from one).
    pub fn set_head(&self, head: HeadChain) {
        *lock(&self.shared.head) = Some(head);
    }

    pub fn health(&self) -> CameraHealth {
        lock(&self.shared.health).clone()
    }

    /// The head's current pose, or FAILED_PRECONDITION for a camera without a head.
    pub fn pan_tilt(&self) -> Result<PanTilt, ServiceError> {
        (*lock(&self.shared.pan_tilt)).ok_or_else(|| ServiceError::NoPanTilt {
            id: self.id.to_string(),
        })
    }

    /// A receiver of the newest frames holding the eye `needed` and those left of it, for streaming. While it
    /// is alive the camera captures at its frame rate; an on-demand camera stops again when the
    /// last one is dropped.
    pub fn subscribe(&self, needed: Eye) -> FrameSubscription {
        FrameSubscription {
            frames: self.frames.clone(),
            _demand: self.want_frames(needed),
            needed,
        }
    }

    /// Each frame an input line triggers from now on (a GenICam camera with a hardware
    /// trigger), none passed over: the trigger-mode monitors' parts. A receiver that falls
    /// [`LINE_FRAME_QUEUE`] frames behind is told how many it lost.
    pub fn line_triggered_frames(&self) -> broadcast::Receiver<Arc<Frame>> {
        self.shared.line_frames.subscribe()
    }

    /// The sequence of the newest published frame (0 before the first), without asking for
    /// a new one.
    pub fn newest_sequence(&self) -> u64 {
        self.frames
            .borrow()
            .as_ref()
            .map_or(0, |frame| frame.sequence)
    }

    /// Registers a reader and wakes an idle on-demand camera.
    fn want_frames(&self, needed: Eye) -> Demand {
        for wanted in &self.shared.demand[..=needed.index()] {
            wanted.readers.fetch_add(1, Ordering::SeqCst);
        }
        // The actor may be gone (shutting down); the frame wait reports that.
        let _ = self.commands.send(Command::Wake);
        Demand {
            shared: self.shared.clone(),
            needed,
        }
    }

    /// The newest frame when it is recent enough to answer a request for "the newest frame": no
    /// older than a capturing camera's newest frame can be (one period since the next capture
    /// began, plus that capture's own time: two periods at most). An older one was captured
    /// before an on-demand camera idled (the scene may have changed since), or by a device that
    /// has stalled without failing: a request then waits for a new frame and, if none comes
    /// within its wait, answers UNAVAILABLE rather than let a robot act on an old image.
    fn fresh_newest(&self, needed: Eye) -> Option<Arc<Frame>> {
        let newest = self
            .frames
            .borrow()
            .clone()
            .filter(|frame| frame.has(needed))?;
        let oldest = Duration::from_secs_f64(2.0 / self.frame_rate_hz);
        let age = SystemTime::now()
            .duration_since(newest.captured_at)
            .unwrap_or_default();
        (age <= oldest).then_some(newest)
    }

    /// The newest frame with a sequence above `after_sequence` and the eyes `needed` names,
    /// waiting at most `wait` for it. A camera that is reconnecting answers at once with its
    /// last error rather than a stale frame.
    pub async fn frame_after(
        &self,
        after_sequence: u64,
        wait: Duration,
        needed: Eye,
    ) -> Result<Arc<Frame>, ServiceError> {
        let health = self.health();
        if health.state == CameraState::Reconnecting || health.state == CameraState::Stopped {
            return Err(self.unavailable(&health));
        }
        // A frame newer than asked for that is still fresh answers at once; otherwise wait
        // for one captured from now on (an on-demand camera captures it for this request).
        let floor = match self.fresh_newest(needed) {
            Some(frame) if frame.sequence > after_sequence => {
                // A reader served at once still wants frames: without this, a client calling
                // in a loop would let the camera idle after its keep-warm time, and one call
                // in every few seconds would wait for a new capture.
                self.shared.demand[..=needed.index()]
                    .iter()
                    .for_each(Wanted::touch);
                return Ok(frame);
            }
            Some(_) => after_sequence,
            None => after_sequence.max(self.newest_sequence()),
        };
        let mut frames = self.subscribe(needed);
        match tokio::time::timeout(wait, frames.newer_than(floor)).await {
            Ok(Ok(frame)) => Ok(frame),
            Ok(Err(_closed)) => Err(self.unavailable(&self.health())),
            Err(_elapsed) => {
                let health = self.health();
                if health.state == CameraState::Streaming {
                    Err(ServiceError::CameraUnavailable {
                        id: self.id.to_string(),
                        reason: format!(
                            "no frame after sequence {after_sequence} within {} ms",
                            wait.as_millis()
                        ),
                    })
                } else {
                    Err(self.unavailable(&health))
                }
            }
        }
    }

    fn unavailable(&self, health: &CameraHealth) -> ServiceError {
        let reason = match (&health.state, &health.last_error) {
            (CameraState::Starting, None) => "it has not delivered a frame yet".to_owned(),
            (CameraState::Stopped, _) => "the server is shutting down".to_owned(),
            (_, Some(error)) => {
                format!("{error} (reconnect attempt {})", health.reconnect_attempts)
            }
            (_, None) => "the device is not delivering frames".to_owned(),
        };
        ServiceError::CameraUnavailable {
            id: self.id.to_string(),
            reason,
        }
    }

    async fn command<T>(
        &self,
        make: impl FnOnce(oneshot::Sender<Result<T, ControlError>>) -> Command,
    ) -> Result<Result<T, ControlError>, ServiceError> {
        let (reply, answer) = oneshot::channel();
        self.commands
            .send(make(reply))
            .map_err(|_| self.unavailable(&self.health()))?;
        match tokio::time::timeout(CONTROL_TIMEOUT, answer).await {
            Ok(Ok(result)) => Ok(result),
            Ok(Err(_dropped)) => Err(self.unavailable(&self.health())),
            Err(_elapsed) => Err(ServiceError::CameraUnavailable {
                id: self.id.to_string(),
                reason: format!(
                    "its thread did not answer within {} s",
                    CONTROL_TIMEOUT.as_secs()
                ),
            }),
        }
    }

    /// Turns the head; answers the first frame sequence captured with the new pose. Refused
    /// with FAILED_PRECONDITION, naming the holder, while a [`HeadLease`] is held.
    pub async fn set_pan_tilt(&self, pose: PanTilt) -> Result<u64, ServiceError> {
        if let Some(holder) = lock(&self.shared.head_holder).clone() {
            return Err(ServiceError::HeadBusy {
                camera: self.id().to_owned(),
                holder,
            });
        }
        self.turn(pose).await
    }

    /// Takes the head for `holder` (said to whoever is refused meanwhile) until the lease is
    /// dropped.
    pub fn lease_head(&self, holder: String) -> Result<HeadLease, ServiceError> {
        let mut held = lock(&self.shared.head_holder);
        if let Some(holder) = held.clone() {
            return Err(ServiceError::HeadBusy {
                camera: self.id().to_owned(),
                holder,
            });
        }
        *held = Some(holder);
        Ok(HeadLease {
            camera: self.clone(),
        })
    }

    async fn turn(&self, pose: PanTilt) -> Result<u64, ServiceError> {
        let result = self
            .command(|reply| Command::SetPanTilt(pose, reply))
            .await?;
        result.map_err(|error| self.control_error(error, None, "pose"))
    }

    /// Changes a synthetic camera's illumination; answers the first sequence that shows it.
    #[cfg(feature = "sim")]
    pub async fn set_illumination(&self, illumination: Illumination) -> Result<u64, ServiceError> {
        let result = self
            .command(|reply| Command::SetIllumination(illumination, reply))
            .await?;
        result.map_err(|error| {
            self.control_error(error, Some("an adjustable illumination"), "illumination")
        })
    }

    #[cfg(feature = "sim")]
    pub async fn scene_truth(&self) -> Result<SceneTruth, ServiceError> {
        let result = self.command(Command::SceneTruth).await?;
        result.map_err(|error| self.control_error(error, Some("ground truth"), "camera_id"))
    }

    /// Fires the camera's software trigger, when it is in software-trigger mode, and answers
    /// the frame that exposure was published as; None for other cameras.
    pub async fn software_trigger(&self) -> Result<Option<Arc<Frame>>, ServiceError> {
        let result = self.command(Command::SoftwareTrigger).await?;
        result.map_err(|error| self.control_error(error, None, "camera_id"))
    }

    /// Lists, reads, writes or executes the camera's GenICam features on its thread.
    pub async fn features(
        &self,
        request: FeatureRequest,
    ) -> Result<Vec<rovis_genicam::Feature>, ServiceError> {
        let result = self
            .command(|reply| Command::Features(request, reply))
            .await?;
        result.map_err(|error| match error {
            ControlError::NotSupported => ServiceError::NoFeatures {
                id: self.id.to_string(),
            },
            other => self.control_error(other, None, "value"),
        })
    }

    /// Maps a driver's refusal: unsupported controls are a precondition (no head, or
    /// `synthetic_only` for simulation controls), rejected values point at `field_prefix`.
    fn control_error(
        &self,
        error: ControlError,
        synthetic_only: Option<&'static str>,
        field_prefix: &str,
    ) -> ServiceError {
        let id = self.id.to_string();
        match (error, synthetic_only) {
            (ControlError::NotSupported, None) => ServiceError::NoPanTilt { id },
            (ControlError::NotSupported, Some(what)) => ServiceError::NotSynthetic { id, what },
            (ControlError::Rejected(error), _) => ServiceError::from_vision(error, field_prefix),
            (ControlError::Refused { field, reason }, _) => ServiceError::invalid(field, reason),
            (ControlError::Failed(reason), _) => ServiceError::CameraUnavailable { id, reason },
            (ControlError::LineTriggered(line), _) => ServiceError::LineTriggered { id, line },
        }
    }
}

/// A stream's view of a camera's newest frame; the camera keeps capturing while it lives.
#[derive(Debug)]
pub struct FrameSubscription {
    frames: watch::Receiver<Option<Arc<Frame>>>,
    _demand: Demand,
    needed: Eye,
}

impl FrameSubscription {
    /// Waits for a frame newer than `sequence` with the eyes this subscription needs; an error
    /// when the camera stopped. A frame exposed just before this reader's want reached the
    /// camera may lack the right eye: it is passed over.
    pub async fn newer_than(&mut self, sequence: u64) -> Result<Arc<Frame>, CameraStopped> {
        let needed = self.needed;
        let wanted = |frame: &Option<Arc<Frame>>| {
            frame
                .as_ref()
                .is_some_and(|frame| frame.sequence > sequence && frame.has(needed))
        };
        match self.frames.wait_for(wanted).await {
            Ok(frame) => frame.clone().ok_or(CameraStopped),
            Err(_closed) => Err(CameraStopped),
        }
    }
}

/// The camera's actor has ended: no frame will come.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CameraStopped;

impl std::ops::Deref for FrameSubscription {
    type Target = watch::Receiver<Option<Arc<Frame>>>;

    fn deref(&self) -> &Self::Target {
        &self.frames
    }
}

impl std::ops::DerefMut for FrameSubscription {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.frames
    }
}

/// One reader's want of frames, counted in the camera's demand until dropped.
#[derive(Debug)]
struct Demand {
    shared: Arc<Shared>,
    needed: Eye,
}

impl Drop for Demand {
    fn drop(&mut self) {
        for wanted in &self.shared.demand[..=self.needed.index()] {
            wanted.touch();
            wanted.readers.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

/// Poisoning only means another thread panicked while holding the lock; the data (plain
/// counters and descriptions) is still meaningful, so use it.
fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}
