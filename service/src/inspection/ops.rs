//! InspectionService's calls, shared by the gRPC and HTTP handlers.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::ImageFormat;
use rovis_vision::overlay::{VerdictBox, draw_verdicts};
use sha2::{Digest, Sha256};

use super::document::{TaskDocument, with_overrides};
use super::{Inspection, TemplateEntry};
use crate::cameras::frames::image_message;
use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;
use crate::store::inspection::{StoredTask, StoredTemplate};

/// Longest template description, characters.
const MAX_DESCRIPTION_CHARS: usize = 200;
/// Largest task document, bytes: what any request without images may be, so HTTP's route
/// limit refuses a larger body before it is read, and gRPC's PutTask the same document.
const MAX_DOCUMENT_BYTES: usize = crate::runtime::contract::SMALL_REQUEST_BYTES;
/// Overlays are drawn on the image scaled to at most this width.
const OVERLAY_WIDTH_PX: i32 = 2304;
const OVERLAY_JPEG_QUALITY: u8 = 90;
/// The history's thumbnails: enough for a filmstrip, a few tens of kilobytes each.
const THUMBNAIL_WIDTH_PX: i32 = 480;
const THUMBNAIL_FORMAT: ImageFormat = ImageFormat::Jpeg { quality: 80 };

fn check_name(name: &str, field: &str) -> Result<(), ServiceError> {
    if crate::config::is_safe_name(name) {
        Ok(())
    } else {
        Err(ServiceError::invalid(
            field,
            format!("'{name}' must be 1..64 lowercase letters, digits, '-' or '_'"),
        ))
    }
}

impl Inspection {
    /// Store work on the blocking pool, its failure mapped once.
    pub(super) async fn db<T: Send + 'static>(
        &self,
        work: impl FnOnce(&mut rusqlite::Connection) -> Result<T, crate::store::StoreError>
        + Send
        + 'static,
    ) -> Result<T, ServiceError> {
        self.store.run(work).await.map_err(ServiceError::from_store)
    }

    fn template(&self, name: &str) -> Result<Arc<TemplateEntry>, ServiceError> {
        let snapshot = self.snapshot();
        snapshot.get(name).cloned().ok_or_else(|| {
            let mut known: Vec<String> = snapshot.keys().cloned().collect();
            known.sort();
            ServiceError::UnknownTemplate {
                name: name.to_owned(),
                known,
            }
        })
    }
}

pub async fn create_template(
    state: &AppState,
    request: &pb::CreateTemplateRequest,
) -> Result<pb::CreateTemplateResponse, ServiceError> {
    check_name(&request.name, "name")?;
    if request.description.chars().count() > MAX_DESCRIPTION_CHARS {
        return Err(ServiceError::invalid(
            "description",
            format!("is longer than {MAX_DESCRIPTION_CHARS} characters"),
        ));
    }
    let rect = request.rect.map(convert::rect_from).ok_or_else(|| {
        ServiceError::invalid("rect", "is required: {x, y, width, height} in image pixels")
    })?;
    let inspection = &state.inspection;
    if inspection.snapshot().contains_key(&request.name) {
        return Err(ServiceError::TemplateExists {
            name: request.name.clone(),
        });
    }
    let quota = &state.config.storage;
    inspection.check_template_count(quota.max_templates)?;
    let pixels = u64::from(rect.width.unsigned_abs()) * u64::from(rect.height.unsigned_abs());
    if pixels > quota.max_template_pixels {
        return Err(ServiceError::invalid(
            "rect",
            format!(
                "is {} x {} = {pixels} pixels, more than storage.max_template_pixels ({}): a \
                 template is a part's feature; cut a smaller one",
                rect.width, rect.height, quota.max_template_pixels
            ),
        ));
    }
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let (name, description) = (request.name.clone(), request.description.clone());
    let (row, cut) = state
        .cpu
        .run(move || template_row(name, description, source.mat()?, rect))
        .await??;
    let stored = inspection
        .insert_template(row, cut, quota.max_templates)
        .await?;
    tracing::info!(template = %stored.name, "inspection template created");
    Ok(pb::CreateTemplateResponse {
        template: Some(convert::template_message(&stored)),
    })
}

