//! The history: each task's recent production results, the answer as sent and a thumbnail,
//! bounded per task and gone with the task.

use rusqlite::{Connection, OptionalExtension, Row, params};

use crate::store::StoreError;

/// One kept inspection result: the answer as sent and a small JPEG of the verdicts, both as
/// the protobuf messages the API sends (`InspectResponse` without the overlay, `Image`).
#[derive(Debug, Clone, PartialEq)]
pub struct StoredResult {
    pub id: i64,
    pub task: String,
    pub passed: bool,
    pub inspected_at_ms: i64,
    pub response: Vec<u8>,
    pub thumbnail: Vec<u8>,
}

/// Which kept results of a task to list.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ResultQuery {
    /// At most this many, newest first.
    pub limit: u32,
    pub failed_only: bool,
    /// Only results older than this id (paging); `None`: from the newest.
    pub before_id: Option<i64>,
}

/// Keeps a result and drops the task's oldest beyond `keep`, in one transaction; returns the
/// new result's id, or `None` when the task no longer exists (deleted while it ran: its
/// result must not become the history of a task created again under the name).
pub fn add_result(
    connection: &mut Connection,
    result: &StoredResult,
    keep: u32,
) -> Result<Option<i64>, StoreError> {
    let transaction = connection.transaction()?;
    let inserted = transaction.execute(
        "INSERT INTO inspection_result (task, passed, inspected_at_ms, response, thumbnail)
         SELECT ?1, ?2, ?3, ?4, ?5
         WHERE EXISTS (SELECT 1 FROM inspection_task WHERE name = ?1)",
        params![
            result.task,
            result.passed,
            result.inspected_at_ms,
            result.response,
            result.thumbnail
        ],
    )?;
    if inserted == 0 {
        return Ok(None);
    }
    let id = transaction.last_insert_rowid();
    transaction.execute(
        "DELETE FROM inspection_result WHERE task = ?1 AND id NOT IN
         (SELECT id FROM inspection_result WHERE task = ?1 ORDER BY id DESC LIMIT ?2)",
        params![result.task, keep],
    )?;
    transaction.commit()?;
    Ok(Some(id))
}

const RESULT_COLUMNS: &str = "id, task, passed, inspected_at_ms, response, thumbnail";

fn result_from(row: &Row<'_>) -> rusqlite::Result<StoredResult> {
    Ok(StoredResult {
        id: row.get(0)?,
        task: row.get(1)?,
        passed: row.get(2)?,
        inspected_at_ms: row.get(3)?,
        response: row.get(4)?,
        thumbnail: row.get(5)?,
    })
}

/// A task's kept results, newest first, and how many are kept in all and how many of those
/// passed.
pub fn results(
    connection: &Connection,
    task: &str,
    query: ResultQuery,
) -> Result<(Vec<StoredResult>, u32, u32), StoreError> {
    let mut statement = connection.prepare(&format!(
        "SELECT {RESULT_COLUMNS} FROM inspection_result
         WHERE task = ?1 AND id < ?2 AND (?3 = 0 OR passed = 0) ORDER BY id DESC LIMIT ?4"
    ))?;
    let rows = statement.query_map(
        params![
            task,
            query.before_id.unwrap_or(i64::MAX),
            query.failed_only,
            query.limit
        ],
        result_from,
    )?;
    let results = rows.collect::<Result<_, _>>()?;
    let (kept, passed): (u32, u32) = connection.query_row(
        "SELECT COUNT(*), COALESCE(SUM(passed), 0) FROM inspection_result WHERE task = ?1",
        [task],
        |row| Ok((row.get(0)?, row.get(1)?)),
    )?;
    Ok((results, kept, passed))
}

/// One kept result by id.
pub fn result(connection: &Connection, id: i64) -> Result<Option<StoredResult>, StoreError> {
    Ok(connection
        .query_row(
            &format!("SELECT {RESULT_COLUMNS} FROM inspection_result WHERE id = ?1"),
            [id],
            result_from,
        )
        .optional()?)
}
