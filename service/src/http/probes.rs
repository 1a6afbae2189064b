//! The server's own routes, beside the proto services: liveness, readiness (every camera has
//! delivered a frame) and the Prometheus metrics.

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::response::{IntoResponse, Response};
use http::StatusCode;
use serde::Serialize;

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
}

#[derive(Debug, Serialize)]
struct Readiness {
    ready: bool,
    cameras: Vec<CameraReadiness>,
    /// Present when `[mqtt]` is on: whether the broker is connected, and why not.
    #[serde(skip_serializing_if = "Option::is_none")]
    mqtt: Option<crate::mqtt::MqttStatus>,
}

/// Readiness: 200 once every configured camera has delivered a frame, 503 before. An open
/// route (no token), so it says each camera's state and nothing else: errors quote sources and
/// paths, and are in ListCameras behind the token.
pub async fn readyz(State(state): State<Arc<AppState>>) -> Response {
    let cameras: Vec<CameraReadiness> = state
        .cameras
        .all()
        .map(|camera| {
            let health = camera.health();
            CameraReadiness {
                id: camera.id().to_owned(),
                state: health.state.name().to_owned(),
                frames_captured: health.frames_captured,
            }
        })
        .collect();
    let ready = state.cameras.all_delivered();
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    // The broker is reported, not required: inspection answers without it, and results wait
    // (bounded) for it to come back.
    let mqtt = state.mqtt.as_ref().map(|mqtt| mqtt.status());
    (
        status,
        Json(Readiness {
            ready,
            cameras,
            mqtt,
        }),
    )
        .into_response()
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
