//! Golden sets: per task, images (kept as PNG, lossless) with the verdict each must get. The
//! activation gate runs a version over them before it may become the one the line runs.
//! Every write leaves its audit record in the same transaction.

use rusqlite::{Connection, OptionalExtension, Row, params};

use super::StoreError;
use super::audit::{self, Actor, Change};

#[derive(Debug, Clone, PartialEq)]
pub struct GoldenImage {
    pub task: String,
    pub name: String,
    pub image_png: Vec<u8>,
    pub width: u32,
    pub height: u32,
    pub expected_passed: bool,
    /// sha256 of the PNG.
    pub sha256: String,
    pub created_at_ms: i64,
    /// Values its steps must measure (any version the gate judges), each within a tolerance.
    pub expected_steps: Vec<ExpectedStep>,
}

/// A value a step must measure on a golden image: `value` ± `tolerance`, in the step's unit.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExpectedStep {
    pub step: String,
    pub value: f64,
    pub tolerance: f64,
}

const COLUMNS: &str =
    "task, name, image_png, width, height, expected_passed, sha256, created_at_ms, expected_steps";
/// Every column but the image, for listings.
const LISTED: &str =
    "task, name, x'', width, height, expected_passed, sha256, created_at_ms, expected_steps";

fn from_row(row: &Row<'_>) -> rusqlite::Result<GoldenImage> {
    Ok(GoldenImage {
        task: row.get(0)?,
        name: row.get(1)?,
        image_png: row.get(2)?,
        width: row.get(3)?,
        height: row.get(4)?,
        expected_passed: row.get(5)?,
        sha256: row.get(6)?,
        created_at_ms: row.get(7)?,
        expected_steps: serde_json::from_str(&row.get::<_, String>(8)?).map_err(|error| {
            rusqlite::Error::FromSqlConversionFailure(8, rusqlite::types::Type::Text, error.into())
        })?,
    })
}

/// Stores (or replaces) a golden image; `None`, storing nothing, when the task holds `most`
/// images already and this is a new name. Counted in the insert's transaction.
pub fn put(
    connection: &mut Connection,
    image: &GoldenImage,
    most: u32,
    actor: &Actor,
) -> Result<Option<GoldenImage>, StoreError> {
    let transaction = connection.transaction()?;
    let before: Option<String> = transaction
        .query_row(
            "SELECT sha256 FROM golden_image WHERE task = ?1 AND name = ?2",
            params![image.task, image.name],
            |row| row.get(0),
        )
        .optional()?;
    if before.is_none() {
        let held: u32 = transaction.query_row(
            "SELECT COUNT(*) FROM golden_image WHERE task = ?1",
            [&image.task],
            |row| row.get(0),
        )?;
        if held >= most {
            return Ok(None);
        }
    }
    let created_at_ms = super::inspection::now_ms();
    transaction.execute(
        &format!(
            "INSERT INTO golden_image ({COLUMNS}) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)
             ON CONFLICT (task, name) DO UPDATE SET image_png = excluded.image_png,
                 width = excluded.width, height = excluded.height,
                 expected_passed = excluded.expected_passed, sha256 = excluded.sha256,
                 created_at_ms = excluded.created_at_ms,
                 expected_steps = excluded.expected_steps"
        ),
        params![
            image.task,
            image.name,
            image.image_png,
            image.width,
            image.height,
            image.expected_passed,
            image.sha256,
            created_at_ms,
            serde_json::to_string(&image.expected_steps)
                .map_err(|error| StoreError::Task(error.to_string()))?
        ],
    )?;
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "PutGoldenImage",
            subject: format!(
                "golden image {} of task {} (expected to {}{})",
                image.name,
                image.task,
                if image.expected_passed {
                    "pass"
                } else {
                    "fail"
                },
                image
                    .expected_steps
                    .iter()
                    .map(|expected| format!(
                        ", {} {} ± {}",
                        expected.step, expected.value, expected.tolerance
                    ))
                    .collect::<String>()
            ),
            before: before.unwrap_or_default(),
            after: image.sha256.clone(),
        },
    )?;
    transaction.commit()?;
    Ok(Some(GoldenImage {
        created_at_ms,
        ..image.clone()
    }))
}

/// The task's golden images by name, without their pixels (`image_png` empty).
pub fn list(connection: &Connection, task: &str) -> Result<Vec<GoldenImage>, StoreError> {
    let mut statement = connection.prepare(&format!(
        "SELECT {LISTED} FROM golden_image WHERE task = ?1 ORDER BY name"
    ))?;
    let rows = statement.query_map([task], from_row)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// One golden image with its pixels.
pub fn get(
    connection: &Connection,
    task: &str,
    name: &str,
) -> Result<Option<GoldenImage>, StoreError> {
    Ok(connection
        .query_row(
            &format!("SELECT {COLUMNS} FROM golden_image WHERE task = ?1 AND name = ?2"),
            params![task, name],
            from_row,
        )
        .optional()?)
}

/// Removes a golden image; `None` when there was none of that name.
pub fn remove(
    connection: &mut Connection,
    task: &str,
    name: &str,
    actor: &Actor,
) -> Result<Option<GoldenImage>, StoreError> {
    let transaction = connection.transaction()?;
    let found = transaction
        .query_row(
            &format!("SELECT {LISTED} FROM golden_image WHERE task = ?1 AND name = ?2"),
            params![task, name],
            from_row,
        )
        .optional()?;
    if let Some(image) = &found {
        transaction.execute(
            "DELETE FROM golden_image WHERE task = ?1 AND name = ?2",
            params![task, name],
        )?;
        audit::append(
            &transaction,
            actor,
            &Change {
                operation: "DeleteGoldenImage",
                subject: format!("golden image {name} of task {task}"),
                before: image.sha256.clone(),
                after: String::new(),
            },
        )?;
        transaction.commit()?;
    }
    Ok(found)
}