/// A new template's row (PNG, hash, where it was cut) and the cut itself (CPU work).
pub(super) fn template_row(
    name: String,
    description: String,
    image: &opencv::core::Mat,
    rect: opencv::core::Rect,
) -> Result<(StoredTemplate, opencv::core::Mat), ServiceError> {
    let cut = sources::cut(image, rect, "rect")?;
    let pixels = cut
        .data_bytes()
        .map_err(|error| ServiceError::Internal(error.to_string()))?;
    let sha256 = Sha256::digest(pixels)
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect::<String>();
    let image_png = rovis_vision::encoding::encode(&cut, ImageFormat::Png)
        .map_err(|error| ServiceError::from_vision(error, "source"))?;
    let row = StoredTemplate {
        name,
        description,
        image_png,
        rect: [rect.x, rect.y, rect.width, rect.height],
        source_size: [image.cols(), image.rows()],
        sha256,
        created_at_ms: 0,
    };
    Ok((row, cut))
}

impl Inspection {
    /// QuotaReached when `max_templates` are stored.
    fn check_template_count(&self, max_templates: usize) -> Result<(), ServiceError> {
        if self.snapshot().len() >= max_templates {
            return Err(ServiceError::QuotaReached {
                what: "templates",
                limit: max_templates,
                key: "storage.max_templates",
            });
        }
        Ok(())
    }

    /// Stores a new template and makes it visible to inspections; ALREADY_EXISTS when the
    /// name is taken (nothing changes then).
    pub(super) async fn insert_template(
        &self,
        row: StoredTemplate,
        cut: opencv::core::Mat,
        max_templates: usize,
    ) -> Result<StoredTemplate, ServiceError> {
        let _write = self.writes.lock().await;
        // Again under the lock: two creations racing for the last place.
        self.check_template_count(max_templates)?;
        let name = row.name.clone();
        let stored = self
            .db(move |connection| crate::store::inspection::add_template(connection, &row))
            .await?
            .ok_or(ServiceError::TemplateExists { name })?;
        let [x, y, width, height] = stored.rect;
        // The template in memory is the cut itself, not its PNG decoded again.
        let entry = TemplateEntry {
            template: rovis_vision::inspect::Template {
                image: cut,
                source_rect: opencv::core::Rect::new(x, y, width, height),
            },
            stored: stored.clone(),
        };
        self.swap(|templates| {
            templates.insert(stored.name.clone(), Arc::new(entry));
        });
        Ok(stored)
    }
}

pub fn list_templates(state: &AppState) -> pb::ListTemplatesResponse {
    pb::ListTemplatesResponse {
        templates: state
            .inspection
            .listed()
            .values()
            .map(|entry| convert::template_message(&entry.stored))
            .collect(),
    }
}

pub fn get_template(state: &AppState, name: &str) -> Result<pb::GetTemplateResponse, ServiceError> {
    let entry = state.inspection.template(name)?;
    Ok(pb::GetTemplateResponse {
        template: Some(convert::template_message(&entry.stored)),
        image: Some(pb::Image {
            encoding: pb::ImageEncoding::Png as i32,
            width: entry.template.image.cols() as u32,
            height: entry.template.image.rows() as u32,
            data: entry.stored.image_png.clone(),
        }),
    })
}

/// The task documents (latest versions) that name `template`.
async fn tasks_using(state: &AppState, template: &str) -> Result<Vec<String>, ServiceError> {
    let tasks = state
        .inspection
        .db(|connection| crate::store::inspection::latest_tasks(connection))
        .await?;
    Ok(tasks
        .into_iter()
        .filter(|task| {
            TaskDocument::from_toml(&task.document)
                .and_then(|document| document.to_task(|_| true))
                .is_ok_and(|task| {
                    task.steps
                        .iter()
                        .any(|step| step.kind.template() == Some(template))
                })
        })
        .map(|task| task.name)
        .collect())
}

pub async fn delete_template(
    state: &AppState,
    name: &str,
) -> Result<pb::DeleteTemplateResponse, ServiceError> {
    let inspection = &state.inspection;
    let _write = inspection.writes.lock().await;
    inspection.template(name)?;
    let users = tasks_using(state, name).await?;
    if let Some(task) = users.first() {
        return Err(ServiceError::TemplateInUse {
            name: name.to_owned(),
            task: task.clone(),
        });
    }
    let key = name.to_owned();
    let removed = inspection
        .db(move |connection| crate::store::inspection::remove_template(connection, &key))
        .await?
        .ok_or_else(|| ServiceError::UnknownTemplate {
            name: name.to_owned(),
            known: Vec::new(),
        })?;
    inspection.swap(|templates| {
        templates.remove(name);
    });
    tracing::info!(template = %name, "inspection template deleted");
    Ok(pb::DeleteTemplateResponse {
        deleted: Some(convert::template_message(&removed)),
    })
}

/// A stored task with its parsed document, as the contract describes it.
fn task_info(stored: &StoredTask, document: &TaskDocument) -> pb::TaskInfo {
    convert::task_info(
        stored,
        &document.description,
        document.steps.iter().map(|step| (step.name(), step.kind())),
    )
}

