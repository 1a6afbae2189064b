//! The live view (`GET /v1/cameras/{id}/stream.mjpg`): one JPEG encoder per camera eye, shared
//! by every viewer, at most [`LIVE_VIEW_FPS`] frames a second and at most
//! [`LIVE_VIEW_WIDTH`] pixels across (a 14 MP frame is for inspections, not for a browser).
//! The encoder publishes on a `watch` channel, so a viewer that falls behind gets the newest
//! frame when it is ready again, never a queue; the encoder stops when its last viewer goes.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use bytes::Bytes;
use tokio::sync::watch;

use crate::cameras::{CameraHandle, Eye};
use crate::error::ServiceError;
use crate::runtime::cpu::JobContext;
use crate::state::AppState;

/// Highest live-view frame rate; a slower camera sets its own.
pub const LIVE_VIEW_FPS: f64 = 10.0;
/// Widest live-view frame, pixels.
pub const LIVE_VIEW_WIDTH: i32 = 1280;
/// Viewers at once over all cameras; more are refused (503) rather than slowing the encoders.
pub const MAX_VIEWERS: usize = 32;
const JPEG_QUALITY: u8 = 80;

/// One encoded live-view frame.
#[derive(Debug)]
pub struct LiveFrame {
    pub sequence: u64,
    pub jpeg: Bytes,
}

type Feed = watch::Receiver<Option<Arc<LiveFrame>>>;
/// Where an encoder publishes; viewers subscribe to it.
type Publisher = Arc<watch::Sender<Option<Arc<LiveFrame>>>>;

/// The running encoders, by camera and eye, and the viewer count.
#[derive(Debug, Default)]
pub struct LiveViews {
    encoders: Mutex<HashMap<(String, Eye), Publisher>>,
    viewers: AtomicUsize,
}

/// A viewer's place: its frames, and its seat (released when dropped).
#[derive(Debug)]
pub struct Viewer {
    pub frames: Feed,
    state: Arc<AppState>,
    _client: crate::runtime::gate::ClientSlot,
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.state.live_views.viewers.fetch_sub(1, Ordering::SeqCst);
        self.state.metrics.live_view_viewers.dec();
    }
}

impl LiveViews {
    /// A new viewer of a camera's eye: joins the running encoder or starts one.
    pub fn watch(
        state: &Arc<AppState>,
        camera: &CameraHandle,
        eye: Eye,
    ) -> Result<Viewer, ServiceError> {
        let client = state.gate.client_slot()?;
        let views = &state.live_views;
        if views.viewers.fetch_add(1, Ordering::SeqCst) >= MAX_VIEWERS {
            views.viewers.fetch_sub(1, Ordering::SeqCst);
            return Err(ServiceError::Overloaded {
                limit: MAX_VIEWERS as u32,
            });
        }
        state.metrics.live_view_viewers.inc();
        let viewer = |frames| Viewer {
            frames,
            state: state.clone(),
            _client: client,
        };
        let mut encoders = views
            .encoders
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let key = (camera.id().to_owned(), eye);
        if let Some(sender) = encoders.get(&key) {
            return Ok(viewer(sender.subscribe()));
        }
        let sender = Arc::new(watch::channel(None).0);
        let frames = sender.subscribe();
        encoders.insert(key.clone(), sender.clone());
        state.metrics.live_view_encoders.inc();
        // One encoder serves every viewer: stream work, scheduled after requests.
        tokio::spawn(JobContext::STREAM.scope(encode(
            state.clone(),
            camera.clone(),
            eye,
            key,
            sender,
        )));
        Ok(viewer(frames))
    }
}

/// Why an encoder's loop ended.
enum Ended {
    /// Its last viewer went.
    Unwatched,
    /// The camera stopped or the server is shutting down.
    Finished,
}

/// Encodes the camera's newest frames while anybody watches, then leaves the registry.
async fn encode(
    state: Arc<AppState>,
    camera: CameraHandle,
    eye: Eye,
    key: (String, Eye),
    sender: Publisher,
) {
    loop {
        let ended = serve(&state, &camera, eye, &sender).await;
        let mut encoders = state
            .live_views
            .encoders
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        // A viewer that joined while the loop was ending is served on.
        if matches!(ended, Ended::Unwatched) && sender.receiver_count() > 0 {
            continue;
        }
        if encoders
            .get(&key)
            .is_some_and(|current| Arc::ptr_eq(current, &sender))
        {
            encoders.remove(&key);
        }
        state.metrics.live_view_encoders.dec();
        return;
    }
}

async fn serve(
    state: &Arc<AppState>,
    camera: &CameraHandle,
    eye: Eye,
    sender: &watch::Sender<Option<Arc<LiveFrame>>>,
) -> Ended {
    let mut frames = camera.subscribe(eye);
    let mut shutting_down = state.shutting_down.clone();
    let period = Duration::from_secs_f64(1.0 / LIVE_VIEW_FPS);
    let mut last_sequence = sender.borrow().as_ref().map_or(0, |frame| frame.sequence);
    let counter = state
        .metrics
        .live_view_frames
        .with_label_values(&[camera.id()]);
    loop {
        let started = tokio::time::Instant::now();
        let frame = tokio::select! {
            frame = frames.newer_than(last_sequence) => match frame {
                Ok(frame) => frame,
                Err(_stopped) => return Ended::Finished,
            },
            () = sender.closed() => return Ended::Unwatched,
            _ = shutting_down.wait_for(|stopping| *stopping) => return Ended::Finished,
        };
        last_sequence = frame.sequence;
        let encoded = state
            .cpu
            .run(move || {
                let image = frame.eye(eye)?;
                let smaller = rovis_vision::overlay::scaled_down(image, LIVE_VIEW_WIDTH).map_err(
                    |error| ServiceError::vision_failure(error, "encoding the live view"),
                )?;
                let jpeg = rovis_vision::encoding::encode(
                    smaller.as_ref().unwrap_or(image),
                    rovis_vision::encoding::ImageFormat::Jpeg {
                        quality: JPEG_QUALITY,
                    },
                )
                .map_err(|error| ServiceError::vision_failure(error, "encoding the live view"))?;
                Ok::<_, ServiceError>(LiveFrame {
                    sequence: frame.sequence,
                    jpeg: Bytes::from(jpeg),
                })
            })
            .await;
        match encoded {
            Ok(Ok(live)) => {
                counter.inc();
                sender.send_replace(Some(Arc::new(live)));
            }
            Ok(Err(error)) | Err(error) => {
                tracing::warn!(camera = camera.id(), %error, "live view frame not encoded");
            }
        }
        tokio::select! {
            () = tokio::time::sleep_until(started + period) => {}
            () = sender.closed() => return Ended::Unwatched,
        }
    }
}
