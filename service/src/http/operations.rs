//! Health, readiness, metrics and the synthetic-camera debug routes.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use http::StatusCode;
use rovis_proto::rovis::v1 as pb;
use serde::Serialize;

use super::extract::ProtoJson;
use crate::camera::CameraState;
use crate::error::ServiceError;
use crate::state::AppState;

/// Liveness: the process answers.
pub async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

#[derive(Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct CameraReadiness {
    id: String,
    state: String,
    frames_captured: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    last_error: Option<String>,
}

#[derive(Debug, Serialize)]
struct Readiness {
    ready: bool,
    cameras: Vec<CameraReadiness>,
}

/// Readiness: 200 once every configured camera has delivered a frame, 503 before.
pub async fn readyz(State(state): State<Arc<AppState>>) -> Response {
    let cameras: Vec<CameraReadiness> = state
        .cameras
        .all()
        .map(|camera| {
            let health = camera.health();
            CameraReadiness {
                id: camera.id().to_owned(),
                state: match health.state {
                    CameraState::Starting => "starting",
                    CameraState::Streaming => "streaming",
                    CameraState::Reconnecting => "reconnecting",
                    CameraState::Stopped => "stopped",
                }
                .to_owned(),
                frames_captured: health.frames_captured,
                last_error: health.last_error,
            }
        })
        .collect();
    let ready = state.cameras.all_delivered();
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (status, Json(Readiness { ready, cameras })).into_response()
}

/// Prometheus text exposition.
pub async fn metrics(State(state): State<Arc<AppState>>) -> Result<Response, ServiceError> {
    let text = state
        .metrics
        .render()
        .map_err(|error| ServiceError::Internal(format!("metrics: {error}")))?;
    Ok((
        [(
            http::header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        text,
    )
        .into_response())
}

pub async fn ground_truth(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::GetGroundTruthResponse>, ServiceError> {
    Ok(Json(crate::simulation::ground_truth(&state, &id).await?))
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

/// Body: a SegmentAndRecognizeRequest in proto3 JSON, e.g.
/// `{"source": {"camera": {"cameraId": "bumblebee"}}, "roi": {"x": 360, "y": 100, "width": 100, "height": 260}}`.
pub async fn segment(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::SegmentAndRecognizeRequest>,
) -> Result<Json<pb::SegmentAndRecognizeResponse>, ServiceError> {
    Ok(Json(
        crate::segmentation::segment_and_recognize(&state, &request).await?,
    ))
}
