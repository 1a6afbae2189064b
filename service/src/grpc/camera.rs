//! CameraService over gRPC.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::camera_service_server::CameraService;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status};
use tracing::instrument;

use super::client_deadline;
use crate::cameras::describe;
use crate::cameras::frames::{self, FrameRequest};
use crate::convert;
use crate::state::AppState;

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
        Ok(Response::new(describe::list(&self.state)))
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
        let min_interval = frames::min_interval(message.max_rate_hz)?;
        let max_frames = message.max_frames;
        // Capacity 1: a slow reader holds the producer back, which then sends the newest frame
        // rather than a queue of old ones.
        let (sender, receiver) = mpsc::channel(1);
        let state = self.state.clone();
        tokio::spawn(async move {
            let mut feed = frames::FrameFeed::new(&state, camera, min_interval);
            let mut sent = 0u32;
            while let Some(next) = feed.next(&sender).await {
                let item = match next {
                    Ok(frame) => {
                        frames::encode(&state, feed.camera().id(), frame, eyes.clone(), format)
                            .await
                            .map(|frame| pb::StreamFramesResponse { frame: Some(frame) })
                            .map_err(Status::from)
                    }
                    Err(error) => Err(error.into()),
                };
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

    type CalibrateStream = super::StatusStream<pb::CalibrateResponse>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn calibrate(
        &self,
        request: Request<pb::CalibrateRequest>,
    ) -> Result<Response<Self::CalibrateStream>, Status> {
        let receiver =
            crate::cameras::calibration::start(self.state.clone(), request.into_inner()).await?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_calibration(
        &self,
        request: Request<pb::GetCalibrationRequest>,
    ) -> Result<Response<pb::GetCalibrationResponse>, Status> {
        Ok(Response::new(describe::calibration(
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
            describe::set_pan_tilt(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_pan_tilt(
        &self,
        request: Request<pb::GetPanTiltRequest>,
    ) -> Result<Response<pb::GetPanTiltResponse>, Status> {
        Ok(Response::new(describe::get_pan_tilt(
            &self.state,
            &request.get_ref().camera_id,
        )?))
    }
}
