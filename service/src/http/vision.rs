//! VisionService over HTTP (grpc/vision.rs's twin): segmentation and its debug pictures, the
//! click ROI, reconstruction, tracking (Server-Sent Events), and the recogniser's examples.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use rovis_proto::rovis::v1 as pb;

use super::extract::{ProtoJson, Query};
use crate::cameras::Eye;
use crate::error::ServiceError;
use crate::state::AppState;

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
    eye: Eye,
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
        let eye = crate::convert::eye(self.eye);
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
    let frames = crate::segmentation::tracking::track_segmentation(state, &request)?;
    Ok(super::events::stream("frame", frames))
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

/// The recogniser's reference examples, built in and taught.
pub async fn list_examples(
    State(state): State<Arc<AppState>>,
) -> Json<pb::ListObjectExamplesResponse> {
    Json(crate::segmentation::teaching::list_object_examples(&state))
}

/// Body: a TeachObjectClassRequest in proto3 JSON, e.g. `{"source": {"camera": {"cameraId":
/// "bumblebee"}}, "roi": {...}, "objectClass": "OBJECT_CLASS_GLASS", "note": "tumbler"}`.
pub async fn teach(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::TeachObjectClassRequest>,
) -> Result<Json<pb::TeachObjectClassResponse>, ServiceError> {
    Ok(Json(
        crate::segmentation::teaching::teach_object_class(&state, &request).await?,
    ))
}

pub async fn forget_example(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::ForgetObjectExampleResponse>, ServiceError> {
    let id = super::extract::path_id(&id, "an example")?;
    Ok(Json(
        crate::segmentation::teaching::forget_object_example(
            &state,
            &pb::ForgetObjectExampleRequest { id },
        )
        .await?,
    ))
}
