//! Inspection templates (the PNG, where it was cut, its hash) and inspection tasks with their
//! version history (each stored document is one row; versions count up per task) and the one
//! active version per task that version 0 means.

use std::collections::BTreeMap;
use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{Connection, OptionalExtension, Row, params};

use super::StoreError;
use super::audit::{self, Actor, Change, sha256_hex};

#[derive(Debug, Clone, PartialEq)]
pub struct StoredTemplate {
    pub name: String,
    pub description: String,
    pub image_png: Vec<u8>,
    /// x, y, width, height in the source image.
    pub rect: [i32; 4],
    pub source_size: [i32; 2],
    pub sha256: String,
    pub created_at_ms: i64,
}

impl StoredTemplate {
    /// The template's size: what a step that works on it costs and may search.
    pub fn size(&self) -> opencv::core::Size {
        let [_, _, width, height] = self.rect;
        opencv::core::Size::new(width, height)
    }
}

/// One stored version of a task, with where its task stood when it was read.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredTask {
    pub name: String,
    pub version: u32,
    pub document: String,
    pub created_at_ms: i64,
    /// The task's active version: what inspections of version 0 run.
    pub active_version: u32,
    /// The task's newest stored version.
    pub latest_version: u32,
    /// The sha256 of each template this version names, as it was when the version was
    /// stored: what it must run with, whatever is stored under those names later.
    pub template_hashes: BTreeMap<String, String>,
}

/// Milliseconds since the Unix epoch, as the store writes them.
pub(crate) fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_millis() as i64)
}

pub(crate) const TEMPLATE_COLUMNS: &str = "name, description, image_png, x, y, width, height, source_width, source_height, sha256, created_at_ms";

pub(crate) fn template_from(row: &Row<'_>) -> rusqlite::Result<StoredTemplate> {
    Ok(StoredTemplate {
        name: row.get(0)?,
        description: row.get(1)?,
        image_png: row.get(2)?,
        rect: [row.get(3)?, row.get(4)?, row.get(5)?, row.get(6)?],
        source_size: [row.get(7)?, row.get(8)?],
        sha256: row.get(9)?,
        created_at_ms: row.get(10)?,
    })
}

/// Inserts a template's row into `table` (the store's templates, or the archive's copies of
/// those results ran with, which share its columns), `conflict` saying what a clash does;
/// how many rows were inserted.
pub(crate) fn insert_template(
    connection: &Connection,
    table: &str,
    conflict: &str,
    template: &StoredTemplate,
) -> Result<usize, StoreError> {
    let [x, y, width, height] = template.rect;
    let [source_width, source_height] = template.source_size;
    Ok(connection.execute(
        &format!(
            "INSERT INTO {table} ({TEMPLATE_COLUMNS})
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11) {conflict}"
        ),
        params![
            template.name,
            template.description,
            template.image_png,
            x,
            y,
            width,
            height,
            source_width,
            source_height,
            template.sha256,
            template.created_at_ms
        ],
    )?)
}

/// Inserts a template; `Ok(None)` when the name is taken (nothing changes then).
pub fn add_template(
    connection: &mut Connection,
    template: &StoredTemplate,
    actor: &Actor,
) -> Result<Option<StoredTemplate>, StoreError> {
    let created_at_ms = now_ms();
    let transaction = connection.transaction()?;
    let inserted = insert_template(
        &transaction,
        "inspection_template",
        "ON CONFLICT (name) DO NOTHING",
        &StoredTemplate {
            created_at_ms,
            ..template.clone()
        },
    )?;
    if inserted == 0 {
        return Ok(None);
    }
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "CreateTemplate",
            subject: format!("template {}", template.name),
            before: String::new(),
            after: template.sha256.clone(),
        },
    )?;
    transaction.commit()?;
    Ok(Some(StoredTemplate {
        created_at_ms,
        ..template.clone()
    }))
}

