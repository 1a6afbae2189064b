//! Inspect: a task prepared (its latest or a chosen version with its templates), run on the CPU
//! pool on a frame or an upload, its result kept and published, its overlay drawn.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::ImageFormat;
use rovis_vision::overlay::{VerdictBox, draw_verdicts};

use super::document::with_overrides;
use super::tasks::{check_size, over_budget, parse_stored, stored_task};
use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;
use crate::store::inspection::StoredTask;

/// The history's thumbnails: enough for a filmstrip, a few tens of kilobytes each.
const THUMBNAIL_WIDTH_PX: i32 = 480;

const THUMBNAIL_FORMAT: ImageFormat = ImageFormat::Jpeg { quality: 80 };

/// Overlays are drawn on the image scaled to at most this width.
const OVERLAY_WIDTH_PX: i32 = 2304;
pub(super) const OVERLAY_JPEG_QUALITY: u8 = 90;

/// A task ready to run: the stored version, the typed task with overrides applied, and the
/// templates it was checked against.
#[derive(Debug)]
pub(super) struct Prepared {
    pub(super) stored: StoredTask,
    pub(super) task: rovis_vision::inspect::Task,
    pub(super) templates: super::Snapshot,
    /// The overridden parameters, `step.parameter`: a run with any is a trial.
    pub(super) overridden: Vec<String>,
}

impl Prepared {
    /// A draft document an Inspect brought: never stored, so version 0 (stored versions
    /// count from 1).
    pub(super) fn is_draft(&self) -> bool {
        self.stored.version == 0
    }
}

/// Checks that a task version exists and builds (its templates are known), as a PLC's
/// PrepareRecipe asks: the version it found (the latest for 0).
pub async fn prepare_task(state: &AppState, name: &str, version: u32) -> Result<u32, ServiceError> {
    Ok(prepare(state, name, version, &[]).await?.stored.version)
}

pub(super) async fn prepare(
    state: &AppState,
    name: &str,
    version: u32,
    overrides: &[pb::ParameterOverride],
) -> Result<Prepared, ServiceError> {
    let (stored, _) = stored_task(state, name, version).await?;
    let overrides: Vec<(String, String, String)> = overrides
        .iter()
        .map(|change| {
            (
                change.step.clone(),
                change.parameter.clone(),
                change.value.clone(),
            )
        })
        .collect();
    // One snapshot for the check and the run: a template deleted meanwhile stays in it.
    let templates = state.inspection.snapshot();
    super::tasks::check_pins(&stored, &templates)?;
    let has_overrides = !overrides.is_empty();
    let overridden = overrides
        .iter()
        .map(|(step, parameter, _)| format!("{step}.{parameter}"))
        .collect();
    let build = {
        let (stored, templates) = (stored.clone(), templates.clone());
        move || {
            super::document::validated(
                with_overrides(&parse_stored(&stored)?, &overrides)?,
                |name| templates.contains_key(name),
            )
        }
    };
    // Overrides are the client's text: parsed on the CPU pool (within their size limits),
    // not on an async thread; a stored document alone was valid when stored.
    let task = if has_overrides {
        state.cpu.run(build).await??
    } else {
        build()?
    };
    Ok(Prepared {
        stored,
        task,
        templates,
        overridden,
    })
}

/// An Inspect's draft document (a task editor's live preview) ready to run: parsed and checked
/// on the CPU pool as PutTask checks a document, against the templates stored now. Nothing is
/// stored, and the run is a trial.
async fn prepare_draft(
    state: &AppState,
    request: &pb::InspectRequest,
) -> Result<Prepared, ServiceError> {
    let alongside = [
        ("task", !request.task.is_empty()),
        ("version", request.version != 0),
        ("overrides", !request.overrides.is_empty()),
        ("production", request.production),
    ];
    if let Some((field, _)) = alongside.iter().find(|(_, given)| *given) {
        return Err(ServiceError::invalid(
            *field,
            "must be left empty with draft_document: a draft runs as written, and only as a \
             trial (store it with PutTask to run it by name)",
        ));
    }
    prepare_document(state, &request.draft_document, request.draft_format).await
}

