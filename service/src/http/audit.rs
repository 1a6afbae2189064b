//! The audit trail over HTTP: its records page by page, and its verification.

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use rovis_proto::rovis::v1 as pb;
use serde::Deserialize;

use super::extract::Query;
use crate::error::ServiceError;
use crate::state::AppState;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordsQuery {
    #[serde(default)]
    after_id: u64,
    #[serde(default)]
    limit: u32,
}

pub async fn records(
    State(state): State<Arc<AppState>>,
    Query(query): Query<RecordsQuery>,
) -> Result<Json<pb::ListAuditRecordsResponse>, ServiceError> {
    let request = pb::ListAuditRecordsRequest {
        after_id: query.after_id,
        limit: query.limit,
    };
    Ok(Json(
        crate::audit::list_audit_records(&state, &request).await?,
    ))
}

pub async fn verify(
    State(state): State<Arc<AppState>>,
) -> Result<Json<pb::VerifyAuditResponse>, ServiceError> {
    Ok(Json(crate::audit::verify_audit(&state).await?))
}
