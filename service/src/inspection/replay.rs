//! The replay archive over the API: ListArchivedResults, ReplayInspection (an archived result
//! run again on its frame, with what it ran with or another version, compared step by step),
//! DeleteArchivedResults; and an archived frame for a golden image.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use prost::Message;
use rovis_proto::rovis::v1 as pb;

use super::inspect::{Prepared, RunOptions, prepare, run_inspection};
use super::paging::{MAX_LIMIT, row_id};
use crate::cameras::sources::SourceImage;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;
use crate::store::archive::{self as stored, ArchivedResult, Query};
use crate::store::inspection::{StoredTask, StoredTemplate};

pub(super) fn decoded_response(
    record: &ArchivedResult,
) -> Result<pb::InspectResponse, ServiceError> {
    pb::InspectResponse::decode(record.response.as_slice()).map_err(|error| {
        ServiceError::Internal(format!(
            "archived result {} does not decode: {error}",
            record.result_id
        ))
    })
}

pub async fn list_archived_results(
    state: &AppState,
    request: &pb::ListArchivedResultsRequest,
) -> Result<pb::ListArchivedResultsResponse, ServiceError> {
    let filter = Query {
        task: request.task.clone(),
        limit: super::paging::limit(request.limit)?,
        before_id: (request.before_id > 0).then(|| row_id(request.before_id)),
        passed: request.failed_only.then_some(false),
        ..Query::default()
    };
    let (results, total) = filter_archived_results(state, filter).await?;
    let bytes = state
        .inspection
        .db(|connection| stored::bytes(connection))
        .await?;
    Ok(convert::archived_page(
        results,
        total,
        bytes,
        state.inspection.archive.max_bytes,
    ))
}

/// Archived results matching `filter`, newest first, and how many match in all (OPC UA's
/// GetResultListFiltered).
pub async fn filter_archived_results(
    state: &AppState,
    mut filter: Query,
) -> Result<(Vec<pb::ArchivedResult>, u32), ServiceError> {
    filter.limit = match filter.limit {
        0 => MAX_LIMIT,
        limit => limit.min(MAX_LIMIT),
    };
    let (records, total) = state
        .inspection
        .db(move |connection| stored::list(connection, &filter))
        .await?;
    let results = records
        .iter()
        .map(|record| Ok(convert::archived_result(record, decoded_response(record)?)))
        .collect::<Result<_, ServiceError>>()?;
    Ok((results, total))
}

/// A production result by id, and whether its frame is archived: from the archive, else from
/// the history (OPC UA's GetResultById).
pub async fn find_result(
    state: &AppState,
    id: u64,
) -> Result<(pb::InspectResponse, bool), ServiceError> {
    match record(state, id).await {
        Ok(record) => {
            let mut result = decoded_response(&record)?;
            result.result_id = id;
            Ok((result, true))
        }
        Err(ServiceError::UnknownArchivedResult { .. }) => {
            let kept = convert::kept_record(&super::history::kept_row(state, id).await?)?;
            Ok((kept.result.unwrap_or_default(), false))
        }
        Err(error) => Err(error),
    }
}

/// The archived record of `id`.
pub(super) async fn record(state: &AppState, id: u64) -> Result<ArchivedResult, ServiceError> {
    state
        .inspection
        .db(move |connection| stored::get(connection, row_id(id)))
        .await?
        .ok_or(ServiceError::UnknownArchivedResult { id })
}

/// An archived result's frame file as stored (the PNG of the pixels inspected), read and
/// checked against its hash on a CPU worker.
pub(super) async fn frame_png(
    state: &AppState,
    record: &ArchivedResult,
) -> Result<Vec<u8>, ServiceError> {
    let id = record.result_id as u64;
    let path = state.inspection.archive.frame_path(record).ok_or_else(|| {
        ServiceError::ArchivedFrameLost {
            id,
            reason: "this rovisd keeps no archive folder".into(),
        }
    })?;
    let expected = record.frame_sha256.clone();
    state
        .cpu
        .run(move || read_checked(id, &path, &expected))
        .await?
}

/// An archived result's frame, decoded on a CPU worker.
async fn frame(
    state: &AppState,
    record: &ArchivedResult,
) -> Result<opencv::core::Mat, ServiceError> {
    let id = record.result_id as u64;
    let png = frame_png(state, record).await?;
    state
        .cpu
        .run(move || {
            rovis_vision::encoding::decode(&png).map_err(|error| ServiceError::ArchivedFrameLost {
                id,
                reason: format!("the archived frame does not decode: {error}"),
            })
        })
        .await?
}

/// An archived frame's PNG as it is stored (checked against its hash), for people to look at.
pub async fn archived_frame_png(state: &AppState, id: u64) -> Result<Vec<u8>, ServiceError> {
    frame_png(state, &record(state, id).await?).await
}

/// A frame file's bytes, refused as lost when missing or not the archived file.
fn read_checked(id: u64, path: &Path, expected: &str) -> Result<Vec<u8>, ServiceError> {
    let lost = |reason: String| ServiceError::ArchivedFrameLost { id, reason };
    let png = std::fs::read(path).map_err(|error| lost(format!("{}: {error}", path.display())))?;
    if crate::store::audit::sha256_hex(&png) != expected {
        return Err(lost(format!(
            "{} is not the file archived (its sha256 differs)",
            path.display()
        )));
    }
    Ok(png)
}

