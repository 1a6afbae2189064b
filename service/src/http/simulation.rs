//! SimulationService over HTTP (grpc/simulation.rs's twin): a synthetic camera's ground truth
//! and its light.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use rovis_proto::rovis::v1 as pb;

use super::extract::ProtoJson;
use crate::error::ServiceError;
use crate::state::AppState;

pub async fn ground_truth(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::GetGroundTruthResponse>, ServiceError> {
    let request = pb::GetGroundTruthRequest { camera_id: id };
    Ok(Json(
        crate::simulation::get_ground_truth(&state, &request).await?,
    ))
}

/// Body: `{"illuminanceLux": 15, "colorTemperatureK": 2800}`.
pub async fn set_illumination(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    ProtoJson(illumination): ProtoJson<pb::Illumination>,
) -> Result<Json<pb::SetIlluminationResponse>, ServiceError> {
    let request = pb::SetIlluminationRequest {
        camera_id: id,
        illumination: Some(illumination),
    };
    Ok(Json(
        crate::simulation::set_illumination(&state, &request).await?,
    ))
}
