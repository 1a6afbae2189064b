//! The camera actor: a thread that owns one driver, paces captures, publishes frames, keeps
//! health, reopens a failed device with exponential backoff, and contains driver panics.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant, SystemTime};

use tokio::sync::watch;
use tracing::{info, warn};

use super::driver::{CameraDriver, DriverFactory, Eye, TransportCounters};
use super::{
    ActorTiming, CameraHandle, CameraHealth, CameraMetrics, CameraState, Command, Frame, Shared,
    lock,
};
use crate::config::CameraConfig;
use crate::error::ServiceError;

/// Longest the actor sleeps without looking at the stop flag.
const STOP_POLL: Duration = Duration::from_millis(50);

pub(super) fn spawn(
    config: &CameraConfig,
    mut factory: DriverFactory,
    timing: ActorTiming,
    metrics: CameraMetrics,
    stop: Arc<AtomicBool>,
) -> Result<(CameraHandle, std::thread::JoinHandle<()>), ServiceError> {
    let driver = factory()
        .map_err(|error| ServiceError::Internal(format!("camera '{}': {error}", config.id)))?;
    let shared = Arc::new(Shared {
        health: Mutex::new(CameraHealth::default()),
        description: Mutex::new(driver.describe()),
        pan_tilt: Mutex::new(driver.pan_tilt()),
        head_holder: Mutex::new(None),
        calibration: Mutex::new(None),
        mount: Mutex::new(None),
        head: Mutex::new(None),
        line_frames: tokio::sync::broadcast::channel(super::LINE_FRAME_QUEUE).0,
        demand: Default::default(),
    });
    let on_demand = driver.renders_on_demand();
    let (frames_sender, frames) = watch::channel(None);
    let (commands_sender, commands) = mpsc::channel();
    let id: Arc<str> = Arc::from(config.id.as_str());
    let handle = CameraHandle {
        id: id.clone(),
        frame_rate_hz: config.frame_rate_hz(),
        frames,
        shared: shared.clone(),
        commands: commands_sender,
    };
    let actor = Actor {
        id,
        driver,
        factory,
        timing,
        metrics,
        shared,
        frames: frames_sender,
        commands,
        stop,
        sequence: 0,
        is_open: false,
        on_demand,
        transport: TransportCounters::default(),
    };
    let thread = std::thread::Builder::new()
        .name(format!("camera-{}", config.id))
        .spawn(move || actor.run())
        .map_err(|error| ServiceError::Internal(format!("cannot start camera thread: {error}")))?;
    Ok((handle, thread))
}

struct Actor {
    id: Arc<str>,
    driver: Box<dyn CameraDriver>,
    factory: DriverFactory,
    timing: ActorTiming,
    metrics: CameraMetrics,
    shared: Arc<Shared>,
    frames: watch::Sender<Option<Arc<Frame>>>,
    commands: mpsc::Receiver<Command>,
    stop: Arc<AtomicBool>,
    sequence: u64,
    is_open: bool,
    /// Capture only while someone wants frames (after the first, which readiness needs).
    on_demand: bool,
    /// The driver's transport counters as last published to the metrics.
    transport: TransportCounters,
}

