//! Health, readiness, metrics and the synthetic-camera debug routes.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use http::StatusCode;
use rovis_proto::rovis::v1 as pb;
use serde::Serialize;

use super::extract::{EyeParameter, ProtoJson, Query};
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
        crate::segmentation::segment::segment_and_recognize(&state, &request).await?,
    ))
}

/// Query of the debug segmentation pictures: `camera`, `eye`, `roi=x,y,w,h`, `width`.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentQuery {
    camera: String,
    #[serde(default)]
    eye: EyeParameter,
    roi: String,
    #[serde(default)]
    width: u32,
}

impl SegmentQuery {
    fn request(
        &self,
        return_overlay: bool,
    ) -> Result<pb::SegmentAndRecognizeRequest, ServiceError> {
        let numbers: Vec<u32> = self
            .roi
            .split(',')
            .map(|part| part.trim().parse())
            .collect::<Result<_, _>>()
            .map_err(|_| ServiceError::invalid("roi", "expected x,y,w,h"))?;
        let [x, y, width, height] = numbers[..] else {
            return Err(ServiceError::invalid("roi", "expected x,y,w,h"));
        };
        let eye = self.eye.proto();
        Ok(pb::SegmentAndRecognizeRequest {
            source: Some(pb::FrameSource {
                source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                    camera_id: self.camera.clone(),
                    eye: eye as i32,
                })),
            }),
            roi: Some(pb::Rect {
                x,
                y,
                width,
                height,
            }),
            width: self.width,
            return_overlay,
            ..Default::default()
        })
    }
}

/// I(i) with its minima, as the paper's Fig. 5.
pub async fn segment_svg(
    State(state): State<Arc<AppState>>,
    Query(query): Query<SegmentQuery>,
) -> Result<Response, ServiceError> {
    let svg =
        crate::segmentation::segment::uncertainty_plot(&state, &query.request(false)?).await?;
    Ok(([(http::header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

/// The ROI with boxes, classes and feature points drawn on it.
pub async fn segment_png(
    State(state): State<Arc<AppState>>,
    Query(query): Query<SegmentQuery>,
) -> Result<Response, ServiceError> {
    let response =
        crate::segmentation::segment::segment_and_recognize(&state, &query.request(true)?).await?;
    let overlay = response
        .overlay
        .ok_or_else(|| ServiceError::Internal("no overlay drawn".into()))?;
    Ok(([(http::header::CONTENT_TYPE, "image/png")], overlay.data).into_response())
}

/// Body: a ReconstructRequest in proto3 JSON, e.g.
/// `{"cameraId": "bumblebee", "roi": {"x": 345, "y": 86, "width": 309, "height": 539}}`.
pub async fn reconstruct(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::ReconstructRequest>,
) -> Result<Json<pb::ReconstructResponse>, ServiceError> {
    Ok(Json(
        crate::stereo::reconstruct::reconstruct(&state, &request).await?,
    ))
}

/// Body: a TrackSegmentationRequest in proto3 JSON, e.g. `{"camera": {"cameraId": "bumblebee"},
/// "roi": {...}, "maxRateHz": 5}`; answers Server-Sent Events, a `frame` per processed frame.
pub async fn track(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::TrackSegmentationRequest>,
) -> Result<Response, ServiceError> {
    let frames = crate::segmentation::tracking::start(state, &request)?;
    Ok(super::events::stream("frame", frames))
}

/// Body: a CalibrateRequest in proto3 JSON (uploaded pairs, or `capturePairs` from `cameraId`);
/// answers Server-Sent Events, a `progress` per pair and one with the result.
pub async fn calibrate(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::CalibrateRequest>,
) -> Result<Response, ServiceError> {
    let progress = crate::cameras::calibration::start(state, request).await?;
    Ok(super::events::stream("progress", progress))
}

/// Body: a DefineRoiRequest in proto3 JSON, e.g.
/// `{"source": {"camera": {"cameraId": "bumblebee"}}, "click": {"x": 405, "y": 260}}`.
pub async fn define_roi(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::DefineRoiRequest>,
) -> Result<Json<pb::DefineRoiResponse>, ServiceError> {
    Ok(Json(
        crate::segmentation::roi::define_roi(&state, &request).await?,
    ))
}
