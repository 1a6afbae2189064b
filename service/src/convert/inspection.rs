//! Conversions of inspection.proto's messages: templates and tasks as stored.

use prost::Message;
use rovis_proto::rovis::v1 as pb;

use rovis_vision::encoding::ImageFormat;
use rovis_vision::inspect::{KindDescription, Limit, Param, ParamType, StepResult, Task};

use super::common::*;
use crate::error::ServiceError;
use crate::store::golden::GoldenImage;
use crate::store::inspection::{StoredResult, StoredTask, StoredTemplate};

/// A stored template as the contract describes it (without its image).
pub fn template_message(stored: &StoredTemplate) -> pb::InspectionTemplate {
    let [x, y, width, height] = stored.rect;
    pb::InspectionTemplate {
        name: stored.name.clone(),
        description: stored.description.clone(),
        rect: Some(rect(opencv::core::Rect::new(x, y, width, height))),
        source_width: stored.source_size[0] as u32,
        source_height: stored.source_size[1] as u32,
        created_at_ms: stored.created_at_ms,
        sha256: stored.sha256.clone(),
    }
}

pub fn template_created(stored: &StoredTemplate) -> pb::CreateTemplateResponse {
    pb::CreateTemplateResponse {
        template: Some(template_message(stored)),
    }
}

pub fn template_list<'a>(
    templates: impl Iterator<Item = &'a StoredTemplate>,
) -> pb::ListTemplatesResponse {
    pb::ListTemplatesResponse {
        templates: templates.map(template_message).collect(),
    }
}

/// GetTemplate's answer: the template and its PNG.
pub fn template_with_image(stored: &StoredTemplate) -> pb::GetTemplateResponse {
    pb::GetTemplateResponse {
        template: Some(template_message(stored)),
        image: Some(png_image(
            stored.rect[2].unsigned_abs(),
            stored.rect[3].unsigned_abs(),
            stored.image_png.clone(),
        )),
    }
}

pub fn template_deleted(stored: &StoredTemplate) -> pb::DeleteTemplateResponse {
    pb::DeleteTemplateResponse {
        deleted: Some(template_message(stored)),
    }
}

/// A stored task as ListTasks describes it: its document's description and each step's name
/// and kind.
pub fn task_info(stored: &StoredTask, task: &Task) -> pb::TaskInfo {
    pb::TaskInfo {
        name: stored.name.clone(),
        version: stored.version,
        description: task.description.clone(),
        steps: task
            .steps
            .iter()
            .map(|step| pb::TaskStepInfo {
                name: step.name.clone(),
                kind: step.kind.name().to_owned(),
            })
            .collect(),
        created_at_ms: stored.created_at_ms,
        active_version: stored.active_version,
        latest_version: stored.latest_version,
        template_sha256: stored
            .template_hashes
            .iter()
            .map(|(name, hash)| (name.clone(), hash.clone()))
            .collect(),
    }
}

/// The PutTask that stores a TOML document (the tasks folder and the built-in tasks).
pub fn toml_task_request(document: &str) -> pb::PutTaskRequest {
    pb::PutTaskRequest {
        document: document.to_owned(),
        format: pb::TaskFormat::Toml as i32,
    }
}

/// The ActivateTask of `version`, through the gate (not forced).
pub fn activation_request(name: &str, version: u32) -> pb::ActivateTaskRequest {
    pb::ActivateTaskRequest {
        name: name.to_owned(),
        version,
        ..Default::default()
    }
}

pub fn task_put(stored: &StoredTask, task: &Task, changed: bool) -> pb::PutTaskResponse {
    pb::PutTaskResponse {
        task: Some(task_info(stored, task)),
        changed,
    }
}

/// GetTask's answer: the version's summary, its document as stored and the kept versions.
/// A stored version with its document in `format`: the stored TOML, or the task as JSON.
pub fn task_with_document(
    stored: StoredTask,
    task: &Task,
    versions: Vec<u32>,
    format: pb::TaskFormat,
) -> Result<pb::GetTaskResponse, ServiceError> {
    let info = task_info(&stored, task);
    let document = match format {
        pb::TaskFormat::Json => serde_json::to_string_pretty(task)
            .map_err(|error| ServiceError::Internal(format!("task as JSON: {error}")))?,
        pb::TaskFormat::Toml | pb::TaskFormat::Unspecified => stored.document,
    };
    Ok(pb::GetTaskResponse {
        task: Some(info),
        document,
        versions,
    })
}

