//! Frames for clients: pick the eyes, wait for the frame, encode it on the CPU pool. Shared by
//! the gRPC and HTTP handlers so both answer the same way.

use std::sync::Arc;
use std::time::Duration;

use std::future::Future;

use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::ImageFormat;

use crate::cameras::EyeSelection;
use crate::cameras::{CameraHandle, Eye, Frame, FrameSubscription};
use crate::convert;
use crate::error::ServiceError;
use crate::runtime::streams::{self, StreamReceiver, StreamSender};
use crate::state::AppState;

/// A validated request for one frame.
#[derive(Debug, Clone)]
pub struct FrameRequest {
    pub camera_id: String,
    pub eyes: EyeSelection,
    pub format: ImageFormat,
    pub after_sequence: u64,
}

/// The eyes to send, checked against what the camera has.
pub fn eyes_for(camera: &CameraHandle, selection: EyeSelection) -> Result<Vec<Eye>, ServiceError> {
    let available = camera.description().eyes;
    match selection {
        EyeSelection::All if available >= 2 => Ok(vec![Eye::Left, Eye::Right]),
        EyeSelection::All => Ok(vec![Eye::Left]),
        EyeSelection::One(Eye::Right) if available < 2 => Err(ServiceError::invalid(
            "eye",
            format!(
                "camera '{}' is a mono camera; it has only EYE_LEFT",
                camera.id()
            ),
        )),
        EyeSelection::One(eye) => Ok(vec![eye]),
    }
}

/// GetFrame: the newest frame after `after_sequence`, encoded, waiting at most
/// [`AppState::frame_wait`].
pub async fn get_frame(
    state: &AppState,
    request: pb::GetFrameRequest,
) -> Result<pb::GetFrameResponse, ServiceError> {
    let frame_request = FrameRequest {
        eyes: convert::eye_selection(request.eye, "eye")?,
        format: convert::image_format(request.encoding, request.jpeg_quality)?,
        after_sequence: request.after_sequence,
        camera_id: request.camera_id,
    };
    let frame = encoded_frame(state, &frame_request).await?;
    Ok(convert::frame_answer(frame))
}

/// StreamFrames: each newer frame, encoded, no faster than `max_rate_hz`, until `max_frames`
/// (0: until the client goes away or the server stops). The request is checked before the
/// stream starts.
pub fn stream_frames(
    state: Arc<AppState>,
    request: pb::StreamFramesRequest,
) -> Result<StreamReceiver<pb::StreamFramesResponse>, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?.clone();
    let eyes = eyes_for(&camera, convert::eye_selection(request.eye, "eye")?)?;
    let format = convert::image_format(request.encoding, request.jpeg_quality)?;
    let min_interval = min_interval(request.max_rate_hz)?;
    let max_frames = request.max_frames;
    let permit = state.gate.open_stream()?;
    // Capacity 1: a slow reader holds the producer back, which then sends the newest frame
    // rather than a queue of old ones.
    Ok(streams::spawn(permit, 1, move |sender| async move {
        let feed = FrameFeed::new(&state, camera, Eye::rightmost(&eyes), min_interval);
        let camera_id = feed.camera().id().to_owned();
        feed.pump(&sender, max_frames, |frame| {
            let (state, camera_id, eyes) = (&state, &camera_id, eyes.clone());
            async move {
                encode(state, camera_id, frame, eyes, format)
                    .await
                    .map(convert::frame_message)
            }
        })
        .await;
    }))
}

/// The newest frame after `request.after_sequence`, encoded (GetFrame, and HTTP's frame files).
pub async fn encoded_frame(
    state: &AppState,
    request: &FrameRequest,
) -> Result<pb::Frame, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    let eyes = eyes_for(camera, request.eyes)?;
    let frame = camera
        .frame_after(
            request.after_sequence,
            state.frame_wait(),
            Eye::rightmost(&eyes),
        )
        .await?;
    encode(state, camera.id(), frame, eyes, request.format).await
}

/// Encodes the chosen eyes of a frame on the CPU pool.
pub async fn encode(
    state: &AppState,
    camera_id: &str,
    frame: Arc<Frame>,
    eyes: Vec<Eye>,
    format: ImageFormat,
) -> Result<pb::Frame, ServiceError> {
    let job_frame = frame.clone();
    let images = state
        .cpu
        .run(move || {
            eyes.iter()
                .map(|eye| Ok((*eye, convert::image(job_frame.eye(*eye)?, format)?)))
                .collect::<Result<Vec<_>, ServiceError>>()
        })
        .await??;
    Ok(convert::frame(camera_id, &frame, images))
}

