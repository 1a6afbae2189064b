//! The replay archive's records: a production result as answered, the exact document and
//! template contents its version ran with (kept by content hash, shared between records, so a
//! template re-cut or deleted later changes no replay), the build and settings it ran under,
//! and the name of its frame's file. The frames themselves are PNG files beside the database
//! (`archive/<result id>.png`): tens of megabytes each, they stay out of the database's pages
//! and its write lock. A record is written after its file and removed before it, so a crash
//! leaves at most an orphan file, which [`orphans`] finds at the next start.
//!
//! The archive's size is bounded: [`add`] drops the oldest records until the new one fits.
//! Deleting records on request is audited; eviction by the quota is the archive working as
//! configured, and never touches the audit trail.

use std::collections::BTreeMap;

use rusqlite::{Connection, OptionalExtension, Row, params};

use super::StoreError;
use super::audit::{self, Actor, Change};
use super::inspection::StoredTemplate;

/// The archive's folder in the data directory.
pub const FOLDER: &str = "archive";

/// One archived result.
#[derive(Debug, Clone, PartialEq)]
pub struct ArchivedResult {
    /// The history's result id.
    pub result_id: i64,
    pub task: String,
    pub version: u32,
    pub passed: bool,
    pub inspected_at_ms: i64,
    /// `InspectResponse` as answered, without the overlay.
    pub response: Vec<u8>,
    /// sha256 of the task document the version ran.
    pub document_sha256: String,
    /// Each template the version named: name → sha256 of the content it ran with.
    pub template_hashes: BTreeMap<String, String>,
    /// The frame's file name in the archive folder.
    pub frame_file: String,
    pub frame_bytes: u64,
    /// sha256 of the frame's PNG, checked before a replay.
    pub frame_sha256: String,
    pub width: u32,
    pub height: u32,
    /// rovisd's version and OpenCV's.
    pub build: String,
    /// What besides the inputs could change a result: OpenCV's threads, the CPU features its
    /// kernels dispatch on.
    pub settings: String,
    pub archived_at_ms: i64,
    /// The part's label its trigger gave (a serial number), empty when none.
    pub label: String,
}

/// What a new record brings along: the content its hashes name.
#[derive(Debug, Clone)]
pub struct Pinned {
    pub document: String,
    pub templates: Vec<StoredTemplate>,
}

const COLUMNS: &str = "result_id, task, version, passed, inspected_at_ms, response, document_sha256, template_hashes, frame_file, frame_bytes, frame_sha256, width, height, build, settings, archived_at_ms, label";

fn from_row(row: &Row<'_>) -> rusqlite::Result<ArchivedResult> {
    let hashes: String = row.get(7)?;
    Ok(ArchivedResult {
        result_id: row.get(0)?,
        task: row.get(1)?,
        version: row.get(2)?,
        passed: row.get(3)?,
        inspected_at_ms: row.get(4)?,
        response: row.get(5)?,
        document_sha256: row.get(6)?,
        template_hashes: serde_json::from_str(&hashes).map_err(|error| {
            rusqlite::Error::FromSqlConversionFailure(7, rusqlite::types::Type::Text, error.into())
        })?,
        frame_file: row.get(8)?,
        frame_bytes: row.get::<_, i64>(9)? as u64,
        frame_sha256: row.get(10)?,
        width: row.get(11)?,
        height: row.get(12)?,
        build: row.get(13)?,
        settings: row.get(14)?,
        archived_at_ms: row.get(15)?,
        label: row.get(16)?,
    })
}

/// What [`add`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Added {
    /// Whether the record was stored (not when it alone is larger than the quota).
    pub stored: bool,
    /// The frame files of the records evicted to make room: delete them after this returns.
    pub evicted: Vec<String>,
}

/// The bytes a record counts against the quota: its frame and its answer.
fn cost(record: &ArchivedResult) -> u64 {
    record.frame_bytes + record.response.len() as u64
}