pub fn templates(connection: &Connection) -> Result<Vec<StoredTemplate>, StoreError> {
    let mut statement = connection.prepare(&format!(
        "SELECT {TEMPLATE_COLUMNS} FROM inspection_template ORDER BY name"
    ))?;
    let rows = statement.query_map([], template_from)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

pub fn remove_template(
    connection: &mut Connection,
    name: &str,
    actor: &Actor,
) -> Result<Option<StoredTemplate>, StoreError> {
    super::take(
        connection,
        &format!("SELECT {TEMPLATE_COLUMNS} FROM inspection_template WHERE name = ?1"),
        "DELETE FROM inspection_template WHERE name = ?1",
        name,
        template_from,
        actor,
        |template| Change {
            operation: "DeleteTemplate",
            subject: format!("template {name}"),
            before: template.sha256.clone(),
            after: String::new(),
        },
    )
}

/// A task version's columns with its task's active and newest version.
const TASK_SELECT: &str = "SELECT t.name, t.version, t.document, t.created_at_ms, a.version,
         (SELECT MAX(version) FROM inspection_task l WHERE l.name = t.name), t.template_hashes
     FROM inspection_task t JOIN inspection_task_active a ON a.name = t.name";

fn task_from(row: &Row<'_>) -> rusqlite::Result<StoredTask> {
    Ok(StoredTask {
        name: row.get(0)?,
        version: row.get(1)?,
        document: row.get(2)?,
        created_at_ms: row.get(3)?,
        active_version: row.get(4)?,
        latest_version: row.get(5)?,
        template_hashes: hashes_from(6, &row.get::<_, String>(6)?)?,
    })
}

fn hashes_from(column: usize, text: &str) -> rusqlite::Result<BTreeMap<String, String>> {
    serde_json::from_str(text).map_err(|error| {
        rusqlite::Error::FromSqlConversionFailure(
            column,
            rusqlite::types::Type::Text,
            Box::new(error),
        )
    })
}

fn hashes_text(hashes: &BTreeMap<String, String>) -> Result<String, StoreError> {
    serde_json::to_string(hashes).map_err(|error| StoreError::Task(error.to_string()))
}

fn version_of(
    connection: &Connection,
    name: &str,
    version: u32,
) -> Result<Option<StoredTask>, StoreError> {
    Ok(connection
        .query_row(
            &format!("{TASK_SELECT} WHERE t.name = ?1 AND t.version = ?2"),
            params![name, version],
            task_from,
        )
        .optional()?)
}

fn latest_of(connection: &Connection, name: &str) -> Result<Option<StoredTask>, StoreError> {
    Ok(connection
        .query_row(
            &format!("{TASK_SELECT} WHERE t.name = ?1 ORDER BY t.version DESC LIMIT 1"),
            [name],
            task_from,
        )
        .optional()?)
}

/// Stores `document` as the task's next version unless it equals the latest (then returns
/// the latest and `false`). A new task's first version is its active one; a later version
/// waits for [`activate_task`]. Versions older than the newest `keep` are deleted in the same
/// transaction, except the active one: a version is there completely or not at all, and
/// what the line runs is never pruned.
pub fn put_task(
    connection: &mut Connection,
    name: &str,
    document: &str,
    template_hashes: &BTreeMap<String, String>,
    keep: u32,
    actor: &Actor,
) -> Result<(StoredTask, bool), StoreError> {
    let transaction = connection.transaction()?;
    let latest = latest_of(&transaction, name)?;
    if let Some(latest) = latest.as_ref().filter(|latest| latest.document == document) {
        return Ok((latest.clone(), false));
    }
    let version = latest.as_ref().map_or(1, |latest| latest.version + 1);
    let created_at_ms = now_ms();
    transaction.execute(
        "INSERT INTO inspection_task (name, version, document, created_at_ms, template_hashes)
         VALUES (?1, ?2, ?3, ?4, ?5)",
        params![
            name,
            version,
            document,
            created_at_ms,
            hashes_text(template_hashes)?
        ],
    )?;
    if latest.is_none() {
        transaction.execute(
            "INSERT INTO inspection_task_active (name, version, activated_at_ms) VALUES (?1, ?2, ?3)",
            params![name, version, created_at_ms],
        )?;
    }
    let oldest_kept = version.saturating_sub(keep.max(1)) + 1;
    let pruned = transaction.execute(
        "DELETE FROM inspection_task WHERE name = ?1 AND version < ?2
         AND version <> (SELECT version FROM inspection_task_active WHERE name = ?1)",
        params![name, oldest_kept],
    )?;
    let mut subject = format!("task {name} version {version}");
    if latest.is_none() {
        subject.push_str(" (new task, active)");
    }
    if pruned > 0 {
        subject.push_str(&format!(", {pruned} old version(s) pruned"));
    }
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "PutTask",
            subject,
            before: latest
                .as_ref()
                .map_or_else(String::new, |latest| sha256_hex(latest.document.as_bytes())),
            after: sha256_hex(document.as_bytes()),
        },
    )?;
    transaction.commit()?;
    let stored = StoredTask {
        name: name.to_owned(),
        version,
        document: document.to_owned(),
        created_at_ms,
        active_version: latest.map_or(version, |latest| latest.active_version),
        latest_version: version,
        template_hashes: template_hashes.clone(),
    };
    Ok((stored, true))
}

/// Makes `version` the task's active one; the version as now stored and the version that was
/// active before, or `None` when the task has no such version (nothing changes then).
pub fn activate_task(
    connection: &mut Connection,
    name: &str,
    version: u32,
    note: &str,
    actor: &Actor,
) -> Result<Option<(StoredTask, u32)>, StoreError> {
    let transaction = connection.transaction()?;
    let Some(before) = version_of(&transaction, name, version)? else {
        return Ok(None);
    };
    let previous = before.active_version;
    let was_active = version_of(&transaction, name, previous)?;
    transaction.execute(
        "UPDATE inspection_task_active SET version = ?2, activated_at_ms = ?3 WHERE name = ?1",
        params![name, version, now_ms()],
    )?;
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "ActivateTask",
            subject: if note.is_empty() {
                format!("task {name} active version {previous} -> {version}")
            } else {
                format!("task {name} active version {previous} -> {version} ({note})")
            },
            before: was_active
                .map_or_else(String::new, |task| sha256_hex(task.document.as_bytes())),
            after: sha256_hex(before.document.as_bytes()),
        },
    )?;
    transaction.commit()?;
    Ok(Some((
        StoredTask {
            active_version: version,
            ..before
        },
        previous,
    )))
}

