//! The audit trail: one row per change to what users store (tasks and their activation,
//! templates, containers, calibrations, taught examples), written by the same transaction as
//! the change, so that no crash can leave one without the other. Rows are append-only (the
//! schema's triggers refuse UPDATE and DELETE) and hash-chained: each row's hash covers the
//! previous row's hash and its own fields, so a row changed or removed behind the server's
//! back breaks the chain at that row, and [`verify`] names it.

use rusqlite::{Connection, OptionalExtension, Row, params};
use sha2::{Digest, Sha256};

use super::StoreError;

/// Who changes something, and why: recorded with the change.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Actor {
    /// `token:line-hmi`, `certificate:robot.cell`, `opcua:plc`, `anonymous@…`, `rovisd`.
    pub who: String,
    /// The caller's reason (`x-rovis-reason`), empty when none was given.
    pub reason: String,
}

impl Actor {
    /// The server itself, without a reason: for tests and start-up work.
    pub fn server() -> Self {
        Self {
            who: "rovisd".to_owned(),
            reason: String::new(),
        }
    }
}

/// One change, as the store function that makes it describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Change {
    /// The call: `PutTask`, `ActivateTask`, `DeleteTemplate`, ...
    pub operation: &'static str,
    /// What it changed, for a person: `task screw version 3`, `template screw_head`.
    pub subject: String,
    /// sha256 of the content before and after; empty where there was none (created, deleted).
    pub before: String,
    pub after: String,
}

/// A row of the trail as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    pub id: i64,
    pub at_ms: i64,
    pub who: String,
    pub operation: String,
    pub subject: String,
    pub before: String,
    pub after: String,
    pub reason: String,
    /// This row's link in the chain (hex sha256).
    pub hash: String,
}

/// The hash before the first row.
pub const GENESIS: &str = "0000000000000000000000000000000000000000000000000000000000000000";

/// The lowercase hex sha256 of `bytes`: the digests the trail records.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|byte| format!("{byte:02x}")).collect()
}

/// A row's link: sha256 over the previous link and every field, each field length-prefixed
/// so that no two rows' fields can run into the same bytes.
pub fn link(previous: &str, record: &Record) -> String {
    let mut hasher = Sha256::new();
    let id = record.id.to_string();
    let at = record.at_ms.to_string();
    for field in [
        previous,
        id.as_str(),
        at.as_str(),
        &record.who,
        &record.operation,
        &record.subject,
        &record.before,
        &record.after,
        &record.reason,
    ] {
        hasher.update((field.len() as u64).to_be_bytes());
        hasher.update(field.as_bytes());
    }
    hex(&hasher.finalize())
}

/// Appends the row of `change` by `actor` inside the caller's transaction (the one making
/// the change).
pub fn append(
    transaction: &rusqlite::Transaction<'_>,
    actor: &Actor,
    change: &Change,
) -> Result<(), StoreError> {
    let last: Option<(i64, String)> = transaction
        .query_row(
            "SELECT id, hash FROM audit ORDER BY id DESC LIMIT 1",
            [],
            |row| Ok((row.get(0)?, row.get(1)?)),
        )
        .optional()?;
    let (id, previous) = last.map_or((1, GENESIS.to_owned()), |(id, hash)| (id + 1, hash));
    let mut record = Record {
        id,
        at_ms: super::inspection::now_ms(),
        who: actor.who.clone(),
        operation: change.operation.to_owned(),
        subject: change.subject.clone(),
        before: change.before.clone(),
        after: change.after.clone(),
        reason: actor.reason.clone(),
        hash: String::new(),
    };
    record.hash = link(&previous, &record);
    transaction.execute(
        "INSERT INTO audit (id, at_ms, who, operation, subject, before_sha256, after_sha256, reason, hash)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)",
        params![
            record.id,
            record.at_ms,
            record.who,
            record.operation,
            record.subject,
            record.before,
            record.after,
            record.reason,
            record.hash
        ],
    )?;
    Ok(())
}

const COLUMNS: &str =
    "id, at_ms, who, operation, subject, before_sha256, after_sha256, reason, hash";

fn record_from(row: &Row<'_>) -> rusqlite::Result<Record> {
    Ok(Record {
        id: row.get(0)?,
        at_ms: row.get(1)?,
        who: row.get(2)?,
        operation: row.get(3)?,
        subject: row.get(4)?,
        before: row.get(5)?,
        after: row.get(6)?,
        reason: row.get(7)?,
        hash: row.get(8)?,
    })
}

