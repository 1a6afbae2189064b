//! Containers created through the API: the model image (PNG, as uploaded or cut from a frame),
//! the marker's size and the container's box in the marker's frame.

use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{Connection, Row, params};

use super::StoreError;
use super::audit::{self, Actor, Change, sha256_hex};

/// One row of `container`.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredContainer {
    pub name: String,
    pub description: String,
    pub model_png: Vec<u8>,
    pub marker_width_m: f64,
    pub marker_height_m: f64,
    pub box_center_m: [f64; 3],
    pub box_rotation: [f64; 3],
    pub box_size_m: [f64; 3],
    /// SIFT features of the model when it was created; `None` in rows from before it was kept.
    pub model_features: Option<u32>,
    pub created_at_ms: i64,
}

const COLUMNS: &str = "name, description, model_png, marker_width_m, marker_height_m,
    box_cx, box_cy, box_cz, box_rx, box_ry, box_rz, box_sx, box_sy, box_sz, created_at_ms,
    model_features";

fn from_row(row: &Row<'_>) -> rusqlite::Result<StoredContainer> {
    let triple = |first: usize| -> rusqlite::Result<[f64; 3]> {
        Ok([row.get(first)?, row.get(first + 1)?, row.get(first + 2)?])
    };
    Ok(StoredContainer {
        name: row.get(0)?,
        description: row.get(1)?,
        model_png: row.get(2)?,
        marker_width_m: row.get(3)?,
        marker_height_m: row.get(4)?,
        box_center_m: triple(5)?,
        box_rotation: triple(8)?,
        box_size_m: triple(11)?,
        created_at_ms: row.get(14)?,
        model_features: row.get(15)?,
    })
}

/// Inserts a container; `Ok(None)` when the name is taken (nothing changes then).
pub fn add(
    connection: &mut Connection,
    container: &StoredContainer,
    actor: &Actor,
) -> Result<Option<StoredContainer>, StoreError> {
    let created_at_ms = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_millis() as i64);
    let transaction = connection.transaction()?;
    let [cx, cy, cz] = container.box_center_m;
    let [rx, ry, rz] = container.box_rotation;
    let [sx, sy, sz] = container.box_size_m;
    let inserted = transaction.execute(
        &format!(
            "INSERT INTO container ({COLUMNS}) VALUES
             (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16)
             ON CONFLICT (name) DO NOTHING"
        ),
        params![
            container.name,
            container.description,
            container.model_png,
            container.marker_width_m,
            container.marker_height_m,
            cx,
            cy,
            cz,
            rx,
            ry,
            rz,
            sx,
            sy,
            sz,
            created_at_ms,
            container.model_features
        ],
    )?;
    if inserted == 0 {
        return Ok(None);
    }
    audit::append(
        &transaction,
        actor,
        &Change {
            operation: "CreateContainer",
            subject: format!("container {}", container.name),
            before: String::new(),
            after: sha256_hex(&container.model_png),
        },
    )?;
    transaction.commit()?;
    Ok(Some(StoredContainer {
        created_at_ms,
        ..container.clone()
    }))
}

/// Keeps the feature count of a container stored before it was kept.
pub fn set_features(
    connection: &mut Connection,
    name: &str,
    features: usize,
) -> Result<(), StoreError> {
    connection.execute(
        "UPDATE container SET model_features = ?2 WHERE name = ?1",
        params![name, features as i64],
    )?;
    Ok(())
}

pub fn all(connection: &Connection) -> Result<Vec<StoredContainer>, StoreError> {
    let mut statement =
        connection.prepare(&format!("SELECT {COLUMNS} FROM container ORDER BY name"))?;
    let rows = statement.query_map([], from_row)?;
    Ok(rows.collect::<Result<_, _>>()?)
}

/// Removes a container; returns it, or `None` when there was none of that name.
pub fn remove(
    connection: &mut Connection,
    name: &str,
    actor: &Actor,
) -> Result<Option<StoredContainer>, StoreError> {
    super::take(
        connection,
        &format!("SELECT {COLUMNS} FROM container WHERE name = ?1"),
        "DELETE FROM container WHERE name = ?1",
        name,
        from_row,
        actor,
        |container| Change {
            operation: "DeleteContainer",
            subject: format!("container {name}"),
            before: sha256_hex(&container.model_png),
            after: String::new(),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Store;

    fn shelf() -> StoredContainer {
        StoredContainer {
            name: "shelf".into(),
            description: "kitchen shelf".into(),
            model_png: vec![1, 2, 3],
            marker_width_m: 0.3,
            marker_height_m: 0.2,
            box_center_m: [0.0, 0.3, -0.4],
            box_rotation: [0.0, 0.1, 0.0],
            box_size_m: [0.7, 0.9, 0.8],
            model_features: Some(412),
            created_at_ms: 0,
        }
    }

    #[test]
    fn containers_survive_reopening_a_taken_name_changes_nothing_and_removal_sticks() {
        let directory = tempfile::tempdir().unwrap();
        {
            let store = Store::open(directory.path()).unwrap();
            let added = store
                .with(|c| add(c, &shelf(), &Actor::server()))
                .unwrap()
                .unwrap();
            assert!(added.created_at_ms > 0);
            let again = StoredContainer {
                description: "other".into(),
                ..shelf()
            };
            assert_eq!(
                store.with(|c| add(c, &again, &Actor::server())).unwrap(),
                None
            );
        }
        let store = Store::open(directory.path()).unwrap();
        let all_now = store.with(|c| all(c)).unwrap();
        assert_eq!(all_now.len(), 1);
        assert_eq!(all_now[0].description, "kitchen shelf");
        assert_eq!(all_now[0].box_rotation, [0.0, 0.1, 0.0]);
        assert_eq!(
            store
                .with(|c| remove(c, "shelf", &Actor::server()))
                .unwrap()
                .unwrap()
                .name,
            "shelf"
        );
        assert_eq!(
            store
                .with(|c| remove(c, "shelf", &Actor::server()))
                .unwrap(),
            None
        );
        drop(store);
        let store = Store::open(directory.path()).unwrap();
        assert!(store.with(|c| all(c)).unwrap().is_empty());
    }
}
