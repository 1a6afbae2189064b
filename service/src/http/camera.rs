//! CameraService over HTTP (grpc/camera.rs's twin): the list, one camera, frames as PNG/JPEG
//! and the live view, calibration (Server-Sent Events) and the pan-tilt head.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::ImageFormat;
use serde::Deserialize;

use super::extract::{ProtoJson, Query};
use crate::cameras::Eye;
use crate::cameras::EyeSelection;
use crate::cameras::describe;
use crate::cameras::features;
use crate::cameras::frames::{self, FrameRequest};
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

pub async fn list(State(state): State<Arc<AppState>>) -> Json<pb::ListCamerasResponse> {
    Json(describe::list_cameras(&state))
}

pub async fn one(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::CameraInfo>, ServiceError> {
    Ok(Json(describe::camera_info(state.cameras.get(&id)?)))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub struct FrameQuery {
    #[serde(default)]
    eye: Eye,
    /// JPEG quality 1..100.
    #[serde(default)]
    quality: Option<u32>,
    #[serde(default)]
    after_sequence: u64,
}

pub async fn frame_png(
    state: State<Arc<AppState>>,
    id: Path<String>,
    query: Query<FrameQuery>,
) -> Result<Response, ServiceError> {
    frame(state, id, query, false).await
}

pub async fn frame_jpg(
    state: State<Arc<AppState>>,
    id: Path<String>,
    query: Query<FrameQuery>,
) -> Result<Response, ServiceError> {
    frame(state, id, query, true).await
}

/// One eye's newest frame as an image file; sequence and capture time in headers.
async fn frame(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    Query(query): Query<FrameQuery>,
    jpeg: bool,
) -> Result<Response, ServiceError> {
    let eye = query.eye;
    let format = if jpeg {
        convert::image_format(pb::ImageEncoding::Jpeg as i32, query.quality.unwrap_or(0))?
    } else if query.quality.is_some() {
        return Err(ServiceError::invalid(
            "quality",
            "applies to frame.jpg only",
        ));
    } else {
        ImageFormat::Png
    };
    let request = FrameRequest {
        camera_id: id,
        eyes: EyeSelection::One(eye),
        format,
        after_sequence: query.after_sequence,
    };
    let frame = frames::encoded_frame(&state, &request).await?;
    let sequence = frame.sequence.to_string();
    let capture_time = frame
        .capture_time
        .map(|time| format!("{}.{:09}", time.seconds, time.nanos))
        .unwrap_or_default();
    let image = frame
        .images
        .into_iter()
        .next()
        .and_then(|eye_image| eye_image.image)
        .ok_or_else(|| ServiceError::Internal("encoded frame has no image".into()))?;
    let content_type = if jpeg { "image/jpeg" } else { "image/png" };
    Ok((
        [
            (http::header::CONTENT_TYPE, content_type.to_owned()),
            (http::header::CACHE_CONTROL, "no-store".to_owned()),
            (http::HeaderName::from_static("x-rovis-sequence"), sequence),
            (
                http::HeaderName::from_static("x-rovis-capture-time"),
                capture_time,
            ),
        ],
        image.data,
    )
        .into_response())
}

pub async fn calibration(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::GetCalibrationResponse>, ServiceError> {
    let request = pb::GetCalibrationRequest { camera_id: id };
    Ok(Json(describe::get_calibration(&state, &request)?))
}

pub async fn get_pan_tilt(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::GetPanTiltResponse>, ServiceError> {
    let request = pb::GetPanTiltRequest { camera_id: id };
    Ok(Json(describe::get_pan_tilt(&state, &request)?))
}

/// Body: `{"panDeg": 10, "tiltDeg": 15}`.
pub async fn set_pan_tilt(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    ProtoJson(pose): ProtoJson<pb::PanTiltPose>,
) -> Result<Json<pb::SetPanTiltResponse>, ServiceError> {
    let request = pb::SetPanTiltRequest {
        camera_id: id,
        pose: Some(pose),
    };
    Ok(Json(describe::set_pan_tilt(&state, &request).await?))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StreamQuery {
    #[serde(default)]
    eye: Eye,
}

/// The part boundary of the live view's multipart stream.
const BOUNDARY: &str = "rovisframe";

/// The live view: `multipart/x-mixed-replace` JPEG frames (what a browser's `<img>` shows as
/// video), from the camera eye's shared encoder; a viewer that falls behind skips frames.
pub async fn stream_mjpg(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    Query(query): Query<StreamQuery>,
) -> Result<Response, ServiceError> {
    let camera = state.cameras.get(&id)?.clone();
    let eye = query.eye;
    frames::eyes_for(&camera, EyeSelection::One(eye))?;
    let viewer = crate::cameras::live_view::LiveViews::watch(&state, &camera, eye)?;
    let parts = futures::stream::unfold(viewer, |mut viewer| async move {
        loop {
            viewer.frames.changed().await.ok()?;
            let newest = viewer.frames.borrow_and_update().clone();
            if let Some(frame) = newest {
                let mut part = format!(
                    "--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\nX-Rovis-Sequence: {}\r\n\r\n",
                    frame.jpeg.len(),
                    frame.sequence
                )
                .into_bytes();
                part.extend_from_slice(&frame.jpeg);
                part.extend_from_slice(b"\r\n");
                return Some((
                    Ok::<_, std::convert::Infallible>(bytes::Bytes::from(part)),
                    viewer,
                ));
            }
        }
    });
    Ok((
        [
            (
                http::header::CONTENT_TYPE,
                format!("multipart/x-mixed-replace; boundary={BOUNDARY}"),
            ),
            (http::header::CACHE_CONTROL, "no-store".to_owned()),
        ],
        axum::body::Body::from_stream(parts),
    )
        .into_response())
}

/// Body: a CalibrateRequest in proto3 JSON (uploaded pairs, or `capturePairs` from `cameraId`);
/// answers Server-Sent Events, a `progress` per pair and one with the result.
pub async fn calibrate(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::CalibrateRequest>,
) -> Result<Response, ServiceError> {
    let progress = crate::cameras::calibration::calibrate(state, request).await?;
    Ok(super::events::stream("progress", progress))
}

/// Body: a CalibrateHandEyeRequest in proto3 JSON (`samples`, each `baseTFlange` and an
/// image); answers Server-Sent Events, a `progress` per sample and one with the result.
pub async fn calibrate_hand_eye(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::CalibrateHandEyeRequest>,
) -> Result<Response, ServiceError> {
    let progress = crate::cameras::hand_eye::calibrate_hand_eye(state, request).await?;
    Ok(super::events::stream("progress", progress))
}

/// Body: a CalibratePanTiltRequest in proto3 JSON (`samples`, each `pose` {panDeg, tiltDeg}
/// and an image); answers Server-Sent Events, a `progress` per sample and one with the result.
pub async fn calibrate_pan_tilt(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::CalibratePanTiltRequest>,
) -> Result<Response, ServiceError> {
    let progress = crate::cameras::head::calibrate_pan_tilt(state, request).await?;
    Ok(super::events::stream("progress", progress))
}

pub async fn discover_devices() -> Result<Json<pb::DiscoverDevicesResponse>, ServiceError> {
    Ok(Json(features::discover_devices().await?))
}

pub async fn list_features(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::ListFeaturesResponse>, ServiceError> {
    let request = pb::ListFeaturesRequest { camera_id: id };
    Ok(Json(features::list_features(&state, &request).await?))
}

pub async fn get_feature(
    State(state): State<Arc<AppState>>,
    Path((id, name)): Path<(String, String)>,
) -> Result<Json<pb::CameraFeature>, ServiceError> {
    let request = pb::GetFeatureRequest {
        camera_id: id,
        name,
    };
    Ok(Json(features::get_feature(&state, &request).await?))
}

/// Body: a FeatureValue, `{"float": 5000}`, `{"text": "BayerRG8"}`.
pub async fn set_feature(
    State(state): State<Arc<AppState>>,
    Path((id, name)): Path<(String, String)>,
    ProtoJson(value): ProtoJson<pb::FeatureValue>,
) -> Result<Json<pb::CameraFeature>, ServiceError> {
    let request = pb::SetFeatureRequest {
        camera_id: id,
        name,
        value: Some(value),
        execute: false,
    };
    Ok(Json(features::set_feature(&state, &request).await?))
}

pub async fn execute_feature(
    State(state): State<Arc<AppState>>,
    Path((id, name)): Path<(String, String)>,
) -> Result<Json<pb::CameraFeature>, ServiceError> {
    let request = pb::SetFeatureRequest {
        camera_id: id,
        name,
        value: None,
        execute: true,
    };
    Ok(Json(features::set_feature(&state, &request).await?))
}