/// The task as the record ran it: its archived document and templates, whatever the store
/// holds now under those names.
async fn as_archived(state: &AppState, record: &ArchivedResult) -> Result<Prepared, ServiceError> {
    let copy = record.clone();
    let pinned = state
        .inspection
        .db(move |connection| stored::pinned(connection, &copy))
        .await?;
    let stored = StoredTask {
        name: record.task.clone(),
        version: record.version,
        document: pinned.document,
        created_at_ms: 0,
        active_version: record.version,
        latest_version: record.version,
        template_hashes: record.template_hashes.clone(),
    };
    let templates: HashMap<String, Arc<StoredTemplate>> = pinned
        .templates
        .into_iter()
        .map(|template| (template.name.clone(), Arc::new(template)))
        .collect();
    let task = super::document::validated(super::tasks::parse_stored(&stored)?, |name| {
        templates.contains_key(name)
    })?;
    Ok(Prepared {
        stored,
        task,
        templates: Arc::new(templates),
        overridden: Vec::new(),
    })
}

pub async fn replay_inspection(
    state: &AppState,
    request: &pb::ReplayInspectionRequest,
) -> Result<pb::ReplayInspectionResponse, ServiceError> {
    let record = record(state, request.result_id).await?;
    let archived = decoded_response(&record)?;
    let prepared = if request.version == 0 {
        as_archived(state, &record).await?
    } else {
        prepare(state, &record.task, request.version, &[]).await?
    };
    let overlay = request
        .return_overlay
        .then(|| {
            convert::overlay_format(
                request.overlay_encoding,
                super::inspect::OVERLAY_JPEG_QUALITY,
            )
        })
        .transpose()?;
    let image = frame(state, &record).await?;
    let options = RunOptions {
        origin: pb::InspectionOrigin::Inspect,
        overlay,
        replay_of: Some(request.result_id),
        ..RunOptions::default()
    };
    let replayed = run_inspection(
        state,
        Arc::new(prepared),
        Arc::new(SourceImage::Uploaded(Arc::new(image))),
        options,
    )
    .await?;
    let differences = differences(&archived, &replayed);
    let mut environment_changes = Vec::new();
    for (what, then, now) in [
        ("build", &record.build, super::archive::build()),
        ("settings", &record.settings, super::archive::settings()),
    ] {
        if *then != now {
            environment_changes.push(format!(
                "{what}: archived under '{then}', replayed under '{now}'"
            ));
        }
    }
    Ok(convert::replay_answer(
        convert::archived_result(&record, archived),
        replayed,
        differences,
        environment_changes,
    ))
}

/// Every field of every step that came out otherwise, and the verdict; timings, ids and
/// timestamps are not compared.
pub(super) fn differences(
    archived: &pb::InspectResponse,
    replayed: &pb::InspectResponse,
) -> Vec<pb::StepDifference> {
    let mut found = Vec::new();
    let mut differ = |step: &str, field: &str, then: String, now: String| {
        if then != now {
            found.push(convert::step_difference(step, field, then, now));
        }
    };
    differ(
        "",
        "passed",
        archived.passed.to_string(),
        replayed.passed.to_string(),
    );
    let by_name =
        |steps: &[pb::InspectionStepResult]| -> HashMap<String, pb::InspectionStepResult> {
            steps
                .iter()
                .map(|step| (step.name.clone(), step.clone()))
                .collect()
        };
    let (then, now) = (by_name(&archived.steps), by_name(&replayed.steps));
    let names = archived
        .steps
        .iter()
        .chain(&replayed.steps)
        .map(|step| step.name.as_str());
    let mut seen = std::collections::HashSet::new();
    for name in names.filter(|name| seen.insert(*name)) {
        match (then.get(name), now.get(name)) {
            (Some(a), Some(b)) => {
                differ(name, "kind", a.kind.clone(), b.kind.clone());
                differ(name, "passed", a.passed.to_string(), b.passed.to_string());
                differ(
                    name,
                    "decides",
                    a.decides.to_string(),
                    b.decides.to_string(),
                );
                // Exact: the same build on the same frame computes the same bits.
                differ(
                    name,
                    "value",
                    format!("{:?}", a.value),
                    format!("{:?}", b.value),
                );
                differ(
                    name,
                    "margin",
                    format!("{:?}", a.margin),
                    format!("{:?}", b.margin),
                );
                differ(name, "reason", a.reason.clone(), b.reason.clone());
                differ(
                    name,
                    "region",
                    format!("{:?}", a.region),
                    format!("{:?}", b.region),
                );
            }
            (a, b) => differ(
                name,
                "present",
                a.is_some().to_string(),
                b.is_some().to_string(),
            ),
        }
    }
    found
}

pub async fn delete_archived_results(
    state: &AppState,
    request: &pb::DeleteArchivedResultsRequest,
) -> Result<pb::DeleteArchivedResultsResponse, ServiceError> {
    let (task, up_to) = (request.task.clone(), row_id(request.up_to_id));
    let actor = crate::runtime::gate::Caller::current().actor();
    let folder = state.inspection.archive.folder().map(Path::to_path_buf);
    let (deleted, held) = state
        .inspection
        .db(move |connection| {
            let files = stored::remove(connection, &task, up_to, &actor)?;
            // After the records' commit: a crash between leaves files the next start sweeps.
            if let Some(folder) = &folder {
                super::archive::remove_files(folder, &files);
            }
            Ok((files.len(), stored::bytes(connection)?))
        })
        .await?;
    state.inspection.archive.bytes_changed(held);
    tracing::info!(task = %request.task, up_to_id = request.up_to_id, deleted, "archived results deleted");
    Ok(convert::archived_deleted(deleted))
}