/// The slowest rate a stream may ask for: one message per 1000 s. A slower stream would only
/// hold its resources without sending, and the reciprocal of a tiny rate overflows `Duration`
/// (near 1e-19 Hz, `Instant` arithmetic too), which would panic the handler.
pub const MIN_STREAM_RATE_HZ: f64 = 0.001;

/// `max_rate_hz` of a stream request as the least time between two messages.
pub fn min_interval(max_rate_hz: f64) -> Result<Duration, ServiceError> {
    if max_rate_hz == 0.0 {
        return Ok(Duration::ZERO);
    }
    if !(max_rate_hz.is_finite() && max_rate_hz >= MIN_STREAM_RATE_HZ) {
        return Err(ServiceError::invalid(
            "max_rate_hz",
            format!(
                "{max_rate_hz} must be 0 (the camera's rate) or at least {MIN_STREAM_RATE_HZ} \
                 messages per second"
            ),
        ));
    }
    Duration::try_from_secs_f64(1.0 / max_rate_hz)
        .map_err(|error| ServiceError::invalid("max_rate_hz", error.to_string()))
}

/// The frames a server stream sends: each newer than the last one handed out, no sooner than
/// the rate allows. Frames that arrive while the consumer is busy are skipped: a slow client
/// gets the newest frame, never a queue of old ones.
#[derive(Debug)]
pub struct FrameFeed {
    camera: CameraHandle,
    frames: FrameSubscription,
    shutting_down: watch::Receiver<bool>,
    min_interval: Duration,
    last_sequence: u64,
    last_sent: Option<Instant>,
}

impl FrameFeed {
    pub fn new(
        state: &AppState,
        camera: CameraHandle,
        needed: Eye,
        min_interval: Duration,
    ) -> Self {
        Self {
            frames: camera.subscribe(needed),
            camera,
            shutting_down: state.shutting_down.clone(),
            min_interval,
            last_sequence: 0,
            last_sent: None,
        }
    }

    pub fn camera(&self) -> &CameraHandle {
        &self.camera
    }

    /// Makes the next frame one captured from now on: frames published so far are passed
    /// over, and no rate wait applies (a trigger sets the pace).
    pub fn skip_to_now(&mut self) {
        if let Some(frame) = self.frames.borrow_and_update().as_ref() {
            self.last_sequence = self.last_sequence.max(frame.sequence);
        }
        self.last_sent = None;
    }

    /// The next frame; `None` when the stream should end quietly (the client went away, or
    /// the server is stopping), an error when the camera stopped.
    pub async fn next<T>(
        &mut self,
        client: &mpsc::Sender<T>,
    ) -> Option<Result<Arc<Frame>, ServiceError>> {
        if let Some(previous) = self.last_sent {
            tokio::select! {
                () = tokio::time::sleep_until(previous + self.min_interval) => {}
                () = client.closed() => return None,
                _ = self.shutting_down.wait_for(|stopping| *stopping) => return None,
            }
        }
        let frame = tokio::select! {
            result = self.frames.newer_than(self.last_sequence) => result.ok(),
            () = client.closed() => return None,
            _ = self.shutting_down.wait_for(|stopping| *stopping) => return None,
        };
        let Some(frame) = frame else {
            return Some(Err(ServiceError::CameraUnavailable {
                id: self.camera.id().to_owned(),
                reason: "the camera stopped".into(),
            }));
        };
        self.last_sequence = frame.sequence;
        self.last_sent = Some(Instant::now());
        Some(Ok(frame))
    }

    /// Sends `step` of each frame the feed hands out, until the client goes, the server stops,
    /// a step or the camera fails (the error is sent), or `max` messages are sent (0: no
    /// limit). The loop of StreamFrames and of tracking.
    pub async fn pump<T, Step>(
        mut self,
        sender: &StreamSender<T>,
        max: u32,
        mut step: impl FnMut(Arc<Frame>) -> Step,
    ) where
        Step: Future<Output = Result<T, ServiceError>>,
    {
        let mut sent = 0u32;
        while let Some(next) = self.next(sender).await {
            let item = match next {
                Ok(frame) => step(frame).await,
                Err(error) => Err(error),
            };
            let failed = item.is_err();
            if sender.send(item).await.is_err() || failed {
                return;
            }
            sent += 1;
            if max > 0 && sent >= max {
                return;
            }
        }
    }
}