impl Actor {
    fn run(mut self) {
        let mut backoff = self.timing.reconnect_initial;
        let mut next_tick = Instant::now();
        loop {
            if !self.is_open {
                match self.guarded(|driver| driver.open()) {
                    Ok(()) => {
                        // The backoff starts again only after a frame: a device that opens
                        // and then fails every capture must not be reopened in a hot loop.
                        self.is_open = true;
                        *lock(&self.shared.description) = self.driver.describe();
                        info!(camera = %self.id, "camera opened");
                    }
                    Err(reason) => {
                        self.record_failure(reason, true);
                        if !self.wait_serving_commands(Instant::now() + backoff) {
                            break;
                        }
                        backoff = (backoff * 2).min(self.timing.reconnect_max);
                        next_tick = Instant::now();
                        continue;
                    }
                }
            }
            if self.on_demand && self.sequence > 0 && !self.wanted() {
                lock(&self.shared.health).idle = true;
                let woken = self.wait_for_demand();
                lock(&self.shared.health).idle = false;
                if !woken {
                    break;
                }
                // Idle time is not lateness: pace from the first capture after it.
                next_tick = Instant::now();
            }
            let started = SystemTime::now();
            let needed = self.eyes_needed();
            let captured = self.guarded(|driver| driver.capture(needed));
            self.count_transport();
            match captured {
                Ok(Some(capture)) => {
                    let _ = self.publish(capture, started);
                    backoff = self.timing.reconnect_initial;
                }
                Ok(None) => {
                    // Armed and answering, waiting for its trigger: as healthy as streaming.
                    self.armed();
                    backoff = self.timing.reconnect_initial;
                }
                Err(reason) => {
                    self.metrics.frames_dropped.inc();
                    lock(&self.shared.health).frames_dropped += 1;
                    self.record_failure(reason, false);
                    let _ = self.guarded(|driver| {
                        driver.close();
                        Ok(())
                    });
                    self.is_open = false;
                    // The first reopen after frames is at once (a glitch); a device that keeps
                    // failing waits longer each time, serving commands and the stop flag.
                    if backoff > self.timing.reconnect_initial
                        && !self.wait_serving_commands(Instant::now() + backoff)
                    {
                        break;
                    }
                    backoff = (backoff * 2).min(self.timing.reconnect_max);
                    next_tick = Instant::now();
                    continue;
                }
            }
            next_tick += self.timing.frame_period;
            let now = Instant::now();
            if next_tick < now {
                // The capture overran: the ticks it covered produced no frame.
                let behind =
                    (now - next_tick).as_secs_f64() / self.timing.frame_period.as_secs_f64();
                let missed = behind.floor() as u64 + 1;
                self.metrics.frames_dropped.inc_by(missed);
                lock(&self.shared.health).frames_dropped += missed;
                next_tick += self.timing.frame_period * missed as u32;
            }
            if !self.wait_serving_commands(next_tick) {
                break;
            }
        }
        self.driver.close();
        lock(&self.shared.health).state = CameraState::Stopped;
        info!(camera = %self.id, "camera stopped");
    }

    fn armed(&mut self) {
        let mut health = lock(&self.shared.health);
        if health.state != CameraState::Streaming {
            info!(camera = %self.id, "camera armed, waiting for triggers");
        }
        health.state = CameraState::Streaming;
        health.reconnect_attempts = 0;
    }

    /// Publishes a capture as the camera's newest frame; answers the frame.
    fn publish(&mut self, capture: super::Capture, started: SystemTime) -> Arc<Frame> {
        self.sequence += 1;
        let frame = Frame {
            sequence: self.sequence,
            captured_at: capture.captured_at.unwrap_or(started),
            eyes: capture.eyes,
            metadata: capture.metadata,
        };
        let captured_at = frame.captured_at;
        let frame = Arc::new(frame);
        self.frames.send_replace(Some(frame.clone()));
        let line_triggered =
            (frame.metadata.device.as_ref()).is_some_and(|device| device.trigger_line.is_some());
        if line_triggered {
            // Nobody listening (no trigger-mode monitor) is not an error.
            let _ = self.shared.line_frames.send(frame.clone());
        }
        self.metrics.frames_captured.inc();
        let mut health = lock(&self.shared.health);
        if health.state != CameraState::Streaming {
            info!(camera = %self.id, sequence = self.sequence, "camera streaming");
        }
        health.state = CameraState::Streaming;
        health.frames_captured += 1;
        health.reconnect_attempts = 0;
        health.last_frame_time = Some(captured_at);
        health.last_sequence = self.sequence;
        frame
    }

    /// Adds what the driver's transport counted since the last look to the metrics and health
    /// (a driver replaced after a panic starts from zero: its counts are taken whole).
    fn count_transport(&mut self) {
        let Some(now) = self.driver.transport() else {
            return;
        };
        let delta = |now: u64, before: u64| if now >= before { now - before } else { now };
        let before = self.transport;
        let incomplete = delta(now.incomplete_frames, before.incomplete_frames);
        self.metrics.incomplete_frames.inc_by(incomplete);
        self.metrics
            .missing_packets
            .inc_by(delta(now.missing_packets, before.missing_packets));
        self.metrics
            .resend_requests
            .inc_by(delta(now.resend_requests, before.resend_requests));
        self.metrics
            .resent_packets
            .inc_by(delta(now.resent_packets, before.resent_packets));
        lock(&self.shared.health).frames_incomplete += incomplete;
        self.transport = now;
    }

    fn record_failure(&mut self, reason: String, reopening: bool) {
        // Drivers quote their source in errors; an RTSP URL's password must not reach the log,
        // ListCameras or /readyz.
        let reason = crate::config::redact::without_userinfo(&reason);
        let mut health = lock(&self.shared.health);
        if reopening {
            health.reconnect_attempts += 1;
            self.metrics.reconnects.inc();
        }
        warn!(camera = %self.id, attempt = health.reconnect_attempts, error = %reason, "camera failed");
        health.last_error = Some(reason);
        // A camera that never delivered stays "starting" through its first failures only
        // if it has no error to show; once it has failed, operators should see it reconnecting.
        health.state = CameraState::Reconnecting;
    }

