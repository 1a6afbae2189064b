//! Taught reference examples of the shape classifier's object classes.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use rovis_vision::segment::ObjectClass;
use rovis_vision::segment::ShapeFeatures;
use rusqlite::{Connection, OptionalExtension, Row, params};

use super::StoreError;
use super::audit::{self, Actor, Change, sha256_hex};

/// One row of `object_example`.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredExample {
    pub id: u64,
    pub class: ObjectClass,
    pub features: ShapeFeatures,
    pub note: String,
    pub created_at: SystemTime,
}

const COLUMNS: &str = "id, class, hu1, hu2, hu3, hu4, elongation, fill, note, created_at_ms, taper";

fn from_row(row: &Row<'_>) -> rusqlite::Result<StoredExample> {
    let key: String = row.get(1)?;
    let class = ObjectClass::from_name(&key).ok_or_else(|| {
        rusqlite::Error::FromSqlConversionFailure(
            1,
            rusqlite::types::Type::Text,
            format!("unknown object class '{key}'").into(),
        )
    })?;
    let created_at_ms: i64 = row.get(9)?;
    Ok(StoredExample {
        id: row.get::<_, i64>(0)? as u64,
        class,
        features: ShapeFeatures {
            hu: [row.get(2)?, row.get(3)?, row.get(4)?, row.get(5)?],
            elongation: row.get(6)?,
            fill: row.get(7)?,
            taper: row.get(10)?,
        },
        note: row.get(8)?,
        created_at: UNIX_EPOCH + Duration::from_millis(created_at_ms.max(0) as u64),
    })
}

/// Inserts an example and returns it as stored; `None`, storing nothing, when `limit`
/// examples are stored already. Counted in the insert's transaction, so concurrent teachers
/// cannot pass the limit together.
pub fn add(
    connection: &mut Connection,
    class: ObjectClass,
    features: &ShapeFeatures,
    note: &str,
    limit: usize,
    actor: &Actor,
) -> Result<Option<StoredExample>, StoreError> {
    let created_at_ms = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_millis() as i64);
    let transaction = connection.transaction()?;
    let stored: i64 =
        transaction.query_row("SELECT COUNT(*) FROM object_example", [], |row| row.get(0))?;
    if usize::try_from(stored).unwrap_or(usize::MAX) >= limit {
        return Ok(None);
    }
    transaction.execute(
        "INSERT INTO object_example (class, hu1, hu2, hu3, hu4, elongation, fill, note, created_at_ms, taper)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
        params![
            class.name(),
            features.hu[0],
            features.hu[1],
            features.hu[2],
            features.hu[3],
            features.elongation,
            features.fill,
            note,
            created_at_ms,
            features.taper
        ],
    )?;
    let id = transaction.last_insert_rowid();
    let stored = transaction.query_row(
        &format!("SELECT {COLUMNS} FROM object_example WHERE id = ?1"),
        [id],
        from_row,
    )?;
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "TeachObjectClass",
            subject: format!("example {id} of class {}", class.name()),
            before: String::new(),
            after: digest(&stored),
        },
    )?;
    transaction.commit()?;
    Ok(Some(stored))
}

