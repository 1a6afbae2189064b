//! The World Model's scene, kept so that a restart of rovisd does not make the planner's
//! obstacles disappear: one row per object, and the id counter and revision beside them.
//! What Reconstruct changes is written without an audit record (it is the cell, not a user,
//! that changed); ForgetObject and ClearScene are users' changes and are audited.

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rovis_vision::frames::UncertainPoint;
use rovis_vision::scene::{Change, Primitive, SceneObject, Shape};
use rovis_vision::segment::ObjectClass;
use rusqlite::{Connection, OptionalExtension, Transaction, params};

use super::StoreError;
use super::audit::{self, Actor};
use super::numbers;

/// The scene as stored.
#[derive(Debug, Default)]
pub struct Stored {
    pub objects: Vec<SceneObject>,
    /// Rows that did not read back, with why (skipped, and warned about by the caller).
    pub unreadable: Vec<(String, String)>,
    pub next_id: u64,
    pub revision: u64,
}

pub fn load(connection: &Connection) -> Result<Stored, StoreError> {
    let (next_id, revision) = connection
        .query_row(
            "SELECT next_id, revision FROM scene_state WHERE id = 0",
            [],
            |row| Ok((row.get::<_, i64>(0)?, row.get::<_, i64>(1)?)),
        )
        .optional()?
        .unwrap_or((0, 0));
    let mut statement = connection.prepare(
        "SELECT id, class, position, covariance, shape, dimensions, pose, observations, misses,
                source_camera, first_seen_ms, last_seen_ms
         FROM scene_object ORDER BY rowid",
    )?;
    let rows = statement.query_map([], |row| {
        Ok(Row {
            id: row.get(0)?,
            class: row.get(1)?,
            position: row.get(2)?,
            covariance: row.get(3)?,
            shape: row.get(4)?,
            dimensions: row.get(5)?,
            pose: row.get(6)?,
            observations: row.get(7)?,
            misses: row.get(8)?,
            source_camera: row.get(9)?,
            first_seen_ms: row.get(10)?,
            last_seen_ms: row.get(11)?,
        })
    })?;
    let mut stored = Stored {
        next_id: next_id.max(0) as u64,
        revision: revision.max(0) as u64,
        ..Stored::default()
    };
    for row in rows {
        let row = row?;
        match row.object() {
            Ok(object) => stored.objects.push(object),
            Err(reason) => stored.unreadable.push((row.id, reason)),
        }
    }
    Ok(stored)
}

/// Writes one observation's changes and the scene's counters, in one transaction.
pub fn apply(
    connection: &mut Connection,
    changes: &[Change],
    next_id: u64,
    revision: u64,
) -> Result<(), StoreError> {
    let transaction = connection.transaction()?;
    for change in changes {
        match change {
            Change::Added(object) | Change::Updated(object) => upsert(&transaction, object)?,
            Change::Removed { id, .. } => {
                transaction.execute("DELETE FROM scene_object WHERE id = ?1", [id])?;
            }
        }
    }
    set_state(&transaction, next_id, revision)?;
    transaction.commit()?;
    Ok(())
}

/// Removes one object with its audit record; false when there is no such row (and nothing
/// changed).
pub fn forget(
    connection: &mut Connection,
    id: &str,
    revision: u64,
    actor: &Actor,
) -> Result<bool, StoreError> {
    let transaction = connection.transaction()?;
    if transaction.execute("DELETE FROM scene_object WHERE id = ?1", [id])? == 0 {
        return Ok(false);
    }
    bump_revision(&transaction, revision)?;
    audit::append(
        &transaction,
        actor,
        &audit::Change {
            operation: "ForgetObject",
            subject: format!("scene object {id}"),
            before: String::new(),
            after: String::new(),
        },
    )?;
    transaction.commit()?;
    Ok(true)
}