/// A stored document, parsed (it was valid when stored).
fn parse_stored(stored: &StoredTask) -> Result<TaskDocument, ServiceError> {
    TaskDocument::from_toml(&stored.document).map_err(|error| {
        ServiceError::Internal(format!(
            "stored task '{}' does not parse: {error}",
            stored.name
        ))
    })
}

pub async fn put_task(
    state: &AppState,
    request: &pb::PutTaskRequest,
) -> Result<pb::PutTaskResponse, ServiceError> {
    if request.document.len() > MAX_DOCUMENT_BYTES {
        return Err(ServiceError::invalid(
            "document",
            format!("is larger than {MAX_DOCUMENT_BYTES} bytes"),
        ));
    }
    let document = match pb::TaskFormat::try_from(request.format) {
        Ok(pb::TaskFormat::Unspecified | pb::TaskFormat::Toml) => {
            TaskDocument::from_toml(&request.document)?
        }
        Ok(pb::TaskFormat::Json) => TaskDocument::from_json(&request.document)?,
        Err(_) => {
            return Err(ServiceError::invalid(
                "format",
                format!("{} is not a TaskFormat", request.format),
            ));
        }
    };
    // Held from the template check to the store write, so a DeleteTemplate cannot remove a
    // template between this task's check and its storing.
    let _write = state.inspection.writes.lock().await;
    let templates = state.inspection.snapshot();
    let task = document.to_task(|name| templates.contains_key(name))?;
    let outside = regions_outside(&task, &templates);
    if !outside.is_empty() {
        return Err(ServiceError::InvalidArgument {
            violations: outside,
        });
    }
    let canonical = document.to_toml()?;
    let name = document.name.clone();
    let keep = state.inspection.task_versions_kept;
    let (stored, changed) = state
        .inspection
        .db(move |connection| {
            crate::store::inspection::put_task(connection, &name, &canonical, keep)
        })
        .await?;
    if changed {
        tracing::info!(task = %stored.name, version = stored.version, "inspection task stored");
    }
    Ok(pb::PutTaskResponse {
        task: Some(task_info(&stored, &document)),
        changed,
    })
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
                .map(|entry| (name.to_owned(), entry.stored.source_size))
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
    let image = opencv::core::Rect::new(0, 0, width, height);
    task.steps
        .iter()
        .enumerate()
        .filter_map(|(index, step)| {
            let region = step.kind.region()?;
            ((region & image) != region).then(|| crate::error::FieldViolation {
                field: format!("steps[{index}].region"),
                description: format!(
                    "[{}, {}, {}, {}] reaches outside the {width}x{height} image template '{template}' was cut from",
                    region.x, region.y, region.width, region.height
                ),
            })
        })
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
    Ok(pb::GetTaskResponse {
        task: Some(task_info(&stored, &document)),
        document: stored.document,
        versions,
    })
}

pub async fn list_tasks(state: &AppState) -> Result<pb::ListTasksResponse, ServiceError> {
    let tasks = state
        .inspection
        .db(|connection| crate::store::inspection::latest_tasks(connection))
        .await?;
    let tasks = tasks
        .iter()
        .map(|stored| Ok(task_info(stored, &parse_stored(stored)?)))
        .collect::<Result<_, ServiceError>>()?;
    Ok(pb::ListTasksResponse { tasks })
}

pub async fn delete_task(
    state: &AppState,
    name: &str,
) -> Result<pb::DeleteTaskResponse, ServiceError> {
    let key = name.to_owned();
    let removed = state
        .inspection
        .db(move |connection| crate::store::inspection::remove_task(connection, &key))
        .await?
        .ok_or_else(|| ServiceError::UnknownTask {
            name: name.to_owned(),
            version: 0,
        })?;
    tracing::info!(task = %name, "inspection task deleted");
    Ok(pb::DeleteTaskResponse {
        deleted: Some(task_info(&removed, &parse_stored(&removed)?)),
    })
}

/// A task ready to run: the stored version, the typed task with overrides applied, and the
/// templates it was checked against.
#[derive(Debug)]
pub(super) struct Prepared {
    stored: StoredTask,
    task: rovis_vision::inspect::Task,
    templates: super::Snapshot,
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
    let document = with_overrides(&parse_stored(&stored)?, &overrides)?;
    // Held from the template check to the store write, so a DeleteTemplate cannot remove a
    // template between this task's check and its storing.
    let _write = state.inspection.writes.lock().await;
    let templates = state.inspection.snapshot();
    let task = document.to_task(|name| templates.contains_key(name))?;
    Ok(Prepared {
        stored,
        task,
        templates,
    })
}