/// The step kinds' parameter tables as ListStepKinds answers them.
pub fn step_kinds(kinds: &[KindDescription]) -> pb::ListStepKindsResponse {
    pb::ListStepKindsResponse {
        kinds: kinds
            .iter()
            .map(|kind| pb::StepKindInfo {
                name: kind.name.into(),
                help: kind.help.into(),
                parameters: kind
                    .params
                    .iter()
                    .map(|param| step_parameter(param, kind.limit(param.name)))
                    .collect(),
            })
            .collect(),
    }
}

/// A parameter; `limit`: how it bounds its step's value (a table's fields bound none).
fn step_parameter(param: &Param, limit: Option<Limit>) -> pb::StepParameter {
    let (ty, choices, step_kinds, fields): (_, &[&str], &[&str], &[Param]) = match param.ty {
        ParamType::Number { .. } => (pb::ParameterType::Number, &[], &[], &[]),
        ParamType::Integer { .. } => (pb::ParameterType::Integer, &[], &[], &[]),
        ParamType::Boolean => (pb::ParameterType::Boolean, &[], &[], &[]),
        ParamType::Step(kinds) => (pb::ParameterType::Step, &[], kinds, &[]),
        ParamType::Template => (pb::ParameterType::Template, &[], &[], &[]),
        ParamType::Region => (pb::ParameterType::Region, &[], &[], &[]),
        ParamType::Choice(choices) => (pb::ParameterType::Choice, choices, &[], &[]),
        ParamType::Table(fields) => (pb::ParameterType::Table, &[], &[], fields),
    };
    let owned = |names: &[&str]| names.iter().map(|name| (*name).to_owned()).collect();
    pb::StepParameter {
        name: param.name.into(),
        r#type: ty.into(),
        required: param.required(),
        default_json: param
            .default_value()
            .map(|value| value.to_string())
            .unwrap_or_default(),
        minimum: param.range().map(|(min, _)| min),
        maximum: param.range().map(|(_, max)| max),
        unit: param.unit.into(),
        help: param.help.into(),
        choices: owned(choices),
        step_kinds: owned(step_kinds),
        fields: fields
            .iter()
            .map(|field| step_parameter(field, None))
            .collect(),
        limit: match limit {
            None => pb::ValueLimit::None,
            Some(Limit::Lower) => pb::ValueLimit::Lower,
            Some(Limit::Upper) => pb::ValueLimit::Upper,
        }
        .into(),
    }
}

pub fn task_list(tasks: Vec<pb::TaskInfo>) -> pb::ListTasksResponse {
    pb::ListTasksResponse { tasks }
}

/// ActivateTask's answer: the version now active, the one before it and the gate's report.
pub fn task_activated(
    stored: &StoredTask,
    task: &Task,
    previous_version: u32,
    gate: pb::GateReport,
) -> pb::ActivateTaskResponse {
    pb::ActivateTaskResponse {
        task: Some(task_info(stored, task)),
        previous_version,
        gate: Some(gate),
    }
}

pub fn task_deleted(stored: &StoredTask, task: &Task) -> pb::DeleteTaskResponse {
    pb::DeleteTaskResponse {
        deleted: Some(task_info(stored, task)),
    }
}

/// One step's result as the contract describes it, its region cut to the `width` x `height`
/// image it was measured on (a fixtured region can reach past it) and a value only when it is
/// a number.
pub fn inspection_step(step: &StepResult, width: i32, height: i32) -> pb::InspectionStepResult {
    pb::InspectionStepResult {
        name: step.name.clone(),
        kind: step.kind.to_owned(),
        passed: step.passed,
        value: step.value.filter(|value| value.is_finite()),
        margin: step.margin.filter(|margin| margin.is_finite()),
        reason: step.reason.clone(),
        millis: step.millis,
        decides: step.decides,
        region: step
            .region
            .map(|region| rect(rovis_vision::segment::clip_to_image(region, width, height))),
    }
}

/// The picture format an Inspect asks its overlay in: PNG (the default) or JPEG at `quality`.
pub fn overlay_format(encoding: i32, quality: u8) -> Result<ImageFormat, ServiceError> {
    match pb::ImageEncoding::try_from(encoding) {
        Ok(pb::ImageEncoding::Unspecified | pb::ImageEncoding::Png) => Ok(ImageFormat::Png),
        Ok(pb::ImageEncoding::Jpeg) => Ok(ImageFormat::Jpeg { quality }),
        _ => Err(ServiceError::invalid(
            "overlay_encoding",
            "must be IMAGE_ENCODING_PNG or IMAGE_ENCODING_JPEG",
        )),
    }
}