/// Stores a record with its pinned document and templates and evicts the oldest records
/// until the archive holds at most `max_bytes`; one transaction.
pub fn add(
    connection: &mut Connection,
    record: &ArchivedResult,
    pinned: &Pinned,
    max_bytes: u64,
) -> Result<Added, StoreError> {
    if cost(record) > max_bytes {
        return Ok(Added::default());
    }
    let transaction = connection.transaction()?;
    transaction.execute(
        "INSERT OR IGNORE INTO archive_document (sha256, document) VALUES (?1, ?2)",
        params![record.document_sha256, pinned.document],
    )?;
    for template in &pinned.templates {
        super::inspection::insert_template(
            &transaction,
            "archive_template",
            "ON CONFLICT (sha256) DO NOTHING",
            template,
        )?;
    }
    let hashes = serde_json::to_string(&record.template_hashes)
        .map_err(|error| StoreError::Task(error.to_string()))?;
    transaction.execute(
        &format!(
            "INSERT INTO archive_record ({COLUMNS}) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17)"
        ),
        params![
            record.result_id,
            record.task,
            record.version,
            record.passed,
            record.inspected_at_ms,
            record.response,
            record.document_sha256,
            hashes,
            record.frame_file,
            record.frame_bytes as i64,
            record.frame_sha256,
            record.width,
            record.height,
            record.build,
            record.settings,
            record.archived_at_ms,
            record.label
        ],
    )?;
    let mut evicted = Vec::new();
    let mut held = bytes(&transaction)?;
    while held > max_bytes {
        let Some((id, file, freed)) = transaction
            .query_row(
                "SELECT result_id, frame_file, frame_bytes + length(response) FROM archive_record
                 WHERE result_id != ?1 ORDER BY result_id LIMIT 1",
                [record.result_id],
                |row| {
                    Ok((
                        row.get::<_, i64>(0)?,
                        row.get::<_, String>(1)?,
                        row.get::<_, i64>(2)?,
                    ))
                },
            )
            .optional()?
        else {
            break;
        };
        transaction.execute("DELETE FROM archive_record WHERE result_id = ?1", [id])?;
        evicted.push(file);
        held = held.saturating_sub(freed as u64);
    }
    drop_unreferenced(&transaction)?;
    transaction.commit()?;
    Ok(Added {
        stored: true,
        evicted,
    })
}

/// The bytes the archive's records count.
pub fn bytes(connection: &Connection) -> Result<u64, StoreError> {
    let held: i64 = connection.query_row(
        "SELECT COALESCE(SUM(frame_bytes + length(response)), 0) FROM archive_record",
        [],
        |row| row.get(0),
    )?;
    Ok(held as u64)
}

/// Documents and templates no record names any more.
fn drop_unreferenced(connection: &Connection) -> Result<(), StoreError> {
    connection.execute(
        "DELETE FROM archive_document WHERE sha256 NOT IN (SELECT document_sha256 FROM archive_record)",
        [],
    )?;
    connection.execute(
        "DELETE FROM archive_template WHERE sha256 NOT IN
         (SELECT value FROM archive_record, json_each(archive_record.template_hashes))",
        [],
    )?;
    Ok(())
}

pub fn get(connection: &Connection, result_id: i64) -> Result<Option<ArchivedResult>, StoreError> {
    Ok(connection
        .query_row(
            &format!("SELECT {COLUMNS} FROM archive_record WHERE result_id = ?1"),
            [result_id],
            from_row,
        )
        .optional()?)
}

/// The content a record pinned: its document and its templates by name.
pub fn pinned(connection: &Connection, record: &ArchivedResult) -> Result<Pinned, StoreError> {
    let document: String = connection.query_row(
        "SELECT document FROM archive_document WHERE sha256 = ?1",
        [&record.document_sha256],
        |row| row.get(0),
    )?;
    let mut templates = Vec::new();
    for (name, sha256) in &record.template_hashes {
        let mut template = connection.query_row(
            &format!(
                "SELECT {} FROM archive_template WHERE sha256 = ?1",
                super::inspection::TEMPLATE_COLUMNS
            ),
            [sha256],
            super::inspection::template_from,
        )?;
        // One content may have been cut under two names; the record knows which it used.
        template.name = name.clone();
        templates.push(template);
    }
    Ok(Pinned {
        document,
        templates,
    })
}

