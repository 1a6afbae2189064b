//! Camera operations shared by the gRPC and HTTP handlers, in protobuf terms, so both
//! protocols validate and answer identically.

use rovis_proto::rovis::v1 as pb;

use crate::cameras::CameraHandle;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

pub fn list_cameras(state: &AppState) -> pb::ListCamerasResponse {
    pb::ListCamerasResponse {
        cameras: state.cameras.all().map(camera_info).collect(),
    }
}

/// One camera as ListCameras describes it.
pub fn camera_info(camera: &CameraHandle) -> pb::CameraInfo {
    convert::camera_info(
        camera.id(),
        camera.frame_rate_hz(),
        camera.description(),
        &camera.health(),
    )
}

/// A camera's calibration, or FAILED_PRECONDITION naming the camera.
pub fn calibration_of(
    camera: &CameraHandle,
) -> Result<rovis_vision::stereo::camera_model::CameraCalibration, ServiceError> {
    camera
        .description()
        .calibration
        .ok_or_else(|| ServiceError::NoCalibration {
            id: camera.id().to_owned(),
        })
}

pub fn get_calibration(
    state: &AppState,
    camera_id: &str,
) -> Result<pb::GetCalibrationResponse, ServiceError> {
    let calibration = calibration_of(state.cameras.get(camera_id)?)?;
    let (intrinsics_yml, extrinsics_yml) =
        rovis_vision::stereo::calibration_files::to_opencv_yaml(&calibration)
            .map_err(|error| ServiceError::Internal(format!("writing the calibration: {error}")))?;
    Ok(pb::GetCalibrationResponse {
        calibration: Some(convert::calibration(&calibration)),
        intrinsics_yml,
        extrinsics_yml: extrinsics_yml.unwrap_or_default(),
    })
}

pub fn get_pan_tilt(
    state: &AppState,
    camera_id: &str,
) -> Result<pb::GetPanTiltResponse, ServiceError> {
    let camera = state.cameras.get(camera_id)?;
    let pose = camera.pan_tilt()?;
    Ok(pb::GetPanTiltResponse {
        pose: Some(convert::pan_tilt(pose)),
        limits: camera.description().pan_tilt.map(convert::pan_tilt_limits),
    })
}

/// Turns a camera's head. A camera without a head is refused before the pose is looked at.
pub async fn set_pan_tilt(
    state: &AppState,
    request: &pb::SetPanTiltRequest,
) -> Result<pb::SetPanTiltResponse, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    camera.pan_tilt()?;
    let pose = convert::pan_tilt_from(request.pose.as_ref())?;
    let effective_from_sequence = camera.set_pan_tilt(pose).await?;
    Ok(pb::SetPanTiltResponse {
        pose: Some(convert::pan_tilt(camera.pan_tilt()?)),
        effective_from_sequence,
    })
}
