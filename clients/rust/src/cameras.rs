//! CameraService (and the gRPC health check): cameras, frames, calibration, pan-tilt heads.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::camera_service_client::CameraServiceClient;

use crate::{ClientError, RovisClient};

rpcs! {
    cameras: CameraServiceClient;

    unary list_cameras() -> pb::ListCamerasResponse = pb::ListCamerasRequest {};
    /// Frames as the server sends them.
    stream stream_frames(request: pb::StreamFramesRequest) -> pb::StreamFramesResponse;
    /// Stereo calibration from chessboard pairs: a verdict per pair, then the result
    /// (capturing takes as long as the pairs take).
    stream calibrate(request: pb::CalibrateRequest) -> pb::CalibrateResponse;
    /// Hand-eye calibration from uploaded views and robot poses: a verdict per sample, then
    /// the mount with its covariance.
    stream calibrate_hand_eye(request: pb::CalibrateHandEyeRequest) -> pb::CalibrateHandEyeResponse;
    /// The pan-tilt head's chain from uploaded views at head poses: a verdict per sample, then
    /// the two axes with their covariance.
    stream calibrate_pan_tilt(request: pb::CalibratePanTiltRequest) -> pb::CalibratePanTiltResponse;
    unary get_pan_tilt(camera_id: &str) -> pb::GetPanTiltResponse
        = pb::GetPanTiltRequest { camera_id: camera_id.into() };
    unary set_pan_tilt(camera_id: &str, pan_deg: f64, tilt_deg: f64) -> pb::SetPanTiltResponse
        = pb::SetPanTiltRequest {
            camera_id: camera_id.into(),
            pose: Some(pb::PanTiltPose { pan_deg, tilt_deg }),
        };
    /// The GenICam devices the server's host sees (about a second).
    unary discover_devices() -> pb::DiscoverDevicesResponse = pb::DiscoverDevicesRequest {};
    unary list_features(camera_id: &str) -> pb::ListFeaturesResponse
        = pb::ListFeaturesRequest { camera_id: camera_id.into() };
    unary get_feature(camera_id: &str, name: &str) -> pb::CameraFeature
        = pb::GetFeatureRequest { camera_id: camera_id.into(), name: name.into() };
    /// Writes a feature (checked by the server against the device's declaration).
    unary set_feature(camera_id: &str, name: &str, value: pb::feature_value::Value) -> pb::CameraFeature
        = pb::SetFeatureRequest {
            camera_id: camera_id.into(),
            name: name.into(),
            value: Some(pb::FeatureValue { value: Some(value) }),
            execute: false,
        };
}

/// The calls whose answer is checked or unwrapped: a missing field is the client's error
/// rather than a default the caller would take for the server's.
impl RovisClient {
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

    /// Executes a command feature (TriggerSoftware): SetFeature with `execute`.
    pub async fn execute_feature(
        &self,
        camera_id: &str,
        name: &str,
    ) -> Result<pb::CameraFeature, ClientError> {
        let request = pb::SetFeatureRequest {
            camera_id: camera_id.into(),
            name: name.into(),
            value: None,
            execute: true,
        };
        Ok(self
            .cameras()
            .set_feature(self.request(request))
            .await?
            .into_inner())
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
}
