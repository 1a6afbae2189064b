//! Task documents: PutTask, GetTask, ListTasks, DeleteTask, each version checked against the
//! templates it names and the size of the image they were cut from.

use rovis_proto::rovis::v1 as pb;

use rovis_vision::inspect::Task;

use super::document;
use super::inspect::Prepared;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;
use crate::store::inspection::StoredTask;

/// Largest task document, bytes: what any request without images may be, so HTTP's route
/// limit refuses a larger body before it is read, and gRPC's PutTask the same document.
const MAX_DOCUMENT_BYTES: usize = crate::runtime::contract::SMALL_REQUEST_BYTES;

/// A stored document, parsed (it was valid when stored).
pub(super) fn parse_stored(stored: &StoredTask) -> Result<Task, ServiceError> {
    document::from_toml(&stored.document).map_err(|error| {
        ServiceError::Internal(format!(
            "stored task '{}' does not parse: {error}",
            stored.name
        ))
    })
}

/// A client's document in `format` (a TaskFormat), parsed; `fields` name the request's
/// document and format fields in refusals.
pub(super) fn parse_document(
    text: &str,
    format: i32,
    (document_field, format_field): (&str, &str),
) -> Result<Task, ServiceError> {
    if text.len() > MAX_DOCUMENT_BYTES {
        return Err(ServiceError::invalid(
            document_field,
            format!("is larger than {MAX_DOCUMENT_BYTES} bytes"),
        ));
    }
    match pb::TaskFormat::try_from(format) {
        Ok(pb::TaskFormat::Unspecified | pb::TaskFormat::Toml) => document::from_toml(text),
        Ok(pb::TaskFormat::Json) => document::from_json(text),
        Err(_) => Err(ServiceError::invalid(
            format_field,
            format!("{format} is not a TaskFormat"),
        )),
    }
}

/// A parsed document checked as every stored version is: its parameters and references
/// (`document::validated`), its regions within the frame its templates were cut from, and its
/// cost on that frame; every problem at once.
pub(super) fn checked(
    budget: &rovis_vision::inspect::cost::Budget,
    parsed: Task,
    templates: &super::Snapshot,
) -> Result<Task, ServiceError> {
    let task = document::validated(parsed, |name| templates.contains_key(name))?;
    let mut refused = regions_outside(&task, templates);
    // Costed on the frame its templates were cut from, so a task that no inspection could
    // afford is refused when it is written, not at every Inspect.
    if let Some((_, [width, height])) = reference_size(&task, templates) {
        refused.extend(over_budget(
            budget,
            &task,
            templates,
            opencv::core::Size::new(width, height),
        ));
    }
    if refused.is_empty() {
        Ok(task)
    } else {
        Err(ServiceError::InvalidArgument {
            violations: refused,
        })
    }
}

pub async fn put_task(
    state: &AppState,
    request: &pb::PutTaskRequest,
) -> Result<pb::PutTaskResponse, ServiceError> {
    put_task_named(state, request, None).await
}

/// PutTask where the caller's address names the task too (HTTP's `PUT /v1/tasks/{name}`):
/// a document named otherwise is refused.
pub async fn put_task_named(
    state: &AppState,
    request: &pb::PutTaskRequest,
    name: Option<&str>,
) -> Result<pb::PutTaskResponse, ServiceError> {
    let parsed = parse_document(&request.document, request.format, ("document", "format"))?;
    // Held from the template check to the store write, so a DeleteTemplate cannot remove a
    // template between this task's check and its storing.
    let _write = state.inspection.writes.lock().await;
    let templates = state.inspection.snapshot();
    if let Some(name) = name
        && parsed.name != name
    {
        return Err(ServiceError::invalid(
            "name",
            format!(
                "the document's name '{}' differs from the path's '{name}'",
                parsed.name
            ),
        ));
    }
    let task = checked(&state.config.inspection.budget(), parsed, &templates)?;
    let canonical = document::to_toml(&task)?;
    let pins = template_hashes(&task, &templates);
    let name = task.name.clone();
    let keep = state.inspection.task_versions_kept;
    let most = state.config.inspection.max_tasks;
    let actor = crate::runtime::gate::Caller::current().actor();
    // Under the write lock taken above, so two new tasks cannot pass the quota together.
    let (stored, changed) = state
        .inspection
        .db(move |connection| {
            if !crate::store::inspection::task_fits(connection, &name, most)? {
                return Ok(None);
            }
            crate::store::inspection::put_task(connection, &name, &canonical, &pins, keep, &actor)
                .map(Some)
        })
        .await?
        .ok_or(ServiceError::QuotaReached {
            what: "tasks",
            limit: most as usize,
            key: "inspection.max_tasks",
        })?;
    if changed {
        tracing::info!(task = %stored.name, version = stored.version, "inspection task stored");
    }
    Ok(convert::task_put(&stored, &task, changed))
}

