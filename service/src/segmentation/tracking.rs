//! TrackSegmentation: the closed loop over a camera stream. The tracker state lives in the
//! stream's task; each frame's step runs on the CPU pool like every other vision job.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::segment::{Tracker, TrackerParams};

use crate::cameras::Frame;
use crate::cameras::frames::{self, FrameFeed};
use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::runtime::streams::{self, StreamReceiver};
use crate::segmentation::segment::{recognize, search_params};
use crate::state::AppState;

/// Full sweep period when the request leaves it unset.
const DEFAULT_RESWEEP_EVERY: u32 = 30;

/// Validates the request and starts the stream; errors in the request come back before any
/// message, errors of a frame end the stream with that status.
pub fn track_segmentation(
    state: Arc<AppState>,
    request: &pb::TrackSegmentationRequest,
) -> Result<StreamReceiver<pb::TrackSegmentationResponse>, ServiceError> {
    let mut segment = search_params(request.width, request.s_min, request.v_min)?;
    segment.refine_width = request.refine_width;
    let camera_ref = request
        .camera
        .as_ref()
        .ok_or_else(|| ServiceError::invalid("camera", "is required: {cameraId, eye}"))?;
    let (camera, eye) = sources::camera_eye(&state, camera_ref, "camera.eye")?;
    let roi = request.roi.ok_or_else(|| {
        ServiceError::invalid("roi", "is required: {x, y, width, height} in image pixels")
    })?;
    // Refused before the stream starts where the camera's size is known; otherwise the first
    // frame refuses it.
    let description = camera.description();
    if description.width > 0 && description.height > 0 {
        rovis_vision::segment::check_roi(
            convert::rect_from(roi),
            description.width as i32,
            description.height as i32,
        )
        .map_err(|error| ServiceError::from_vision_params(error, "source"))?;
    }
    let min_interval = frames::min_interval(request.max_rate_hz)?;
    let params = TrackerParams {
        segment,
        resweep_every: request.resweep_every.unwrap_or(DEFAULT_RESWEEP_EVERY),
        ..TrackerParams::default()
    };
    let tracker = Arc::new(Mutex::new(Tracker::new(convert::rect_from(roi), params)));
    let max_frames = request.max_frames;
    let camera = camera.clone();
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 1, move |sender| async move {
        FrameFeed::new(&state, camera, eye, min_interval)
            .pump(&sender, max_frames, |frame| {
                step(&state, &tracker, frame, eye)
            })
            .await;
    }))
}

/// One frame through the tracker, as the stream's message.
async fn step(
    state: &AppState,
    tracker: &Arc<Mutex<Tracker>>,
    frame: Arc<Frame>,
    eye: crate::cameras::Eye,
) -> Result<pb::TrackSegmentationResponse, ServiceError> {
    let classifier = state.classes.classifier();
    let tracker = tracker.clone();
    let job_frame = frame.clone();
    let mut response = state
        .cpu
        .run_cancellable(move |cancel| {
            let image = job_frame.eye(eye)?;
            let started = Instant::now();
            let mut tracker = tracker
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let result = tracker
                .step(image, cancel)
                .map_err(|error| ServiceError::vision_failure(error, "tracking a frame"))?;
            let objects = result
                .objects
                .iter()
                .map(|tracked| Ok(recognize(&tracked.candidate, &classifier, false)?.0))
                .collect::<Result<Vec<_>, ServiceError>>()?;
            Ok::<_, ServiceError>(convert::tracking_step(
                &result,
                objects,
                (tracker.roi(), tracker.width()),
                started.elapsed().as_secs_f64() * 1e3,
            ))
        })
        .await??;
    response.frame_sequence = frame.sequence;
    response.capture_time = Some(convert::timestamp(frame.captured_at));
    Ok(response)
}