    /// Runs a driver call, turning a panic into an error and replacing the driver, whose state
    /// after a panic cannot be trusted.
    fn guarded<T>(
        &mut self,
        call: impl FnOnce(&mut dyn CameraDriver) -> Result<T, String>,
    ) -> Result<T, String> {
        match catch_unwind(AssertUnwindSafe(|| call(self.driver.as_mut()))) {
            Ok(result) => result,
            Err(payload) => {
                let message = payload
                    .downcast_ref::<&str>()
                    .map(|text| (*text).to_owned())
                    .or_else(|| payload.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                self.is_open = false;
                match catch_unwind(AssertUnwindSafe(|| (self.factory)())) {
                    Ok(Ok(driver)) => self.driver = driver,
                    Ok(Err(error)) => {
                        warn!(camera = %self.id, %error, "cannot recreate driver after panic")
                    }
                    Err(_) => warn!(camera = %self.id, "driver factory panicked"),
                }
                Err(format!("driver panicked: {message}"))
            }
        }
    }

    /// Someone reads frames now, or did within the keep-warm time.
    fn wanted(&self) -> bool {
        self.shared.demand[0].now_or_within(self.timing.keep_warm)
    }

    /// The eyes to capture: an on-demand camera exposes the right eye only while someone wants
    /// it (or did within the keep-warm time); any other camera delivers what it has.
    fn eyes_needed(&self) -> Eye {
        if !self.on_demand || self.shared.demand[1].now_or_within(self.timing.keep_warm) {
            Eye::Right
        } else {
            Eye::Left
        }
    }

    /// Answers commands until someone wants frames; false when the actor should stop.
    fn wait_for_demand(&mut self) -> bool {
        loop {
            if self.stop.load(Ordering::SeqCst) {
                return false;
            }
            if self.wanted() {
                return true;
            }
            match self.commands.recv_timeout(STOP_POLL) {
                Ok(command) => self.handle(command),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => return false,
            }
        }
    }

    /// Answers commands until `deadline`; false when the actor should stop.
    fn wait_serving_commands(&mut self, deadline: Instant) -> bool {
        loop {
            if self.stop.load(Ordering::SeqCst) {
                return false;
            }
            let now = Instant::now();
            if now >= deadline {
                return true;
            }
            match self.commands.recv_timeout((deadline - now).min(STOP_POLL)) {
                Ok(command) => self.handle(command),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                // Every handle is gone: nobody can ask for frames any more.
                Err(mpsc::RecvTimeoutError::Disconnected) => return false,
            }
        }
    }

    fn handle(&mut self, command: Command) {
        let effective_from = self.sequence + 1;
        match command {
            Command::SetPanTilt(pose, reply) => {
                let result = self.guarded_control(|driver| driver.set_pan_tilt(pose));
                *lock(&self.shared.pan_tilt) = self.driver.pan_tilt();
                let _ = reply.send(result.map(|()| effective_from));
            }
            #[cfg(feature = "sim")]
            Command::SetIllumination(illumination, reply) => {
                let result = self.guarded_control(|driver| driver.set_illumination(illumination));
                let _ = reply.send(result.map(|()| effective_from));
            }
            #[cfg(feature = "sim")]
            Command::SceneTruth(reply) => {
                let result = self.guarded_control(|driver| driver.scene_truth());
                let _ = reply.send(result);
            }
            Command::SoftwareTrigger(reply) => {
                let started = SystemTime::now();
                let result = self.guarded_control(|driver| driver.software_trigger());
                self.count_transport();
                let answer =
                    result.map(|capture| capture.map(|capture| self.publish(capture, started)));
                let _ = reply.send(answer);
            }
            Command::Features(request, reply) => {
                let result = self.guarded_control(|driver| driver.features(&request));
                // A changed size shows in the camera's description at once.
                *lock(&self.shared.description) = self.driver.describe();
                let _ = reply.send(result);
            }
            // Only wakes the actor; the loop looks at the demand itself.
            Command::Wake => {}
        }
    }

    fn guarded_control<T>(
        &mut self,
        call: impl FnOnce(&mut dyn CameraDriver) -> Result<T, super::ControlError>,
    ) -> Result<T, super::ControlError> {
        let mut outcome = None;
        let result = self.guarded(|driver| {
            outcome = Some(call(driver));
            Ok(())
        });
        match (result, outcome) {
            (Ok(()), Some(outcome)) => outcome,
            (Err(reason), _) => Err(super::ControlError::Failed(reason)),
            (Ok(()), None) => Err(super::ControlError::Failed(
                "the driver gave no answer".into(),
            )),
        }
    }
}
