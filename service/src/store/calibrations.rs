//! Calibrations made by the Calibrate RPC, kept per camera as OpenCV YAML (the same text the
//! CLI writes), so that a camera keeps its calibration across restarts.

use std::time::{SystemTime, UNIX_EPOCH};

use rusqlite::{Connection, params};

use super::StoreError;

/// One camera's stored calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredCalibration {
    pub camera_id: String,
    pub intrinsics_yml: String,
    /// Empty for a mono camera.
    pub extrinsics_yml: String,
    pub rms_px: f64,
}

/// Replaces the camera's stored calibration.
pub fn put(connection: &mut Connection, calibration: &StoredCalibration) -> Result<(), StoreError> {
    let created_at_ms = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_millis() as i64);
    let transaction = connection.transaction()?;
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
    )?;
    transaction.commit()?;
    Ok(())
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
            store.with(|connection| put(connection, &first)).unwrap();
            store.with(|connection| put(connection, &second)).unwrap();
        }
        let store = Store::open(directory.path()).unwrap();
        assert_eq!(
            store.with(|connection| all(connection)).unwrap(),
            vec![second]
        );
    }
}