/// A draft document (request fields `draft_document` and `draft_format`) parsed and checked
/// on the CPU pool as PutTask checks a document, against the templates stored now: ready to
/// run as version 0, never stored.
pub(super) async fn prepare_document(
    state: &AppState,
    document: &str,
    format: i32,
) -> Result<Prepared, ServiceError> {
    let templates = state.inspection.snapshot();
    let text = document.to_owned();
    let job = (state.config.inspection.budget(), templates.clone());
    let task = state
        .cpu
        .run(move || {
            let parsed =
                super::tasks::parse_document(&text, format, ("draft_document", "draft_format"))?;
            super::tasks::checked(&job.0, parsed, &job.1)
        })
        .await??;
    let stored = StoredTask {
        name: task.name.clone(),
        version: 0,
        document: document.to_owned(),
        created_at_ms: 0,
        active_version: 0,
        latest_version: 0,
        template_hashes: super::tasks::template_hashes(&task, &templates),
    };
    Ok(Prepared {
        stored,
        task,
        templates,
        overridden: Vec::new(),
    })
}

pub async fn inspect(
    state: &AppState,
    request: &pb::InspectRequest,
) -> Result<pb::InspectResponse, ServiceError> {
    let prepared = if request.draft_document.is_empty() {
        prepare(state, &request.task, request.version, &request.overrides).await?
    } else {
        prepare_draft(state, request).await?
    };
    let prepared = Arc::new(prepared);
    super::trial::check_production_request(request, &prepared)?;
    let overlay = request
        .return_overlay
        .then(|| convert::overlay_format(request.overlay_encoding, OVERLAY_JPEG_QUALITY))
        .transpose()?;
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let options = RunOptions {
        origin: pb::InspectionOrigin::Inspect,
        overlay,
        trigger: None,
        production_upload: request.production,
        replay_of: None,
    };
    run_inspection(state, prepared, source, options).await
}

/// How one inspection runs and what it reports besides the verdicts.
#[derive(Debug, Clone, Default)]
pub(super) struct RunOptions {
    pub origin: pb::InspectionOrigin,
    /// Draw the overlay, encoded so.
    pub overlay: Option<ImageFormat>,
    /// The trigger a monitor in trigger mode answers.
    pub trigger: Option<super::monitor::TriggerEvent>,
    /// The caller asked for an uploaded image to be judged as production.
    pub production_upload: bool,
    /// The archived result this run replays: a trial whatever else holds.
    pub replay_of: Option<u64>,
}

/// The steps' regions with their verdicts, to draw; labelled for the full overlay, bare for a
/// thumbnail (labels would cover it).
fn verdict_boxes(result: &rovis_vision::inspect::TaskResult, labelled: bool) -> Vec<VerdictBox> {
    result
        .steps
        .iter()
        .filter(|step| !step.borrowed_region)
        .filter_map(|step| {
            step.region.map(|region| VerdictBox {
                region,
                label: if labelled {
                    format!(
                        "{} {}{}",
                        step.name,
                        if step.passed { "ok" } else { "FAIL" },
                        if step.decides { "" } else { " (not counted)" }
                    )
                } else {
                    String::new()
                },
                passed: step.passed,
            })
        })
        .collect()
}

