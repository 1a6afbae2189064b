//! The World Model's containers over HTTP: list, create (POST a CreateContainerRequest), get,
//! the model image as PNG, delete, and detection in a frame.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use rovis_proto::rovis::v1 as pb;

use super::extract::ProtoJson;
use crate::containers::{detect, manage};
use crate::error::ServiceError;
use crate::state::AppState;

pub async fn list(State(state): State<Arc<AppState>>) -> Json<pb::ListContainersResponse> {
    Json(manage::list_containers(&state))
}

/// Body: a CreateContainerRequest in proto3 JSON, e.g. `{"name": "shelf", "source": {"camera":
/// {"cameraId": "bumblebee"}}, "region": {...}, "markerWidthM": 0.3, "markerHeightM": 0.2,
/// "box": {"centerM": {...}, "sizeM": {...}}}`.
pub async fn create(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::CreateContainerRequest>,
) -> Result<Json<pb::CreateContainerResponse>, ServiceError> {
    Ok(Json(manage::create_container(&state, &request).await?))
}

/// The container without its model image (that is `model.png`).
pub async fn one(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Json<pb::Container>, ServiceError> {
    Ok(Json(crate::convert::container(
        &*state.containers.get(&name)?,
    )))
}

pub async fn model_png(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Response, ServiceError> {
    let answer = manage::get_container(&state, &pb::GetContainerRequest { name })?;
    let data = answer.model.map(|image| image.data).unwrap_or_default();
    Ok(([(http::header::CONTENT_TYPE, "image/png")], data).into_response())
}

pub async fn delete(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Json<pb::DeleteContainerResponse>, ServiceError> {
    Ok(Json(
        manage::delete_container(&state, &pb::DeleteContainerRequest { name }).await?,
    ))
}

/// Body: a CenterContainerRequest without `container` (the path names it), e.g.
/// `{"cameraId": "bumblebee"}`; answers Server-Sent Events, a `step` per frame looked at.
pub async fn center(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
    ProtoJson(mut request): ProtoJson<pb::CenterContainerRequest>,
) -> Result<Response, ServiceError> {
    super::extract::from_path("container", &mut request.container, name)?;
    let steps = crate::containers::centering::center_container(state, &request)?;
    Ok(super::events::stream("step", steps))
}

/// Body: a DetectContainerRequest without `container` (the path names it).
pub async fn detect(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
    ProtoJson(mut request): ProtoJson<pb::DetectContainerRequest>,
) -> Result<Json<pb::DetectContainerResponse>, ServiceError> {
    super::extract::from_path("container", &mut request.container, name)?;
    Ok(Json(detect::detect_container(&state, &request).await?))
}
