//! Camera operations shared by the gRPC and HTTP handlers, in protobuf terms, so both
//! protocols validate and answer identically.

use rovis_proto::rovis::v1 as pb;

use crate::cameras::CameraHandle;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

pub fn list_cameras(state: &AppState) -> pb::ListCamerasResponse {
    convert::camera_list(state.cameras.all().map(camera_info).collect())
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
    request: &pb::GetCalibrationRequest,
) -> Result<pb::GetCalibrationResponse, ServiceError> {
    let camera_id = request.camera_id.as_str();
    let camera = state.cameras.get(camera_id)?;
    let calibration = calibration_of(camera)?;
    let (intrinsics_yml, extrinsics_yml) =
        rovis_vision::stereo::calibration_files::to_opencv_yaml(&calibration)
            .map_err(|error| ServiceError::Internal(format!("writing the calibration: {error}")))?;
    Ok(convert::calibration_with_files(
        &calibration,
        intrinsics_yml,
        extrinsics_yml,
        camera.mount().as_ref(),
        camera
            .head()
            .map(|head| convert::head_result(&head, camera.description().pan_tilt, &[], true)),
    ))
}

pub fn get_pan_tilt(
    state: &AppState,
    request: &pb::GetPanTiltRequest,
) -> Result<pb::GetPanTiltResponse, ServiceError> {
    let camera_id = request.camera_id.as_str();
    let camera = state.cameras.get(camera_id)?;
    let pose = camera.pan_tilt()?;
    Ok(convert::pan_tilt_reading(
        pose,
        camera.description().pan_tilt,
    ))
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
    Ok(convert::pan_tilt_set(
        camera.pan_tilt()?,
        effective_from_sequence,
    ))
}