/// Runs a prepared task on a source on the CPU pool; a production result is counted in the
/// metrics, kept in the task's history and published, a trial only answered (`trial.rs`).
pub(super) async fn run_inspection(
    state: &AppState,
    prepared: Arc<Prepared>,
    source: Arc<sources::SourceImage>,
    options: RunOptions,
) -> Result<pb::InspectResponse, ServiceError> {
    let started = Instant::now();
    let job_source = source.clone();
    let job = prepared.clone();
    let trial_reason = match options.replay_of {
        Some(id) => Some(format!("a replay of archived result {id}")),
        None => super::trial::reason(&prepared, &source, options.production_upload),
    };
    let production = trial_reason.is_none();
    let keep_history = production && state.inspection.history_per_task > 0;
    let overlay_format = options.overlay;
    let cache = state.inspection.cache.clone();
    let budget = state.config.inspection.budget();
    let (steps, passed, overlay, thumbnail) = state
        .cpu
        .run_cancellable(move |cancel| {
            let image = job_source.mat()?;
            check_size(&job, (image.cols(), image.rows()), "source")?;
            // Overrides and a task stored before the budget was lowered are costed here, on
            // the very image, before any of its work.
            let frame = opencv::core::Size::new(image.cols(), image.rows());
            let refused = over_budget(&budget, &job.task, &job.templates, frame);
            if !refused.is_empty() {
                return Err(ServiceError::InvalidArgument {
                    violations: refused,
                });
            }
            // Only the templates this task's steps name are decoded.
            let decoded = job
                .task
                .steps
                .iter()
                .filter_map(|step| step.kind.template())
                .filter_map(|name| job.templates.get(name))
                .map(|entry| Ok((entry.name.clone(), cache.get(entry.as_ref())?)))
                .collect::<Result<HashMap<String, _>, ServiceError>>()?;
            let lookup: HashMap<String, &rovis_vision::inspect::Template> = decoded
                .iter()
                .map(|(name, template)| (name.clone(), template.as_ref()))
                .collect();
            let result = rovis_vision::inspect::run(&job.task, image, &lookup, cancel);
            // What the run derived from its templates counts against their budget now.
            cache.settle();
            let result = result.map_err(|error| ServiceError::from_vision(error, "source"))?;
            let draw = |labelled: bool, width: i32, format: ImageFormat| {
                let picture = draw_verdicts(image, &verdict_boxes(&result, labelled), width)
                    .map_err(|error| ServiceError::vision_failure(error, "drawing the verdicts"))?;
                convert::image(&picture, format)
            };
            let overlay = overlay_format
                .map(|format| draw(true, OVERLAY_WIDTH_PX, format))
                .transpose()?;
            let thumbnail = keep_history
                .then(|| draw(false, THUMBNAIL_WIDTH_PX, THUMBNAIL_FORMAT))
                .transpose()?;
            let steps: Vec<pb::InspectionStepResult> = result
                .steps
                .iter()
                .map(|step| convert::inspection_step(step, image.cols(), image.rows()))
                .collect();
            Ok::<_, ServiceError>((steps, result.passed, overlay, thumbnail))
        })
        .await??;
    let seconds = started.elapsed().as_secs_f64();
    if production {
        state
            .metrics
            .observe_inspection(&prepared.stored.name, passed, seconds);
    } else {
        state.metrics.trial_inspected();
    }
    // A trigger is a part of the line: a trial's answer never claims to be its verdict.
    let provenance = convert::Provenance {
        origin: options.origin,
        source: source.describe(),
        frame_sequence: source.frame().map_or(0, |frame| frame.sequence),
        trigger: options
            .trigger
            .filter(|_| production)
            .map(|trigger| (trigger.id, trigger.label)),
        trial_reason,
    };
    let mut response =
        convert::inspect_answer(&prepared.stored, (passed, steps), seconds * 1e3, provenance);
    if let Some(thumbnail) = thumbnail {
        // A verdict is what the line waits for; a history that cannot be written (disk full)
        // must not take it away, nor end every monitor stream.
        match super::history::keep(state, &response, thumbnail).await {
            Ok(Some(id)) => response.result_id = id,
            // The task was deleted while this ran: its verdict is answered, not kept.
            Ok(None) => response.not_kept = true,
            Err(error) => {
                state
                    .inspection
                    .history_failures
                    .record(&state.metrics, &error);
                response.not_kept = true;
            }
        }
    }
    if production {
        state
            .inspection
            .archive
            .offer(&prepared, &response, &source);
        if let Some(mqtt) = &state.mqtt {
            mqtt.publish_result(&response);
        }
        state.inspection.results.publish(&response);
    }
    response.overlay = overlay;
    Ok(response)
}