pub fn archived_result(
    record: &crate::store::archive::ArchivedResult,
    mut result: pb::InspectResponse,
) -> pb::ArchivedResult {
    result.result_id = record.result_id as u64;
    pb::ArchivedResult {
        result_id: record.result_id as u64,
        task: record.task.clone(),
        version: record.version,
        passed: record.passed,
        inspected_at: Some(super::timestamp_ms(record.inspected_at_ms)),
        width: record.width,
        height: record.height,
        frame_bytes: record.frame_bytes,
        document_sha256: record.document_sha256.clone(),
        template_sha256: record
            .template_hashes
            .iter()
            .map(|(name, sha)| (name.clone(), sha.clone()))
            .collect(),
        build: record.build.clone(),
        settings: record.settings.clone(),
        result: Some(result),
    }
}

pub fn golden_stored(image: &GoldenImage) -> pb::PutGoldenImageResponse {
    pb::PutGoldenImageResponse {
        image: Some(golden_image(image)),
    }
}

pub fn golden_list(images: &[GoldenImage]) -> pb::ListGoldenImagesResponse {
    pb::ListGoldenImagesResponse {
        images: images.iter().map(golden_image).collect(),
    }
}

pub fn golden_deleted(image: &GoldenImage) -> pb::DeleteGoldenImageResponse {
    pb::DeleteGoldenImageResponse {
        deleted: Some(golden_image(image)),
    }
}

pub fn golden_image(image: &GoldenImage) -> pb::GoldenImage {
    pb::GoldenImage {
        task: image.task.clone(),
        name: image.name.clone(),
        expected_passed: image.expected_passed,
        width: image.width,
        height: image.height,
        sha256: image.sha256.clone(),
        created_at: Some(super::timestamp_ms(image.created_at_ms)),
        expected_steps: image
            .expected_steps
            .iter()
            .map(|expected| pb::ExpectedStep {
                step: expected.step.clone(),
                value: expected.value,
                tolerance: expected.tolerance,
            })
            .collect(),
    }
}

/// ListArchivedResults' answer: a page of records, how many match and the archive's use of
/// its quota.
pub fn archived_page(
    results: Vec<pb::ArchivedResult>,
    total: u32,
    bytes: u64,
    max_bytes: u64,
) -> pb::ListArchivedResultsResponse {
    pb::ListArchivedResultsResponse {
        results,
        total,
        bytes,
        max_bytes,
    }
}

/// ReplayInspection's answer: identical exactly when no difference was found.
pub fn replay_answer(
    archived: pb::ArchivedResult,
    replayed: pb::InspectResponse,
    differences: Vec<pb::StepDifference>,
    environment_changes: Vec<String>,
) -> pb::ReplayInspectionResponse {
    pb::ReplayInspectionResponse {
        archived: Some(archived),
        identical: differences.is_empty(),
        differences,
        replayed: Some(replayed),
        environment_changes,
    }
}

/// One field of one step (`step` empty: the verdict) that a replay answered otherwise, both
/// sides as text.
pub fn step_difference(
    step: &str,
    field: &str,
    archived: String,
    replayed: String,
) -> pb::StepDifference {
    pb::StepDifference {
        step: step.to_owned(),
        field: field.to_owned(),
        archived,
        replayed,
    }
}

pub fn archived_deleted(deleted: usize) -> pb::DeleteArchivedResultsResponse {
    pb::DeleteArchivedResultsResponse {
        deleted: deleted as u32,
    }
}

/// A kept result as the history stores it (its answer's bytes), with its row's id.
pub fn kept_record(row: &StoredResult) -> Result<pb::InspectionRecord, ServiceError> {
    let mut result = pb::InspectResponse::decode(row.response.as_slice()).map_err(|error| {
        ServiceError::Internal(format!("kept result {} does not decode: {error}", row.id))
    })?;
    result.result_id = row.id as u64;
    Ok(pb::InspectionRecord {
        id: row.id as u64,
        inspected_at_ms: row.inspected_at_ms,
        result: Some(result),
    })
}

/// ListInspectionResults' answer: a page of kept results and the task's counts.
pub fn kept_page(
    rows: &[StoredResult],
    kept: u32,
    passed: u32,
) -> Result<pb::ListInspectionResultsResponse, ServiceError> {
    Ok(pb::ListInspectionResultsResponse {
        results: rows.iter().map(kept_record).collect::<Result<_, _>>()?,
        kept,
        passed,
    })
}

