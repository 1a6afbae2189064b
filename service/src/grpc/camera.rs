//! CameraService over gRPC.

use std::sync::Arc;
use std::time::Duration;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::camera_service_server::CameraService;
use tokio::sync::mpsc;
use tokio::time::Instant;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status};
use tracing::instrument;

use super::client_deadline;
use crate::error::ServiceError;
use crate::frames::{self, FrameRequest};
use crate::state::AppState;
use crate::{camera_ops, convert};

#[derive(Debug, Clone)]
pub struct CameraGrpc {
    state: Arc<AppState>,
}

impl CameraGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl CameraService for CameraGrpc {
    #[instrument(skip_all)]
    async fn list_cameras(
        &self,
        _request: Request<pb::ListCamerasRequest>,
    ) -> Result<Response<pb::ListCamerasResponse>, Status> {
        Ok(Response::new(camera_ops::list(&self.state)))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_frame(
        &self,
        request: Request<pb::GetFrameRequest>,
    ) -> Result<Response<pb::GetFrameResponse>, Status> {
        let wait = self.state.frame_wait(client_deadline(request.metadata()));
        let message = request.into_inner();
        let frame_request = FrameRequest {
            camera_id: message.camera_id.clone(),
            eyes: convert::eye_selection(message.eye, "eye")?,
            format: convert::image_format(message.encoding, message.jpeg_quality)?,
            after_sequence: message.after_sequence,
        };
        let frame = frames::encoded_frame(&self.state, &frame_request, wait).await?;
        Ok(Response::new(pb::GetFrameResponse { frame: Some(frame) }))
    }

    type StreamFramesStream = ReceiverStream<Result<pb::StreamFramesResponse, Status>>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn stream_frames(
        &self,
        request: Request<pb::StreamFramesRequest>,
    ) -> Result<Response<Self::StreamFramesStream>, Status> {
        let message = request.into_inner();
        let camera = self.state.cameras.get(&message.camera_id)?.clone();
        let eyes = frames::eyes_for(&camera, convert::eye_selection(message.eye, "eye")?)?;
        let format = convert::image_format(message.encoding, message.jpeg_quality)?;
        if !(message.max_rate_hz.is_finite() && message.max_rate_hz >= 0.0) {
            return Err(ServiceError::invalid(
                "max_rate_hz",
                "must be 0 (the camera's rate) or a positive number of frames per second",
            )
            .into());
        }
        let min_interval = if message.max_rate_hz > 0.0 {
            Duration::from_secs_f64(1.0 / message.max_rate_hz)
        } else {
            Duration::ZERO
        };
        let max_frames = message.max_frames;
        // Capacity 1: a slow reader holds the producer back, which then sends the newest frame
        // rather than a queue of old ones.
        let (sender, receiver) = mpsc::channel(1);
        let state = self.state.clone();
        tokio::spawn(async move {
            let mut frames_watch = camera.subscribe();
            let mut shutting_down = state.shutting_down.clone();
            let mut last_sequence = 0;
            let mut last_sent: Option<Instant> = None;
            let mut sent = 0u32;
            loop {
                if let Some(previous) = last_sent {
                    tokio::select! {
                        () = tokio::time::sleep_until(previous + min_interval) => {}
                        () = sender.closed() => return,
                        _ = shutting_down.wait_for(|stopping| *stopping) => return,
                    }
                }
                let newer = |frame: &Option<Arc<crate::camera::Frame>>| {
                    frame
                        .as_ref()
                        .is_some_and(|frame| frame.sequence > last_sequence)
                };
                let frame = tokio::select! {
                    result = frames_watch.wait_for(newer) => match result {
                        Ok(frame) => frame.clone(),
                        Err(_) => None,
                    },
                    () = sender.closed() => return,
                    _ = shutting_down.wait_for(|stopping| *stopping) => return,
                };
                let Some(frame) = frame else {
                    let _ = sender
                        .send(Err(ServiceError::CameraUnavailable {
                            id: camera.id().to_owned(),
                            reason: "the camera stopped".into(),
                        }
                        .into()))
                        .await;
                    return;
                };
                last_sequence = frame.sequence;
                last_sent = Some(Instant::now());
                let encoded =
                    frames::encode(&state, camera.id(), frame, eyes.clone(), format).await;
                let item = encoded
                    .map(|frame| pb::StreamFramesResponse { frame: Some(frame) })
                    .map_err(Status::from);
                let failed = item.is_err();
                if sender.send(item).await.is_err() || failed {
                    return;
                }
                sent += 1;
                if max_frames > 0 && sent >= max_frames {
                    return;
                }
            }
        });
        Ok(Response::new(ReceiverStream::new(receiver)))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_calibration(
        &self,
        request: Request<pb::GetCalibrationRequest>,
    ) -> Result<Response<pb::GetCalibrationResponse>, Status> {
        Ok(Response::new(camera_ops::calibration(
            &self.state,
            &request.get_ref().camera_id,
        )?))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn set_pan_tilt(
        &self,
        request: Request<pb::SetPanTiltRequest>,
    ) -> Result<Response<pb::SetPanTiltResponse>, Status> {
        Ok(Response::new(
            camera_ops::set_pan_tilt(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_pan_tilt(
        &self,
        request: Request<pb::GetPanTiltRequest>,
    ) -> Result<Response<pb::GetPanTiltResponse>, Status> {
        Ok(Response::new(camera_ops::get_pan_tilt(
            &self.state,
            &request.get_ref().camera_id,
        )?))
    }
}
