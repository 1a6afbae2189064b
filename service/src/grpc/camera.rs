//! CameraService over gRPC.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::camera_service_server::CameraService;
use tonic::{Request, Response, Status};
use tracing::instrument;

use crate::cameras::describe;
use crate::cameras::features;
use crate::cameras::frames;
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
        Ok(Response::new(describe::list_cameras(&self.state)))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_frame(
        &self,
        request: Request<pb::GetFrameRequest>,
    ) -> Result<Response<pb::GetFrameResponse>, Status> {
        let response = frames::get_frame(&self.state, request.into_inner()).await?;
        Ok(Response::new(response))
    }

    type StreamFramesStream = super::StatusStream<pb::StreamFramesResponse>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn stream_frames(
        &self,
        request: Request<pb::StreamFramesRequest>,
    ) -> Result<Response<Self::StreamFramesStream>, Status> {
        let receiver = frames::stream_frames(self.state.clone(), request.into_inner())?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    type CalibrateStream = super::StatusStream<pb::CalibrateResponse>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn calibrate(
        &self,
        request: Request<pb::CalibrateRequest>,
    ) -> Result<Response<Self::CalibrateStream>, Status> {
        let receiver =
            crate::cameras::calibration::calibrate(self.state.clone(), request.into_inner())
                .await?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    type CalibrateHandEyeStream = super::StatusStream<pb::CalibrateHandEyeResponse>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn calibrate_hand_eye(
        &self,
        request: Request<pb::CalibrateHandEyeRequest>,
    ) -> Result<Response<Self::CalibrateHandEyeStream>, Status> {
        let receiver =
            crate::cameras::hand_eye::calibrate_hand_eye(self.state.clone(), request.into_inner())
                .await?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    type CalibratePanTiltStream = super::StatusStream<pb::CalibratePanTiltResponse>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn calibrate_pan_tilt(
        &self,
        request: Request<pb::CalibratePanTiltRequest>,
    ) -> Result<Response<Self::CalibratePanTiltStream>, Status> {
        let receiver =
            crate::cameras::head::calibrate_pan_tilt(self.state.clone(), request.into_inner())
                .await?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_calibration(
        &self,
        request: Request<pb::GetCalibrationRequest>,
    ) -> Result<Response<pb::GetCalibrationResponse>, Status> {
        Ok(Response::new(describe::get_calibration(
            &self.state,
            request.get_ref(),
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
            request.get_ref(),
        )?))
    }

    #[instrument(skip_all)]
    async fn discover_devices(
        &self,
        _request: Request<pb::DiscoverDevicesRequest>,
    ) -> Result<Response<pb::DiscoverDevicesResponse>, Status> {
        Ok(Response::new(features::discover_devices().await?))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn list_features(
        &self,
        request: Request<pb::ListFeaturesRequest>,
    ) -> Result<Response<pb::ListFeaturesResponse>, Status> {
        Ok(Response::new(
            features::list_features(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id, feature = %request.get_ref().name))]
    async fn get_feature(
        &self,
        request: Request<pb::GetFeatureRequest>,
    ) -> Result<Response<pb::CameraFeature>, Status> {
        Ok(Response::new(
            features::get_feature(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id, feature = %request.get_ref().name))]
    async fn set_feature(
        &self,
        request: Request<pb::SetFeatureRequest>,
    ) -> Result<Response<pb::CameraFeature>, Status> {
        Ok(Response::new(
            features::set_feature(&self.state, request.get_ref()).await?,
        ))
    }
}