pub async fn inspect(
    state: &AppState,
    request: &pb::InspectRequest,
) -> Result<pb::InspectResponse, ServiceError> {
    let prepared =
        Arc::new(prepare(state, &request.task, request.version, &request.overrides).await?);
    let overlay = if request.return_overlay {
        Some(
            match pb::ImageEncoding::try_from(request.overlay_encoding) {
                Ok(pb::ImageEncoding::Unspecified | pb::ImageEncoding::Png) => ImageFormat::Png,
                Ok(pb::ImageEncoding::Jpeg) => ImageFormat::Jpeg {
                    quality: OVERLAY_JPEG_QUALITY,
                },
                _ => {
                    return Err(ServiceError::invalid(
                        "overlay_encoding",
                        "must be IMAGE_ENCODING_PNG or IMAGE_ENCODING_JPEG",
                    ));
                }
            },
        )
    } else {
        None
    };
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let options = RunOptions {
        origin: pb::InspectionOrigin::Inspect,
        overlay,
        trigger: None,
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
}

/// The steps' regions with their verdicts, to draw; labelled for the full overlay, bare for a
/// thumbnail (labels would cover it).
fn verdict_boxes(result: &rovis_vision::inspect::TaskResult, labelled: bool) -> Vec<VerdictBox> {
    result
        .steps
        .iter()
        // A fixture's region is its first template's, already drawn.
        .filter(|step| step.kind != "fixture")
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

/// Runs a prepared task on a source on the CPU pool, counts it in the metrics and keeps it in
/// the task's history.
pub(super) async fn run_inspection(
    state: &AppState,
    prepared: Arc<Prepared>,
    source: Arc<sources::SourceImage>,
    options: RunOptions,
) -> Result<pb::InspectResponse, ServiceError> {
    let started = Instant::now();
    let job_source = source.clone();
    let job = prepared.clone();
    let keep_history = state.inspection.history_per_task > 0;
    let overlay_format = options.overlay;
    let (steps, passed, overlay, thumbnail) = state
        .cpu
        .run(move || {
            let image = job_source.mat()?;
            check_size(&job, (image.cols(), image.rows()), "source")?;
            let lookup: HashMap<String, &rovis_vision::inspect::Template> = job
                .templates
                .iter()
                .map(|(name, entry)| (name.clone(), &entry.template))
                .collect();
            let result = rovis_vision::inspect::run(&job.task, image, &lookup)
                .map_err(|error| ServiceError::from_vision(error, "source"))?;
            let draw = |labelled: bool, width: i32, format: ImageFormat| {
                let picture = draw_verdicts(image, &verdict_boxes(&result, labelled), width)
                    .map_err(|error| ServiceError::vision_failure(error, "drawing the verdicts"))?;
                image_message(&picture, format)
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
                .map(|step| pb::InspectionStepResult {
                    name: step.name.clone(),
                    kind: step.kind.to_owned(),
                    passed: step.passed,
                    value: step.value.filter(|value| value.is_finite()),
                    reason: step.reason.clone(),
                    millis: step.millis,
                    decides: step.decides,
                    region: step.region.map(|region| {
                        convert::rect(
                            region & opencv::core::Rect::new(0, 0, image.cols(), image.rows()),
                        )
                    }),
                })
                .collect();
            Ok::<_, ServiceError>((steps, result.passed, overlay, thumbnail))
        })
        .await??;
    let seconds = started.elapsed().as_secs_f64();
    state
        .metrics
        .observe_inspection(&prepared.stored.name, passed, seconds);
    let (trigger_id, trigger_label) = options
        .trigger
        .map_or((0, String::new()), |trigger| (trigger.id, trigger.label));
    let mut response = pb::InspectResponse {
        task: prepared.stored.name.clone(),
        version: prepared.stored.version,
        passed,
        steps,
        overlay: None,
        millis: seconds * 1e3,
        frame_sequence: source.frame().map_or(0, |frame| frame.sequence),
        result_id: 0,
        origin: options.origin as i32,
        source: source.describe(),
        trigger_id,
        trigger_label,
        not_kept: false,
    };
    if let Some(thumbnail) = thumbnail {
        // A verdict is what the line waits for; a history that cannot be written (disk full)
        // must not take it away, nor end every monitor stream.
        match super::history::keep(state, &response, thumbnail).await {
            Ok(id) => response.result_id = id,
            Err(error) => {
                state
                    .inspection
                    .history_failures
                    .record(&state.metrics, &error);
                response.not_kept = true;
            }
        }
    }
    if let Some(mqtt) = &state.mqtt {
        mqtt.publish_result(&response);
    }
    state.inspection.results.publish(&response);
    response.overlay = overlay;
    Ok(response)
}