/// The content (sha256) of each template `task` names, as `templates` holds it: what a
/// version stored now is pinned to.
pub(super) fn template_hashes(
    task: &Task,
    templates: &super::Snapshot,
) -> std::collections::BTreeMap<String, String> {
    task.steps
        .iter()
        .filter_map(|step| step.kind.template())
        .filter_map(|name| {
            templates
                .get(name)
                .map(|entry| (name.to_owned(), entry.sha256.clone()))
        })
        .collect()
}

/// Refuses to run a version with other template content than it was stored against: a
/// version must do what it did when it was checked (and, later, what its golden set proved).
pub(super) fn check_pins(
    stored: &StoredTask,
    templates: &super::Snapshot,
) -> Result<(), ServiceError> {
    for (template, pinned) in &stored.template_hashes {
        let now = templates.get(template).map(|entry| entry.sha256.clone());
        if now.as_ref() != Some(pinned) {
            return Err(ServiceError::TemplateChanged {
                task: stored.name.clone(),
                version: stored.version,
                template: template.clone(),
                pinned: pinned.clone(),
                now,
            });
        }
    }
    Ok(())
}

/// The size of the image the task's templates were cut from (the first template's), with its
/// name: the frame every place in the task is measured in.
fn reference_size(
    task: &rovis_vision::inspect::Task,
    templates: &super::Snapshot,
) -> Option<(String, [i32; 2])> {
    task.steps
        .iter()
        .filter_map(|step| step.kind.template())
        .find_map(|name| {
            templates
                .get(name)
                .map(|entry| (name.to_owned(), entry.source_size))
        })
}

/// The steps whose region reaches outside the reference image (checked at PutTask: such a
/// region could never be inspected).
fn regions_outside(
    task: &rovis_vision::inspect::Task,
    templates: &super::Snapshot,
) -> Vec<crate::error::FieldViolation> {
    let Some((template, [width, height])) = reference_size(task, templates) else {
        return Vec::new();
    };
    task.steps
        .iter()
        .enumerate()
        .filter_map(|(index, step)| {
            let region = step.kind.region()?;
            let outside = rovis_vision::segment::check_roi(region, width, height).is_err();
            outside.then(|| crate::error::FieldViolation {
                field: format!("steps[{index}].region"),
                description: format!(
                    "[{}, {}, {}, {}] reaches outside the {width}x{height} image template '{template}' was cut from",
                    region.x, region.y, region.width, region.height
                ),
            })
        })
        .collect()
}

/// What `task` would cost on a `frame`-sized image beyond the configured budget, or the
/// parameters beyond what their regions allow, as field violations.
pub(super) fn over_budget(
    budget: &rovis_vision::inspect::cost::Budget,
    task: &rovis_vision::inspect::Task,
    templates: &super::Snapshot,
    frame: opencv::core::Size,
) -> Vec<crate::error::FieldViolation> {
    task.over_budget(
        frame,
        |name| templates.get(name).map(|stored| stored.size()),
        budget,
    )
    .into_iter()
    .map(crate::error::FieldViolation::from)
    .collect()
}

/// Refuses an image (`field`) of another size than the task's templates were cut from: its
/// fixtures, regions and expected places are in that image's pixels.
pub(super) fn check_size(
    prepared: &Prepared,
    (image_width, image_height): (i32, i32),
    field: &str,
) -> Result<(), ServiceError> {
    let Some((template, [width, height])) = reference_size(&prepared.task, &prepared.templates)
    else {
        return Ok(());
    };
    if (image_width, image_height) == (width, height) {
        return Ok(());
    }
    Err(ServiceError::invalid(
        field,
        format!(
            "the image is {image_width}x{image_height}, but task '{}' works on {width}x{height} images (template '{template}' was cut from one): inspect images of that size",
            prepared.stored.name
        ),
    ))
}

pub(super) async fn stored_task(
    state: &AppState,
    name: &str,
    version: u32,
) -> Result<(StoredTask, Vec<u32>), ServiceError> {
    let key = name.to_owned();
    state
        .inspection
        .db(move |connection| crate::store::inspection::task(connection, &key, version))
        .await?
        .ok_or_else(|| ServiceError::UnknownTask {
            name: name.to_owned(),
            version,
        })
}

pub async fn get_task(
    state: &AppState,
    request: &pb::GetTaskRequest,
) -> Result<pb::GetTaskResponse, ServiceError> {
    let (stored, versions) = stored_task(state, &request.name, request.version).await?;
    let document = parse_stored(&stored)?;
    convert::task_with_document(stored, &document, versions, request.format())
}

/// The step kinds and their parameter tables, as PutTask checks documents against them.
pub fn list_step_kinds() -> pb::ListStepKindsResponse {
    convert::step_kinds(&rovis_vision::inspect::StepKind::described())
}

