//! Inspection templates (the PNG, where it was cut, its hash) and inspection tasks with their
//! version history (each stored document is one row; versions count up per task).

use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{Connection, OptionalExtension, Row, params};

use super::StoreError;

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

#[derive(Debug, Clone, PartialEq)]
pub struct StoredTask {
    pub name: String,
    pub version: u32,
    pub document: String,
    pub created_at_ms: i64,
}

fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_millis() as i64)
}

const TEMPLATE_COLUMNS: &str = "name, description, image_png, x, y, width, height, source_width, source_height, sha256, created_at_ms";

fn template_from(row: &Row<'_>) -> rusqlite::Result<StoredTemplate> {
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

/// Inserts a template; `Ok(None)` when the name is taken (nothing changes then).
pub fn add_template(
    connection: &mut Connection,
    template: &StoredTemplate,
) -> Result<Option<StoredTemplate>, StoreError> {
    let created_at_ms = now_ms();
    let transaction = connection.transaction()?;
    let [x, y, width, height] = template.rect;
    let [source_width, source_height] = template.source_size;
    let inserted = transaction.execute(
        &format!(
            "INSERT INTO inspection_template ({TEMPLATE_COLUMNS})
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11) ON CONFLICT (name) DO NOTHING"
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
            created_at_ms
        ],
    )?;
    if inserted == 0 {
        return Ok(None);
    }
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
) -> Result<Option<StoredTemplate>, StoreError> {
    super::take(
        connection,
        &format!("SELECT {TEMPLATE_COLUMNS} FROM inspection_template WHERE name = ?1"),
        "DELETE FROM inspection_template WHERE name = ?1",
        name,
        template_from,
    )
}

/// The latest version of one task.
const LATEST_TASK: &str = "SELECT name, version, document, created_at_ms FROM inspection_task
     WHERE name = ?1 ORDER BY version DESC LIMIT 1";

fn task_from(row: &Row<'_>) -> rusqlite::Result<StoredTask> {
    Ok(StoredTask {
        name: row.get(0)?,
        version: row.get(1)?,
        document: row.get(2)?,
        created_at_ms: row.get(3)?,
    })
}

/// Stores `document` as the task's next version, or returns the latest unchanged when it is
/// the same document (`false`). One transaction: a version is there completely or not at all.
pub fn put_task(
    connection: &mut Connection,
    name: &str,
    document: &str,
) -> Result<(StoredTask, bool), StoreError> {
    let transaction = connection.transaction()?;
    let latest = transaction
        .query_row(LATEST_TASK, [name], task_from)
        .optional()?;
    if let Some(latest) = latest.as_ref().filter(|latest| latest.document == document) {
        return Ok((latest.clone(), false));
    }
    let stored = StoredTask {
        name: name.to_owned(),
        version: latest.map_or(1, |latest| latest.version + 1),
        document: document.to_owned(),
        created_at_ms: now_ms(),
    };
    transaction.execute(
        "INSERT INTO inspection_task (name, version, document, created_at_ms) VALUES (?1, ?2, ?3, ?4)",
        params![stored.name, stored.version, stored.document, stored.created_at_ms],
    )?;
    transaction.commit()?;
    Ok((stored, true))
}

/// One version (0: the latest) and every version number of the task, oldest first.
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
    let wanted = match (version, versions.last()) {
        (_, None) => return Ok(None),
        (0, Some(latest)) => *latest,
        (version, _) => version,
    };
    let found = connection
        .query_row(
            "SELECT name, version, document, created_at_ms FROM inspection_task
             WHERE name = ?1 AND version = ?2",
            params![name, wanted],
            task_from,
        )
        .optional()?;
    Ok(found.map(|task| (task, versions)))
}

/// The latest version of every task, by name.
pub fn latest_tasks(connection: &Connection) -> Result<Vec<StoredTask>, StoreError> {
    let mut statement = connection.prepare(
        "SELECT t.name, t.version, t.document, t.created_at_ms FROM inspection_task t
         JOIN (SELECT name, MAX(version) AS version FROM inspection_task GROUP BY name) latest
         ON t.name = latest.name AND t.version = latest.version ORDER BY t.name",
    )?;
    let rows = statement.query_map([], task_from)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// Removes every version of a task; returns the latest, or `None` when there was none.
pub fn remove_task(
    connection: &mut Connection,
    name: &str,
) -> Result<Option<StoredTask>, StoreError> {
    super::take(
        connection,
        LATEST_TASK,
        "DELETE FROM inspection_task WHERE name = ?1",
        name,
        task_from,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Store;

    #[test]
    fn task_versions_count_up_an_unchanged_document_is_not_a_new_version_and_all_survive_reopening()
    {
        let directory = tempfile::tempdir().unwrap();
        {
            let store = Store::open(directory.path()).unwrap();
            let (first, changed) = store.with(|c| put_task(c, "screw", "a")).unwrap();
            assert_eq!((first.version, changed), (1, true));
            let (same, changed) = store.with(|c| put_task(c, "screw", "a")).unwrap();
            assert_eq!((same.version, changed), (1, false));
            let (second, _) = store.with(|c| put_task(c, "screw", "b")).unwrap();
            assert_eq!(second.version, 2);
            store.with(|c| put_task(c, "housing", "h")).unwrap();
        }
        let store = Store::open(directory.path()).unwrap();
        let (latest, versions) = store.with(|c| task(c, "screw", 0)).unwrap().unwrap();
        assert_eq!((latest.document.as_str(), versions), ("b", vec![1, 2]));
        let (old, _) = store.with(|c| task(c, "screw", 1)).unwrap().unwrap();
        assert_eq!(old.document, "a");
        assert_eq!(store.with(|c| task(c, "screw", 7)).unwrap(), None);
        let names: Vec<String> = store
            .with(|c| latest_tasks(c))
            .unwrap()
            .into_iter()
            .map(|task| format!("{}@{}", task.name, task.version))
            .collect();
        assert_eq!(names, ["housing@1", "screw@2"]);
        assert_eq!(
            store
                .with(|c| remove_task(c, "screw"))
                .unwrap()
                .unwrap()
                .version,
            2
        );
        assert_eq!(store.with(|c| task(c, "screw", 0)).unwrap(), None);
    }
}
