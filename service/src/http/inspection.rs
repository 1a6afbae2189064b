//! Inspection over HTTP: templates (list, create, one, its PNG, delete), tasks (list, put a
//! document, get, activate a version, delete), inspections, triggers and each task's kept results.

use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use axum::response::{IntoResponse, Response};
use rovis_proto::rovis::v1 as pb;
use serde::Deserialize;

use super::extract::{LimitedBody, ProtoJson, Query, from_path, parse_json};
use crate::cameras::Eye;
use crate::error::ServiceError;
use crate::inspection;
use crate::state::AppState;

pub async fn list_templates(State(state): State<Arc<AppState>>) -> Json<pb::ListTemplatesResponse> {
    Json(inspection::list_templates(&state))
}

/// Body: a CreateTemplateRequest, e.g. `{"name": "ring", "source": {"camera": {"cameraId":
/// "workcell"}}, "rect": {"x": 1104, "y": 994, "width": 800, "height": 600}}`.
pub async fn create_template(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::CreateTemplateRequest>,
) -> Result<Json<pb::CreateTemplateResponse>, ServiceError> {
    Ok(Json(inspection::create_template(&state, &request).await?))
}

pub async fn template(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Json<pb::InspectionTemplate>, ServiceError> {
    let mut answer = inspection::get_template(&state, &pb::GetTemplateRequest { name })?;
    Ok(Json(answer.template.take().unwrap_or_default()))
}

pub async fn template_png(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Response, ServiceError> {
    let answer = inspection::get_template(&state, &pb::GetTemplateRequest { name })?;
    let data = answer.image.map(|image| image.data).unwrap_or_default();
    Ok(([(http::header::CONTENT_TYPE, "image/png")], data).into_response())
}

pub async fn delete_template(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Json<pb::DeleteTemplateResponse>, ServiceError> {
    Ok(Json(
        inspection::delete_template(&state, &pb::DeleteTemplateRequest { name }).await?,
    ))
}

pub async fn list_step_kinds() -> Json<pb::ListStepKindsResponse> {
    Json(inspection::list_step_kinds())
}

pub async fn list_tasks(
    State(state): State<Arc<AppState>>,
) -> Result<Json<pb::ListTasksResponse>, ServiceError> {
    Ok(Json(inspection::list_tasks(&state).await?))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskQuery {
    #[serde(default)]
    version: u32,
    /// `json` for the document as JSON (an editor's form); TOML as stored otherwise.
    #[serde(default)]
    format: DocumentForm,
}

#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
enum DocumentForm {
    #[default]
    Toml,
    Json,
}

pub async fn task(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
    Query(query): Query<TaskQuery>,
) -> Result<Json<pb::GetTaskResponse>, ServiceError> {
    let format = match query.format {
        DocumentForm::Toml => pb::TaskFormat::Toml,
        DocumentForm::Json => pb::TaskFormat::Json,
    };
    let request = pb::GetTaskRequest {
        name,
        version: query.version,
        format: format.into(),
    };
    Ok(Json(inspection::get_task(&state, &request).await?))
}

/// Body: the task document itself, TOML (`content-type: application/toml` or text) or JSON
/// (`application/json`); its `name` must be the path's.
pub async fn put_task(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
    headers: http::HeaderMap,
    LimitedBody(body): LimitedBody,
) -> Result<Json<pb::PutTaskResponse>, ServiceError> {
    let body = String::from_utf8(body.to_vec())
        .map_err(|_| ServiceError::invalid("body", "a task document must be UTF-8 text"))?;
    let json = headers
        .get(http::header::CONTENT_TYPE)
        .and_then(|value| value.to_str().ok())
        .is_some_and(|value| value.starts_with("application/json"));
    let request = pb::PutTaskRequest {
        document: body,
        format: if json {
            pb::TaskFormat::Json
        } else {
            pb::TaskFormat::Toml
        } as i32,
    };
    Ok(Json(
        inspection::put_task_named(&state, &request, Some(&name)).await?,
    ))
}

/// Body: an ActivateTaskRequest without `name` (the path names it), e.g. `{"version": 3}`.
pub async fn activate_task(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
    ProtoJson(mut request): ProtoJson<pb::ActivateTaskRequest>,
) -> Result<Json<pb::ActivateTaskResponse>, ServiceError> {
    from_path("name", &mut request.name, name)?;
    Ok(Json(inspection::activate_task(&state, &request).await?))
}

/// Body: a PutGoldenImageRequest without `task` and `name` (the path names them): an image,
/// or an archived result's frame (`archivedResult`).
pub async fn put_golden_image(
    State(state): State<Arc<AppState>>,
    Path((task, name)): Path<(String, String)>,
    ProtoJson(mut request): ProtoJson<pb::PutGoldenImageRequest>,
) -> Result<Json<pb::PutGoldenImageResponse>, ServiceError> {
    from_path("task", &mut request.task, task)?;
    from_path("name", &mut request.name, name)?;
    Ok(Json(inspection::put_golden_image(&state, &request).await?))
}

pub async fn golden_images(
    State(state): State<Arc<AppState>>,
    Path(task): Path<String>,
) -> Result<Json<pb::ListGoldenImagesResponse>, ServiceError> {
    let request = pb::ListGoldenImagesRequest { task };
    Ok(Json(
        inspection::list_golden_images(&state, &request).await?,
    ))
}

pub async fn delete_golden_image(
    State(state): State<Arc<AppState>>,
    Path((task, name)): Path<(String, String)>,
) -> Result<Json<pb::DeleteGoldenImageResponse>, ServiceError> {
    let request = pb::DeleteGoldenImageRequest { task, name };
    Ok(Json(
        inspection::delete_golden_image(&state, &request).await?,
    ))
}

pub async fn delete_task(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Json<pb::DeleteTaskResponse>, ServiceError> {
    Ok(Json(
        inspection::delete_task(&state, &pb::DeleteTaskRequest { name }).await?,
    ))
}

/// Body: an InspectRequest without `task` (the path names it).
pub async fn inspect(
    State(state): State<Arc<AppState>>,
    Path(task): Path<String>,
    ProtoJson(mut request): ProtoJson<pb::InspectRequest>,
) -> Result<Json<pb::InspectResponse>, ServiceError> {
    from_path("task", &mut request.task, task)?;
    Ok(Json(inspection::inspect(&state, &request).await?))
}

/// Body: an InspectRequest with `draftDocument` (no task: the draft names itself).
pub async fn inspect_draft(
    State(state): State<Arc<AppState>>,
    ProtoJson(request): ProtoJson<pb::InspectRequest>,
) -> Result<Json<pb::InspectResponse>, ServiceError> {
    if request.draft_document.is_empty() {
        return Err(ServiceError::invalid(
            "draft_document",
            "is required here: the task document to try (POST /v1/inspect/{task} runs a stored task)",
        ));
    }
    Ok(Json(inspection::inspect(&state, &request).await?))
}

/// Body (optional): `{"label": "serial 4711"}`.
pub async fn trigger(
    State(state): State<Arc<AppState>>,
    Path(camera_id): Path<String>,
    headers: http::HeaderMap,
    LimitedBody(body): LimitedBody,
) -> Result<Json<pb::TriggerResponse>, ServiceError> {
    let mut request: pb::TriggerRequest = if body.is_empty() {
        pb::TriggerRequest::default()
    } else {
        super::origin::require_json(&headers)?;
        parse_json(&body)?
    };
    from_path("camera_id", &mut request.camera_id, camera_id)?;
    Ok(Json(inspection::trigger(&state, &request).await?))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultsQuery {
    #[serde(default)]
    limit: u32,
    #[serde(default)]
    failed_only: bool,
    #[serde(default)]
    before_id: u64,
}

pub async fn results(
    State(state): State<Arc<AppState>>,
    Path(task): Path<String>,
    Query(query): Query<ResultsQuery>,
) -> Result<Json<pb::ListInspectionResultsResponse>, ServiceError> {
    let request = pb::ListInspectionResultsRequest {
        task,
        limit: query.limit,
        failed_only: query.failed_only,
        before_id: query.before_id,
    };
    Ok(Json(
        inspection::list_inspection_results(&state, &request).await?,
    ))
}

pub async fn result(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Json<pb::InspectionRecord>, ServiceError> {
    let id = super::extract::path_id(&id, "a result")?;
    let answer =
        inspection::get_inspection_result(&state, &pb::GetInspectionResultRequest { id }).await?;
    Ok(Json(answer.record.unwrap_or_default()))
}

pub async fn result_thumbnail(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Response, ServiceError> {
    let id = super::extract::path_id(&id, "a result")?;
    let answer =
        inspection::get_inspection_result(&state, &pb::GetInspectionResultRequest { id }).await?;
    let data = answer.thumbnail.map(|image| image.data).unwrap_or_default();
    Ok(([(http::header::CONTENT_TYPE, "image/jpeg")], data).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArchiveQuery {
    #[serde(default)]
    task: String,
    #[serde(default)]
    limit: u32,
    #[serde(default)]
    failed_only: bool,
    #[serde(default)]
    before_id: u64,
}

pub async fn archived_results(
    State(state): State<Arc<AppState>>,
    Query(query): Query<ArchiveQuery>,
) -> Result<Json<pb::ListArchivedResultsResponse>, ServiceError> {
    let request = pb::ListArchivedResultsRequest {
        task: query.task,
        limit: query.limit,
        failed_only: query.failed_only,
        before_id: query.before_id,
    };
    Ok(Json(
        inspection::list_archived_results(&state, &request).await?,
    ))
}

pub async fn archived_frame(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> Result<Response, ServiceError> {
    let id = super::extract::path_id(&id, "an archived result")?;
    let png = inspection::archived_frame_png(&state, id).await?;
    Ok(([(http::header::CONTENT_TYPE, "image/png")], png).into_response())
}

/// Body: a ReplayInspectionRequest without `result_id` (the path names it).
pub async fn replay(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    ProtoJson(mut request): ProtoJson<pb::ReplayInspectionRequest>,
) -> Result<Json<pb::ReplayInspectionResponse>, ServiceError> {
    let id = super::extract::path_id(&id, "an archived result")?;
    if request.result_id != 0 && request.result_id != id {
        return Err(ServiceError::invalid(
            "result_id",
            format!(
                "{} differs from the path's {id}; leave it out",
                request.result_id
            ),
        ));
    }
    request.result_id = id;
    Ok(Json(inspection::replay_inspection(&state, &request).await?))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeleteArchiveQuery {
    #[serde(default)]
    task: String,
    #[serde(default)]
    up_to_id: u64,
}

pub async fn delete_archived(
    State(state): State<Arc<AppState>>,
    Query(query): Query<DeleteArchiveQuery>,
) -> Result<Json<pb::DeleteArchivedResultsResponse>, ServiceError> {
    let request = pb::DeleteArchivedResultsRequest {
        task: query.task,
        up_to_id: query.up_to_id,
    };
    Ok(Json(
        inspection::delete_archived_results(&state, &request).await?,
    ))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonitorQuery {
    camera: String,
    #[serde(default)]
    eye: Eye,
    #[serde(default)]
    max_rate_hz: f64,
    #[serde(default)]
    max_results: u32,
    #[serde(default)]
    on_trigger: bool,
}

/// MonitorInspections as Server-Sent Events (what a web page's `EventSource` reads): an
/// `result` event per inspection (an InspectResponse as proto3 JSON), an `error` event (the
/// error body) when the stream ends on a failure. Refusals come before the stream, as errors.
pub async fn monitor(
    State(state): State<Arc<AppState>>,
    Path(task): Path<String>,
    Query(query): Query<MonitorQuery>,
) -> Result<Response, ServiceError> {
    let eye = crate::convert::eye(query.eye);
    let request = pb::MonitorInspectionsRequest {
        task,
        version: 0,
        camera: Some(pb::CameraRef {
            camera_id: query.camera,
            eye: eye as i32,
        }),
        max_rate_hz: query.max_rate_hz,
        max_results: query.max_results,
        overrides: Vec::new(),
        on_trigger: query.on_trigger,
    };
    let results = inspection::monitor(state.clone(), &request).await?;
    Ok(super::events::stream("result", results))
}
