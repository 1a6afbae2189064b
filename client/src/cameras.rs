//! CameraService (and the gRPC health check): cameras, frames, calibration, pan-tilt heads.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::camera_service_client::CameraServiceClient;
use tonic::transport::Channel;

use crate::{ClientError, MAX_MESSAGE_BYTES, RovisClient};

impl RovisClient {
    fn cameras(&self) -> CameraServiceClient<Channel> {
        CameraServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    /// grpc.health.v1 status of the whole server ("" service).
    pub async fn health(
        &self,
    ) -> Result<tonic_health::pb::health_check_response::ServingStatus, ClientError> {
        let mut client = tonic_health::pb::health_client::HealthClient::new(self.channel.clone());
        let response = client
            .check(self.request(tonic_health::pb::HealthCheckRequest {
                service: String::new(),
            }))
            .await?;
        Ok(response.into_inner().status())
    }

    pub async fn list_cameras(&self) -> Result<pb::ListCamerasResponse, ClientError> {
        Ok(self
            .cameras()
            .list_cameras(self.request(pb::ListCamerasRequest {}))
            .await?
            .into_inner())
    }

    pub async fn get_frame(&self, request: pb::GetFrameRequest) -> Result<pb::Frame, ClientError> {
        let response = self
            .cameras()
            .get_frame(self.request(request))
            .await?
            .into_inner();
        response
            .frame
            .ok_or_else(|| ClientError::Local("the server sent no frame".into()))
    }

    /// Frames as the server sends them; the stream has no overall deadline.
    pub async fn stream_frames(
        &self,
        request: pb::StreamFramesRequest,
    ) -> Result<tonic::Streaming<pb::StreamFramesResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self.cameras().stream_frames(request).await?.into_inner())
    }

    /// Stereo calibration from chessboard pairs: a verdict per pair, then the result; no
    /// overall deadline (capturing takes as long as the pairs take).
    pub async fn calibrate(
        &self,
        request: pb::CalibrateRequest,
    ) -> Result<tonic::Streaming<pb::CalibrateResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self.cameras().calibrate(request).await?.into_inner())
    }

    /// The camera's calibration in protobuf terms and as OpenCV YAML files.
    pub async fn get_calibration(
        &self,
        camera_id: &str,
    ) -> Result<pb::GetCalibrationResponse, ClientError> {
        let response = self
            .cameras()
            .get_calibration(self.request(pb::GetCalibrationRequest {
                camera_id: camera_id.into(),
            }))
            .await?
            .into_inner();
        if response.calibration.is_none() {
            return Err(ClientError::Local("the server sent no calibration".into()));
        }
        Ok(response)
    }

    pub async fn get_pan_tilt(
        &self,
        camera_id: &str,
    ) -> Result<pb::GetPanTiltResponse, ClientError> {
        Ok(self
            .cameras()
            .get_pan_tilt(self.request(pb::GetPanTiltRequest {
                camera_id: camera_id.into(),
            }))
            .await?
            .into_inner())
    }

    pub async fn set_pan_tilt(
        &self,
        camera_id: &str,
        pan_deg: f64,
        tilt_deg: f64,
    ) -> Result<pb::SetPanTiltResponse, ClientError> {
        let request = pb::SetPanTiltRequest {
            camera_id: camera_id.into(),
            pose: Some(pb::PanTiltPose { pan_deg, tilt_deg }),
        };
        Ok(self
            .cameras()
            .set_pan_tilt(self.request(request))
            .await?
            .into_inner())
    }
}