/// Every taught example, oldest first.
pub fn all(connection: &Connection) -> Result<Vec<StoredExample>, StoreError> {
    let mut statement =
        connection.prepare(&format!("SELECT {COLUMNS} FROM object_example ORDER BY id"))?;
    let rows = statement.query_map([], from_row)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// Deletes an example; `None` when there is no such id.
pub fn remove(
    connection: &mut Connection,
    id: u64,
    actor: &Actor,
) -> Result<Option<StoredExample>, StoreError> {
    let transaction = connection.transaction()?;
    let found = transaction
        .query_row(
            &format!("SELECT {COLUMNS} FROM object_example WHERE id = ?1"),
            [id as i64],
            from_row,
        )
        .optional()?;
    if let Some(example) = &found {
        transaction.execute("DELETE FROM object_example WHERE id = ?1", [id as i64])?;
        audit::append(
            &transaction,
            actor,
            &Change {
                operation: "ForgetObjectExample",
                subject: format!("example {id} of class {}", example.class.name()),
                before: digest(example),
                after: String::new(),
            },
        )?;
    }
    transaction.commit()?;
    Ok(found)
}

/// What the trail records of an example: its class, features and note.
fn digest(example: &StoredExample) -> String {
    sha256_hex(
        format!(
            "{:?} {:?} {}",
            example.class, example.features, example.note
        )
        .as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Store;

    fn features(seed: f64) -> ShapeFeatures {
        ShapeFeatures {
            hu: [seed, seed + 1.0, seed + 2.0, seed + 3.0],
            elongation: -seed,
            fill: 0.5,
            taper: Some(seed / 10.0),
        }
    }

    #[test]
    fn examples_survive_reopening_and_can_be_removed() {
        let directory = tempfile::tempdir().unwrap();
        let (first, second) = {
            let store = Store::open(directory.path()).unwrap();
            store
                .with(|connection| {
                    let first = add(
                        connection,
                        ObjectClass::Glass,
                        &features(0.25),
                        "a glass",
                        2,
                        &Actor::server(),
                    )?;
                    let second = add(
                        connection,
                        ObjectClass::Bottle,
                        &features(1.5),
                        "",
                        2,
                        &Actor::server(),
                    )?;
                    // The store is full at its limit: nothing more is stored.
                    let third = add(
                        connection,
                        ObjectClass::Bottle,
                        &features(1.0),
                        "",
                        2,
                        &Actor::server(),
                    )?;
                    assert_eq!(third, None);
                    Ok((first.expect("room"), second.expect("room")))
                })
                .unwrap()
        };
        assert_ne!(first.id, second.id);
        let store = Store::open(directory.path()).unwrap();
        let kept = store.with(|connection| all(connection)).unwrap();
        assert_eq!(kept, vec![first.clone(), second.clone()]);
        let removed = store
            .with(|connection| remove(connection, first.id, &Actor::server()))
            .unwrap();
        assert_eq!(removed, Some(first.clone()));
        assert_eq!(
            store
                .with(|connection| remove(connection, first.id, &Actor::server()))
                .unwrap(),
            None
        );
        assert_eq!(
            store.with(|connection| all(connection)).unwrap(),
            vec![second]
        );
    }

    #[test]
    fn an_example_taught_before_tapers_were_compared_is_kept_without_one() {
        let directory = tempfile::tempdir().unwrap();
        let path = directory.path().join(crate::store::DATABASE_FILE);
        {
            // The schema as the rovisd before the taper column left it, with one example.
            let before = crate::store::MIGRATIONS.len() - 1;
            let connection = Connection::open(&path).unwrap();
            for step in &crate::store::MIGRATIONS[..before] {
                connection.execute_batch(step).unwrap();
            }
            connection
                .pragma_update(None, "user_version", before as i64)
                .unwrap();
            connection
                .execute(
                    "INSERT INTO object_example (class, hu1, hu2, hu3, hu4, elongation, fill, note, created_at_ms)
                     VALUES ('glass', 0.6, 1.7, 3.9, 5.0, 1.0, 0.9, 'old', 0)",
                    [],
                )
                .unwrap();
        }
        let store = Store::open(directory.path()).unwrap();
        let kept = store.with(|connection| all(connection)).unwrap();
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].note, "old");
        assert_eq!(kept[0].features.taper, None);
        assert_eq!(kept[0].features.fill, 0.9);
        // New examples next to it keep theirs.
        let added = store
            .with(|connection| {
                add(
                    connection,
                    ObjectClass::Bottle,
                    &features(2.0),
                    "new",
                    10,
                    &Actor::server(),
                )
            })
            .unwrap()
            .expect("room");
        assert_eq!(added.features.taper, Some(0.2));
    }

    #[test]
    fn a_database_from_a_newer_rovisd_is_refused_not_changed() {
        let directory = tempfile::tempdir().unwrap();
        drop(Store::open(directory.path()).unwrap());
        let path = directory.path().join(crate::store::DATABASE_FILE);
        Connection::open(&path)
            .unwrap()
            .pragma_update(None, "user_version", 99)
            .unwrap();
        let error = Store::open(directory.path()).unwrap_err();
        assert!(
            matches!(error, StoreError::TooNew { found: 99, .. }),
            "{error}"
        );
        let version: i64 = Connection::open(&path)
            .unwrap()
            .pragma_query_value(None, "user_version", |row| row.get(0))
            .unwrap();
        assert_eq!(version, 99);
    }

    #[test]
    fn a_file_that_is_not_a_database_is_an_error_naming_it() {
        let directory = tempfile::tempdir().unwrap();
        std::fs::write(
            directory.path().join(crate::store::DATABASE_FILE),
            b"not sqlite at all, just text",
        )
        .unwrap();
        let error = Store::open(directory.path()).unwrap_err().to_string();
        assert!(error.contains("rovis.sqlite"), "{error}");
    }
}
