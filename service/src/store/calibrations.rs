//! Calibrations made by the Calibrate RPC, kept per camera as OpenCV YAML (the same text the
//! CLI writes), so that a camera keeps its calibration across restarts.

use rusqlite::{Connection, params};

use super::StoreError;
use super::audit::Actor;
use super::camera_records::{self, Replacement};

/// One camera's stored calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredCalibration {
    pub camera_id: String,
    pub intrinsics_yml: String,
    /// Empty for a mono camera.
    pub extrinsics_yml: String,
    pub rms_px: f64,
}

/// Replaces the camera's stored calibration, with its audit record.
pub fn put(
    connection: &mut Connection,
    calibration: &StoredCalibration,
    actor: &Actor,
) -> Result<(), StoreError> {
    let after = format!(
        "{}{}",
        calibration.intrinsics_yml, calibration.extrinsics_yml
    );
    let replacement = Replacement {
        operation: "Calibrate",
        subject: format!(
            "calibration of camera {} (rms {:.3} px)",
            calibration.camera_id, calibration.rms_px
        ),
        audited_text_sql: "SELECT intrinsics_yml || extrinsics_yml FROM camera_calibration WHERE camera_id = ?1",
        camera_id: &calibration.camera_id,
        after: &after,
    };
    camera_records::replace(
        connection,
        actor,
        replacement,
        |transaction, created_at_ms| {
            transaction.execute(
            "INSERT INTO camera_calibration (camera_id, intrinsics_yml, extrinsics_yml, rms_px, created_at_ms)
             VALUES (?1, ?2, ?3, ?4, ?5)
             ON CONFLICT (camera_id) DO UPDATE SET intrinsics_yml = excluded.intrinsics_yml,
                 extrinsics_yml = excluded.extrinsics_yml, rms_px = excluded.rms_px,
                 created_at_ms = excluded.created_at_ms",
            params![
                calibration.camera_id,
                calibration.intrinsics_yml,
                calibration.extrinsics_yml,
                calibration.rms_px,
                created_at_ms
            ],
        )
        },
    )
}

pub fn all(connection: &Connection) -> Result<Vec<StoredCalibration>, StoreError> {
    let mut statement = connection.prepare(
        "SELECT camera_id, intrinsics_yml, extrinsics_yml, rms_px FROM camera_calibration ORDER BY camera_id",
    )?;
    let rows = statement.query_map([], |row| {
        Ok(StoredCalibration {
            camera_id: row.get(0)?,
            intrinsics_yml: row.get(1)?,
            extrinsics_yml: row.get(2)?,
            rms_px: row.get(3)?,
        })
    })?;
    Ok(rows.collect::<Result<_, _>>()?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Store;

    #[test]
    fn a_new_calibration_replaces_the_old_and_survives_reopening() {
        let directory = tempfile::tempdir().unwrap();
        let first = StoredCalibration {
            camera_id: "recorded".into(),
            intrinsics_yml: "a".into(),
            extrinsics_yml: "b".into(),
            rms_px: 0.5,
        };
        let second = StoredCalibration {
            intrinsics_yml: "c".into(),
            rms_px: 0.4,
            ..first.clone()
        };
        {
            let store = Store::open(directory.path()).unwrap();
            store
                .with(|connection| put(connection, &first, &Actor::server()))
                .unwrap();
            store
                .with(|connection| put(connection, &second, &Actor::server()))
                .unwrap();
        }
        let store = Store::open(directory.path()).unwrap();
        assert_eq!(
            store.with(|connection| all(connection)).unwrap(),
            vec![second]
        );
    }
}