/// At most `limit` rows after `after_id`, oldest first (a reader pages forward through the
/// trail).
pub fn records(
    connection: &Connection,
    after_id: i64,
    limit: u32,
) -> Result<Vec<Record>, StoreError> {
    let mut statement = connection.prepare(&format!(
        "SELECT {COLUMNS} FROM audit WHERE id > ?1 ORDER BY id LIMIT ?2"
    ))?;
    let rows = statement.query_map(params![after_id, limit], record_from)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// The first row whose link does not follow from the one before it (changed, or a row
/// before it removed), or `None` when the whole chain holds; and how many rows were checked.
pub fn verify(connection: &Connection) -> Result<(u64, Option<Record>), StoreError> {
    let mut statement = connection.prepare(&format!("SELECT {COLUMNS} FROM audit ORDER BY id"))?;
    let mut rows = statement.query([])?;
    let (mut previous, mut expected_id, mut checked) = (GENESIS.to_owned(), 1, 0);
    while let Some(row) = rows.next()? {
        let record = record_from(row)?;
        checked += 1;
        if record.id != expected_id || link(&previous, &record) != record.hash {
            return Ok((checked, Some(record)));
        }
        previous = record.hash;
        expected_id += 1;
    }
    Ok((checked, None))
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::store::{Store, inspection};

    fn engineer() -> Actor {
        Actor {
            who: "token:qe".into(),
            reason: "ECR-118".into(),
        }
    }

    #[test]
    fn each_change_leaves_one_record_with_its_digests_and_a_refused_one_none() {
        let store = Store::in_memory().unwrap();
        let put = |document: &str| {
            store
                .with(|c| {
                    inspection::put_task(c, "screw", document, &BTreeMap::new(), 10, &engineer())
                })
                .unwrap()
        };
        put("first");
        put("second");
        // The same document again stores nothing, and so records nothing.
        assert!(!put("second").1);
        assert!(
            store
                .with(|c| inspection::activate_task(c, "screw", 7, "", &engineer()))
                .unwrap()
                .is_none()
        );
        store
            .with(|c| inspection::activate_task(c, "screw", 2, "", &engineer()))
            .unwrap()
            .unwrap();
        store
            .with(|c| inspection::remove_task(c, "screw", &Actor::server()))
            .unwrap()
            .unwrap();
        let records = store.with(|c| records(c, 0, 100)).unwrap();
        let summary: Vec<_> = records
            .iter()
            .map(|record| (record.operation.as_str(), record.who.as_str()))
            .collect();
        assert_eq!(
            summary,
            [
                ("PutTask", "token:qe"),
                ("PutTask", "token:qe"),
                ("ActivateTask", "token:qe"),
                ("DeleteTask", "rovisd"),
            ]
        );
        let (first, second) = (sha256_hex(b"first"), sha256_hex(b"second"));
        assert_eq!(
            (records[0].before.as_str(), records[0].after.as_str()),
            ("", first.as_str())
        );
        assert_eq!(records[1].before, first);
        assert_eq!(records[1].after, second);
        assert_eq!(records[2].subject, "task screw active version 1 -> 2");
        assert_eq!(
            (records[2].before.as_str(), records[2].after.as_str()),
            (first.as_str(), second.as_str())
        );
        assert_eq!(records[2].reason, "ECR-118");
        assert_eq!(records[3].after, "");
        assert_eq!(store.with(|c| verify(c)).unwrap(), (4, None));
        // Paging forward.
        let page = store.with(|c| super::records(c, records[1].id, 2)).unwrap();
        assert_eq!(page.first().map(|record| record.id), Some(records[2].id));
    }

    #[test]
    fn the_trail_refuses_changes_and_a_record_changed_behind_its_back_breaks_the_chain() {
        let store = Store::in_memory().unwrap();
        for document in ["a", "b", "c"] {
            store
                .with(|c| inspection::put_task(c, "t", document, &BTreeMap::new(), 10, &engineer()))
                .unwrap();
        }
        let refused = store.with(|c| {
            c.execute("UPDATE audit SET who = 'nobody' WHERE id = 2", [])
                .map_err(StoreError::from)
        });
        assert!(refused.unwrap_err().to_string().contains("append-only"));
        assert!(
            store
                .with(|c| c.execute("DELETE FROM audit", []).map_err(StoreError::from))
                .is_err()
        );
        // Someone with the file and sqlite3 drops the guard and rewrites record 2.
        store
            .with(|c| {
                c.execute_batch(
                    "DROP TRIGGER audit_no_update;
                     UPDATE audit SET who = 'nobody' WHERE id = 2;",
                )?;
                Ok(())
            })
            .unwrap();
        let (checked, broken) = store.with(|c| verify(c)).unwrap();
        assert_eq!((checked, broken.map(|record| record.id)), (2, Some(2)));
    }

    #[test]
    fn a_removed_record_breaks_the_chain_at_the_one_after_it() {
        let store = Store::in_memory().unwrap();
        for document in ["a", "b", "c"] {
            store
                .with(|c| inspection::put_task(c, "t", document, &BTreeMap::new(), 10, &engineer()))
                .unwrap();
        }
        store
            .with(|c| {
                c.execute_batch("DROP TRIGGER audit_no_delete; DELETE FROM audit WHERE id = 2;")?;
                Ok(())
            })
            .unwrap();
        let (_, broken) = store.with(|c| verify(c)).unwrap();
        assert_eq!(broken.map(|record| record.id), Some(3));
    }
}
