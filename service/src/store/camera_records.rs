//! One camera's record replaced with its audit record in one transaction: the shape the
//! calibration, mount and head stores share (the text the audit hashes before and after, the
//! table's own upsert).

use rusqlite::{Connection, OptionalExtension, Transaction};

use super::StoreError;
use super::audit::{self, Actor, Change, sha256_hex};

/// What a replacement audits: the call, what it changed, the query of the record's audited
/// text by camera id (`?1`), and that text after.
pub(super) struct Replacement<'a> {
    pub operation: &'static str,
    pub subject: String,
    pub audited_text_sql: &'static str,
    pub camera_id: &'a str,
    pub after: &'a str,
}

/// Runs `write` (the table's upsert, given the transaction and the time in ms) and appends the
/// audit record, hashing the audited text before and after; all or nothing.
pub(super) fn replace(
    connection: &mut Connection,
    actor: &Actor,
    replacement: Replacement<'_>,
    write: impl FnOnce(&Transaction<'_>, i64) -> rusqlite::Result<usize>,
) -> Result<(), StoreError> {
    let created_at_ms = super::inspection::now_ms();
    let transaction = connection.transaction()?;
    let before: Option<String> = transaction
        .query_row(
            replacement.audited_text_sql,
            [replacement.camera_id],
            |found| found.get(0),
        )
        .optional()?;
    write(&transaction, created_at_ms)?;
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: replacement.operation,
            subject: replacement.subject,
            before: before.map_or_else(String::new, |text| sha256_hex(text.as_bytes())),
            after: sha256_hex(replacement.after.as_bytes()),
        },
    )?;
    transaction.commit()?;
    Ok(())
}