/// Whether a task of another name than `name` could be stored with at most `most` tasks: true
/// when `name` is stored already or fewer than `most` are.
pub fn task_fits(connection: &Connection, name: &str, most: u32) -> Result<bool, StoreError> {
    let (known, count): (bool, u32) = connection.query_row(
        "SELECT EXISTS(SELECT 1 FROM inspection_task WHERE name = ?1),
                (SELECT COUNT(DISTINCT name) FROM inspection_task)",
        [name],
        |row| Ok((row.get(0)?, row.get(1)?)),
    )?;
    Ok(known || count < most)
}

/// One version (0: the active one) and every version number of the task, oldest first.
pub fn task(
    connection: &Connection,
    name: &str,
    version: u32,
) -> Result<Option<(StoredTask, Vec<u32>)>, StoreError> {
    let mut statement = connection
        .prepare("SELECT version FROM inspection_task WHERE name = ?1 ORDER BY version")?;
    let versions: Vec<u32> = statement
        .query_map([name], |row| row.get(0))?
        .collect::<Result<_, _>>()?;
    if versions.is_empty() {
        return Ok(None);
    }
    let found = if version == 0 {
        connection
            .query_row(
                &format!("{TASK_SELECT} WHERE t.name = ?1 AND t.version = a.version"),
                [name],
                task_from,
            )
            .optional()?
    } else {
        version_of(connection, name, version)?
    };
    Ok(found.map(|task| (task, versions)))
}

/// The active version of every task, by name.
pub fn active_tasks(connection: &Connection) -> Result<Vec<StoredTask>, StoreError> {
    let mut statement = connection.prepare(&format!(
        "{TASK_SELECT} WHERE t.version = a.version ORDER BY t.name"
    ))?;
    let rows = statement.query_map([], task_from)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// Pins the versions stored before template hashes were kept ('{}') to `pins_of(document)`,
/// the templates they run with now; how many were pinned. A version naming no template keeps
/// its empty pins.
pub fn pin_unpinned(
    connection: &mut Connection,
    pins_of: impl Fn(&str) -> BTreeMap<String, String>,
    actor: &Actor,
) -> Result<usize, StoreError> {
    let transaction = connection.transaction()?;
    let unpinned: Vec<(String, u32, String)> = transaction
        .prepare(
            "SELECT name, version, document FROM inspection_task WHERE template_hashes = '{}'",
        )?
        .query_map([], |row| Ok((row.get(0)?, row.get(1)?, row.get(2)?)))?
        .collect::<Result<_, _>>()?;
    let mut pinned = 0;
    for (name, version, document) in unpinned {
        let pins = pins_of(&document);
        if pins.is_empty() {
            continue;
        }
        let pins = hashes_text(&pins)?;
        transaction.execute(
            "UPDATE inspection_task SET template_hashes = ?3 WHERE name = ?1 AND version = ?2",
            params![name, version, pins],
        )?;
        audit::append(
            &transaction,
            actor,
            &Change {
                operation: "PinTemplates",
                subject: format!("task {name} version {version} pinned to {pins}"),
                before: sha256_hex(b"{}"),
                after: sha256_hex(pins.as_bytes()),
            },
        )?;
        pinned += 1;
    }
    transaction.commit()?;
    Ok(pinned)
}

/// Every kept version of every task, by name and version.
pub fn task_versions(connection: &Connection) -> Result<Vec<StoredTask>, StoreError> {
    let mut statement = connection.prepare(&format!("{TASK_SELECT} ORDER BY t.name, t.version"))?;
    let rows = statement.query_map([], task_from)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// Deletes every version of the task and its kept results, in one transaction (a task
/// created again under the name starts with an empty history); returns the latest version as
/// it was, or `None` when there was none.
pub fn remove_task(
    connection: &mut Connection,
    name: &str,
    actor: &Actor,
) -> Result<Option<StoredTask>, StoreError> {
    let transaction = connection.transaction()?;
    let taken = latest_of(&transaction, name)?;
    if let Some(latest) = &taken {
        let versions =
            transaction.execute("DELETE FROM inspection_task WHERE name = ?1", [name])?;
        let results =
            transaction.execute("DELETE FROM inspection_result WHERE task = ?1", [name])?;
        let golden = transaction.execute("DELETE FROM golden_image WHERE task = ?1", [name])?;
        audit::append(
            &transaction,
            actor,
            &Change {
                operation: "DeleteTask",
                subject: format!(
                    "task {name}: {versions} version(s) up to {}, {results} result(s), \
                     {golden} golden image(s)",
                    latest.version
                ),
                before: sha256_hex(latest.document.as_bytes()),
                after: String::new(),
            },
        )?;
        transaction.commit()?;
    }
    Ok(taken)
}

mod results;

pub use results::{ResultQuery, StoredResult, add_result, result, results};

#[cfg(test)]
mod tests;
