//! Simulation controls shared by the gRPC and HTTP handlers.

use rovis_proto::rovis::v1 as pb;

use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// Validates and applies a new illumination to a synthetic camera.
pub async fn set_illumination(
    state: &AppState,
    request: &pb::SetIlluminationRequest,
) -> Result<pb::SetIlluminationResponse, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    let illumination = convert::illumination_from(request.illumination.as_ref())?;
    let effective_from_sequence = camera.set_illumination(illumination).await?;
    Ok(convert::illumination_set(
        illumination,
        effective_from_sequence,
    ))
}

/// The ground truth of a synthetic camera's scene at its current head pose.
pub async fn get_ground_truth(
    state: &AppState,
    request: &pb::GetGroundTruthRequest,
) -> Result<pb::GetGroundTruthResponse, ServiceError> {
    let camera_id = request.camera_id.as_str();
    let camera = state.cameras.get(camera_id)?;
    Ok(convert::ground_truth(&camera.scene_truth().await?))
}