pub async fn list_tasks(state: &AppState) -> Result<pb::ListTasksResponse, ServiceError> {
    let tasks = state
        .inspection
        .db(|connection| crate::store::inspection::active_tasks(connection))
        .await?;
    let tasks = tasks
        .iter()
        .map(|stored| Ok(convert::task_info(stored, &parse_stored(stored)?)))
        .collect::<Result<_, ServiceError>>()?;
    Ok(convert::task_list(tasks))
}

/// ActivateTask with a draft document: only the gate's report on it (dry run), nothing stored
/// or activated.
async fn judge_draft(
    state: &AppState,
    request: &pb::ActivateTaskRequest,
) -> Result<pb::ActivateTaskResponse, ServiceError> {
    let beside = [
        ("dry_run", !request.dry_run),
        ("version", request.version != 0),
        ("force", request.force),
    ];
    if let Some((field, _)) = beside.iter().find(|(_, wrong)| *wrong) {
        return Err(ServiceError::invalid(
            *field,
            "a draft_document is only judged: send it with dry_run, no version and no force \
             (store it with PutTask to activate it)",
        ));
    }
    let draft =
        super::inspect::prepare_document(state, &request.draft_document, request.draft_format)
            .await?;
    if draft.task.name != request.name {
        return Err(ServiceError::invalid(
            "draft_document",
            format!(
                "the draft names task '{}' but the request is for '{}'",
                draft.task.name, request.name
            ),
        ));
    }
    let draft = std::sync::Arc::new(draft);
    let report = super::gate::judge_draft(state, &request.name, draft.clone()).await?;
    Ok(convert::task_activated(
        &draft.stored,
        &draft.task,
        report.active_version,
        report,
    ))
}

pub async fn activate_task(
    state: &AppState,
    request: &pb::ActivateTaskRequest,
) -> Result<pb::ActivateTaskResponse, ServiceError> {
    if !request.draft_document.is_empty() {
        return judge_draft(state, request).await;
    }
    if request.version == 0 {
        return Err(ServiceError::invalid(
            "version",
            "is required: a stored version of the task (GetTask lists them)",
        ));
    }
    let caller = crate::runtime::gate::Caller::current();
    if request.force {
        // The role table gives ActivateTask to engineers; past the gate is the admin's.
        caller.may("ActivateTask with force", crate::config::Role::Admin)?;
        if caller.reason.is_empty() {
            return Err(ServiceError::invalid(
                crate::runtime::gate::REASON_HEADER,
                "a forced activation needs a reason: say why the gate's refusal is overruled",
            ));
        }
    }
    let mut report = super::gate::judge(state, &request.name, request.version).await?;
    let (stored, _) = stored_task(state, &request.name, request.version).await?;
    if request.dry_run {
        let previous = stored.active_version;
        return Ok(convert::task_activated(
            &stored,
            &parse_stored(&stored)?,
            previous,
            report,
        ));
    }
    if !report.passed {
        if !request.force {
            return Err(ServiceError::GateRefused {
                task: request.name.clone(),
                version: request.version,
                summary: super::gate::summary(&report),
                problems: super::gate::problems(&report),
            });
        }
        report.forced = true;
    }
    let note = if report.forced {
        format!("forced past the gate: {}", super::gate::summary(&report))
    } else if report.images == 0 {
        "no golden set to judge by".to_owned()
    } else {
        format!("gate passed: {}", super::gate::summary(&report))
    };
    let (name, version) = (request.name.clone(), request.version);
    let actor = caller.actor();
    let (stored, previous) = state
        .inspection
        .db(move |connection| {
            crate::store::inspection::activate_task(connection, &name, version, &note, &actor)
        })
        .await?
        .ok_or_else(|| ServiceError::UnknownTask {
            name: request.name.clone(),
            version,
        })?;
    state
        .inspection
        .changes
        .activated(&stored.name, stored.version);
    tracing::info!(task = %stored.name, version, previous, forced = report.forced, "inspection task version activated");
    Ok(convert::task_activated(
        &stored,
        &parse_stored(&stored)?,
        previous,
        report,
    ))
}

pub async fn delete_task(
    state: &AppState,
    request: &pb::DeleteTaskRequest,
) -> Result<pb::DeleteTaskResponse, ServiceError> {
    let name = request.name.as_str();
    let key = name.to_owned();
    let actor = crate::runtime::gate::Caller::current().actor();
    let removed = state
        .inspection
        .db(move |connection| crate::store::inspection::remove_task(connection, &key, &actor))
        .await?
        .ok_or_else(|| ServiceError::UnknownTask {
            name: name.to_owned(),
            version: 0,
        })?;
    state.inspection.changes.deleted(name);
    state.inspection.results.task_deleted(name);
    state.metrics.forget_task(name);
    tracing::info!(task = %name, "inspection task deleted");
    Ok(convert::task_deleted(&removed, &parse_stored(&removed)?))
}
