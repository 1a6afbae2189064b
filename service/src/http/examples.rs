//! The classifier's reference examples over HTTP: list, teach (POST a TeachObjectClassRequest)
//! and forget.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use rovis_proto::rovis::v1 as pb;

use super::extract::ProtoJson;
use crate::error::ServiceError;
use crate::state::AppState;

pub async fn list(State(state): State<Arc<AppState>>) -> Json<pb::ListObjectExamplesResponse> {
    Json(crate::segmentation::teaching::list(&state))
}

/// Body: a TeachObjectClassRequest in proto3 JSON, e.g. `{"source": {"camera": {"cameraId":
/// "bumblebee"}}, "roi": {...}, "objectClass": "OBJECT_CLASS_GLASS", "note": "tumbler"}`.
pub async fn teach(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::TeachObjectClassRequest>,
) -> Result<Json<pb::TeachObjectClassResponse>, ServiceError> {
    Ok(Json(
        crate::segmentation::teaching::teach(&state, &request).await?,
    ))
}

pub async fn forget(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::ForgetObjectExampleResponse>, ServiceError> {
    let id = super::extract::path_id(&id, "an example")?;
    Ok(Json(
        crate::segmentation::teaching::forget(&state, &pb::ForgetObjectExampleRequest { id })
            .await?,
    ))
}