/// Removes every object with one audit record; how many there were.
pub fn clear(
    connection: &mut Connection,
    revision: u64,
    actor: &Actor,
) -> Result<usize, StoreError> {
    let transaction = connection.transaction()?;
    let removed = transaction.execute("DELETE FROM scene_object", [])?;
    bump_revision(&transaction, revision)?;
    audit::append(
        &transaction,
        actor,
        &audit::Change {
            operation: "ClearScene",
            subject: format!("the scene ({removed} objects)"),
            before: String::new(),
            after: String::new(),
        },
    )?;
    transaction.commit()?;
    Ok(removed)
}

fn set_state(transaction: &Transaction<'_>, next_id: u64, revision: u64) -> Result<(), StoreError> {
    transaction.execute(
        "INSERT INTO scene_state (id, next_id, revision) VALUES (0, ?1, ?2)
         ON CONFLICT (id) DO UPDATE SET next_id = excluded.next_id, revision = excluded.revision",
        params![next_id as i64, revision as i64],
    )?;
    Ok(())
}

fn bump_revision(transaction: &Transaction<'_>, revision: u64) -> Result<(), StoreError> {
    transaction.execute(
        "INSERT INTO scene_state (id, next_id, revision) VALUES (0, 0, ?1)
         ON CONFLICT (id) DO UPDATE SET revision = excluded.revision",
        [revision as i64],
    )?;
    Ok(())
}

fn upsert(transaction: &Transaction<'_>, object: &SceneObject) -> Result<(), StoreError> {
    let (shape, dimensions) = match object.primitive.shape {
        Shape::Cylinder { radius_m, height_m } => ("cylinder", vec![radius_m, height_m]),
        Shape::Box { size_m } => ("box", size_m.iter().copied().collect()),
    };
    let pose = object.primitive.pose;
    let q = pose.rotation.quaternion();
    let t = pose.translation.vector;
    transaction.execute(
        "INSERT INTO scene_object (id, class, position, covariance, shape, dimensions, pose,
             observations, misses, source_camera, first_seen_ms, last_seen_ms)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)
         ON CONFLICT (id) DO UPDATE SET position = excluded.position,
             covariance = excluded.covariance, shape = excluded.shape,
             dimensions = excluded.dimensions, pose = excluded.pose,
             observations = excluded.observations, misses = excluded.misses,
             source_camera = excluded.source_camera, last_seen_ms = excluded.last_seen_ms",
        params![
            object.id,
            object.class.name(),
            numbers::format(object.position.position.as_slice()),
            numbers::format(object.position.covariance.transpose().as_slice()),
            shape,
            numbers::format(&dimensions),
            numbers::format(&[t.x, t.y, t.z, q.w, q.i, q.j, q.k]),
            object.observations,
            object.misses,
            object.source_camera,
            object.first_seen_ms,
            object.last_seen_ms,
        ],
    )?;
    Ok(())
}

struct Row {
    id: String,
    class: String,
    position: String,
    covariance: String,
    shape: String,
    dimensions: String,
    pose: String,
    observations: u32,
    misses: u32,
    source_camera: String,
    first_seen_ms: i64,
    last_seen_ms: i64,
}

impl Row {
    fn object(&self) -> Result<SceneObject, String> {
        let class = ObjectClass::from_name(&self.class)
            .ok_or_else(|| format!("unknown class '{}'", self.class))?;
        let position = numbers::parse(&self.position, 3, "position")?;
        let covariance = numbers::parse(&self.covariance, 9, "covariance")?;
        let shape = match self.shape.as_str() {
            "cylinder" => {
                let d = numbers::parse(&self.dimensions, 2, "dimensions")?;
                Shape::Cylinder {
                    radius_m: d[0],
                    height_m: d[1],
                }
            }
            "box" => Shape::Box {
                size_m: Vector3::from_column_slice(&numbers::parse(
                    &self.dimensions,
                    3,
                    "dimensions",
                )?),
            },
            other => return Err(format!("unknown shape '{other}'")),
        };
        let pose = numbers::parse(&self.pose, 7, "pose")?;
        Ok(SceneObject {
            id: self.id.clone(),
            class,
            position: UncertainPoint {
                position: Vector3::from_column_slice(&position),
                covariance: Matrix3::from_row_slice(&covariance),
            },
            primitive: Primitive {
                shape,
                pose: Isometry3::from_parts(
                    Translation3::new(pose[0], pose[1], pose[2]),
                    unit(Quaternion::new(pose[3], pose[4], pose[5], pose[6]))?,
                ),
            },
            observations: self.observations,
            misses: self.misses,
            source_camera: self.source_camera.clone(),
            first_seen_ms: self.first_seen_ms,
            last_seen_ms: self.last_seen_ms,
        })
    }
}