/// GetInspectionResult's answer: a kept result and its thumbnail.
pub fn kept_with_thumbnail(
    row: &StoredResult,
) -> Result<pb::GetInspectionResultResponse, ServiceError> {
    let thumbnail = pb::Image::decode(row.thumbnail.as_slice()).map_err(|error| {
        ServiceError::Internal(format!(
            "kept thumbnail {} does not decode: {error}",
            row.id
        ))
    })?;
    Ok(pb::GetInspectionResultResponse {
        record: Some(kept_record(row)?),
        thumbnail: Some(thumbnail),
    })
}

/// How many golden images the gate found each problem on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GateTally {
    pub escapes: u32,
    pub false_rejects: u32,
    pub near_limit: u32,
    pub drifted: u32,
}

/// The gate's report on `version` (beside `active_version`): `passed` is the gate's decision.
pub fn gate_report(
    passed: bool,
    tally: GateTally,
    policy: &rovis_vision::inspect::task::GatePolicy,
    (version, active_version): (u32, u32),
    verdicts: Vec<pb::GoldenVerdict>,
    millis: f64,
) -> pb::GateReport {
    pb::GateReport {
        passed,
        version,
        active_version,
        images: verdicts.len() as u32,
        escapes: tally.escapes,
        false_rejects: tally.false_rejects,
        false_reject_budget: policy.false_reject_budget,
        near_limit: tally.near_limit,
        drifted: tally.drifted,
        min_margin: policy.min_margin,
        verdicts,
        forced: false,
        millis,
    }
}

/// One golden image's verdict: what the candidate answered (`judged`), what the active version
/// did, the problem found ("" for none), the deciding step closest to its limit and the
/// values that drifted.
pub fn golden_verdict(
    image: GoldenImage,
    judged: pb::InspectResponse,
    active_passed: bool,
    problem: &str,
    closest: Option<(String, f64)>,
    drifts: Vec<pb::ValueDrift>,
) -> pb::GoldenVerdict {
    let (closest_step, closest_margin) =
        closest.map_or((String::new(), None), |(name, margin)| (name, Some(margin)));
    pb::GoldenVerdict {
        image: image.name,
        expected_passed: image.expected_passed,
        passed: judged.passed,
        active_passed,
        problem: problem.to_owned(),
        steps: judged.steps,
        closest_step,
        closest_margin,
        drifts,
    }
}

/// An expected value that a step measured outside its tolerance (`value`), or not at all.
pub fn value_drift(
    expected: &crate::store::golden::ExpectedStep,
    value: Option<f64>,
) -> pb::ValueDrift {
    pb::ValueDrift {
        step: expected.step.clone(),
        expected: expected.value,
        tolerance: expected.tolerance,
        value,
    }
}

pub fn trigger_fired(trigger_id: u64, monitors: usize, frame: Option<u64>) -> pb::TriggerResponse {
    pb::TriggerResponse {
        trigger_id,
        monitors: monitors as u32,
        frame_sequence: frame.unwrap_or(0),
    }
}

/// Where an inspection's image came from and what its verdict counts as, for its answer.
#[derive(Debug, Clone, Default)]
pub struct Provenance {
    pub origin: pb::InspectionOrigin,
    /// The source as a person reads it ("camera 'cell' frame 12", "an upload").
    pub source: String,
    pub frame_sequence: u64,
    /// The trigger (id, label) this verdict answers; a trial answers none.
    pub trigger: Option<(u64, String)>,
    /// Why the answer is a trial and not the line's verdict; `None`: production.
    pub trial_reason: Option<String>,
}

/// Inspect's answer for `stored`'s version: the verdict and its steps, how long the run took
/// and where its image came from. Kept, overlay and result id are the caller's to fill in.
pub fn inspect_answer(
    stored: &StoredTask,
    (passed, steps): (bool, Vec<pb::InspectionStepResult>),
    millis: f64,
    provenance: Provenance,
) -> pb::InspectResponse {
    let (trigger_id, trigger_label) = provenance.trigger.unwrap_or_default();
    pb::InspectResponse {
        task: stored.name.clone(),
        version: stored.version,
        passed,
        steps,
        overlay: None,
        millis,
        frame_sequence: provenance.frame_sequence,
        result_id: 0,
        origin: provenance.origin as i32,
        source: provenance.source,
        trigger_id,
        trigger_label,
        not_kept: false,
        trial: provenance.trial_reason.is_some(),
        trial_reason: provenance.trial_reason.unwrap_or_default(),
    }
}
