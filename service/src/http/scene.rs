//! The World Model's scene over HTTP: the scene, its changes as Server-Sent Events, and
//! forgetting objects.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use rovis_proto::rovis::v1 as pb;

use crate::error::ServiceError;
use crate::scene::requests;
use crate::state::AppState;

pub async fn scene(State(state): State<Arc<AppState>>) -> Json<pb::GetSceneResponse> {
    Json(requests::get_scene(&state).await)
}

/// The scene as a picture: a top and a side view of the primitives (SVG).
pub async fn picture(State(state): State<Arc<AppState>>) -> Response {
    let snapshot = state.scene.snapshot().await;
    let title = format!(
        "the scene in the base frame: {} object(s), revision {}",
        snapshot.objects.len(),
        snapshot.revision
    );
    let svg = rovis_vision::scene::scene_svg(&snapshot.objects, &title);
    ([(http::header::CONTENT_TYPE, "image/svg+xml")], svg).into_response()
}

/// WatchScene as Server-Sent Events: a `change` event per SceneChange (the first a snapshot).
pub async fn watch(State(state): State<Arc<AppState>>) -> Result<Response, ServiceError> {
    let changes = requests::watch_scene(state)?;
    Ok(super::events::stream("change", changes))
}

pub async fn forget(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::ForgetObjectResponse>, ServiceError> {
    let request = pb::ForgetObjectRequest { id };
    Ok(Json(requests::forget_object(&state, &request).await?))
}

pub async fn clear(
    State(state): State<Arc<AppState>>,
) -> Result<Json<pb::ClearSceneResponse>, ServiceError> {
    Ok(Json(requests::clear_scene(&state).await?))
}