/// Which records to list.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Query {
    /// Empty: every task's.
    pub task: String,
    pub limit: u32,
    /// Only records older than this result id (paging); `None`: from the newest.
    pub before_id: Option<i64>,
    /// `Some(false)`: failed only; `Some(true)`: passed only.
    pub passed: Option<bool>,
    /// Skipped from the newest (OPC UA's StartIndex).
    pub offset: u32,
    /// Only the part with this label (OPC UA's PartId); empty: any.
    pub label: String,
}

/// Records newest first, and how many match in all.
pub fn list(
    connection: &Connection,
    query: &Query,
) -> Result<(Vec<ArchivedResult>, u32), StoreError> {
    let filter = "(:task = '' OR task = :task) AND result_id < :before
        AND (:passed IS NULL OR passed = :passed) AND (:label = '' OR label = :label)";
    let before = query.before_id.unwrap_or(i64::MAX);
    let matching = rusqlite::named_params! {
        ":task": query.task,
        ":before": before,
        ":passed": query.passed,
        ":label": query.label,
    };
    let mut statement = connection.prepare(&format!(
        "SELECT {COLUMNS} FROM archive_record WHERE {filter}
         ORDER BY result_id DESC LIMIT :limit OFFSET :offset"
    ))?;
    let mut paged = matching.to_vec();
    paged.extend_from_slice(rusqlite::named_params! {
        ":limit": query.limit,
        ":offset": query.offset,
    });
    let records = statement
        .query_map(paged.as_slice(), from_row)?
        .collect::<Result<_, _>>()?;
    let total: u32 = connection.query_row(
        &format!("SELECT COUNT(*) FROM archive_record WHERE {filter}"),
        matching,
        |row| row.get(0),
    )?;
    Ok((records, total))
}

/// Deletes a task's records (every task's for an empty name) up to `up_to_id` (0: all), with
/// one audit row; returns the frame files to delete, none when nothing matched (and then
/// nothing is written).
pub fn remove(
    connection: &mut Connection,
    task: &str,
    up_to_id: i64,
    actor: &Actor,
) -> Result<Vec<String>, StoreError> {
    let transaction = connection.transaction()?;
    let filter = "(?1 = '' OR task = ?1) AND (?2 = 0 OR result_id <= ?2)";
    let (files, digest) = {
        let mut statement = transaction.prepare(&format!(
            "SELECT frame_file, frame_sha256 FROM archive_record WHERE {filter} ORDER BY result_id"
        ))?;
        let rows: Vec<(String, String)> = statement
            .query_map(params![task, up_to_id], |row| {
                Ok((row.get(0)?, row.get(1)?))
            })?
            .collect::<Result<_, _>>()?;
        let digest = audit::sha256_hex(
            rows.iter()
                .map(|(_, sha)| sha.as_str())
                .collect::<Vec<_>>()
                .join("\n")
                .as_bytes(),
        );
        (
            rows.into_iter().map(|(file, _)| file).collect::<Vec<_>>(),
            digest,
        )
    };
    if files.is_empty() {
        return Ok(files);
    }
    transaction.execute(
        &format!("DELETE FROM archive_record WHERE {filter}"),
        params![task, up_to_id],
    )?;
    drop_unreferenced(&transaction)?;
    let whose = if task.is_empty() {
        "every task".to_owned()
    } else {
        format!("task {task}")
    };
    let upto = if up_to_id == 0 {
        String::new()
    } else {
        format!(" up to result {up_to_id}")
    };
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "DeleteArchivedResults",
            subject: format!("{} archived result(s) of {whose}{upto}", files.len()),
            before: digest,
            after: String::new(),
        },
    )?;
    transaction.commit()?;
    Ok(files)
}

/// Of the files in the archive folder, those no record names: left by a crash between a
/// file's write and its record's, or between a record's removal and its file's.
pub fn orphans(connection: &Connection, files: &[String]) -> Result<Vec<String>, StoreError> {
    let mut statement = connection.prepare("SELECT 1 FROM archive_record WHERE frame_file = ?1")?;
    let mut orphans = Vec::new();
    for file in files {
        if !statement.exists([file])? {
            orphans.push(file.clone());
        }
    }
    Ok(orphans)
}

#[cfg(test)]
mod tests;