/// A stored rotation as it was written: taken as it is when it was a unit quaternion (so a
/// restart gives back the very numbers), refused when it is not one.
fn unit(quaternion: Quaternion<f64>) -> Result<UnitQuaternion<f64>, String> {
    if (quaternion.norm() - 1.0).abs() > 1e-9 {
        return Err(format!(
            "the pose's rotation has norm {}, not 1",
            quaternion.norm()
        ));
    }
    Ok(UnitQuaternion::new_unchecked(quaternion))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Matrix3, Vector3};
    use rovis_vision::frames::UncertainPoint;
    use rovis_vision::scene::{Change, Primitive, SceneObject, Shape};
    use rovis_vision::segment::ObjectClass;

    use crate::store::Store;
    use crate::store::audit::Actor;

    fn glass(id: &str) -> SceneObject {
        SceneObject {
            id: id.into(),
            class: ObjectClass::Glass,
            position: UncertainPoint {
                position: Vector3::new(0.1, -0.2, 0.9),
                covariance: Matrix3::new(4e-6, 1e-7, 0.0, 1e-7, 5e-6, 2e-7, 0.0, 2e-7, 9e-6),
            },
            primitive: Primitive {
                shape: Shape::Cylinder {
                    radius_m: 0.035,
                    height_m: 0.11,
                },
                pose: Isometry3::new(Vector3::new(0.1, -0.15, 0.9), Vector3::new(0.1, 0.2, 0.3)),
            },
            observations: 3,
            misses: 1,
            source_camera: "bumblebee".into(),
            first_seen_ms: 1_000,
            last_seen_ms: 2_000,
        }
    }

    #[test]
    fn objects_read_back_exactly_and_a_damaged_row_is_skipped_with_why() {
        let store = Store::in_memory().unwrap();
        let changes = [
            Change::Added(glass("glass-0")),
            Change::Added(glass("glass-1")),
        ];
        store.with(|c| super::apply(c, &changes, 2, 2)).unwrap();
        store
            .with(|c| {
                c.execute(
                    "UPDATE scene_object SET pose = '1 2 3 2 0 0 0' WHERE id = 'glass-1'",
                    [],
                )?;
                Ok(())
            })
            .unwrap();
        let stored = store.with(|c| super::load(c)).unwrap();
        assert_eq!(stored.objects, [glass("glass-0")]);
        assert_eq!((stored.next_id, stored.revision), (2, 2));
        let [(id, reason)] = &stored.unreadable[..] else {
            panic!("{:?}", stored.unreadable);
        };
        assert_eq!(id, "glass-1");
        assert!(reason.contains("norm 2"), "{reason}");
        // Forgetting is audited; an id not kept changes nothing.
        assert!(
            store
                .with(|c| super::forget(c, "glass-0", 3, &Actor::server()))
                .unwrap()
        );
        assert!(
            !store
                .with(|c| super::forget(c, "glass-0", 4, &Actor::server()))
                .unwrap()
        );
        let trail = store
            .with(|c| crate::store::audit::records(c, 0, 10))
            .unwrap();
        assert_eq!(trail.last().unwrap().operation, "ForgetObject");
        assert_eq!(store.with(|c| super::load(c)).unwrap().revision, 3);
    }
}
