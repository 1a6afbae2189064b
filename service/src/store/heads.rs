//! Pan-tilt heads calibrated by CalibratePanTilt, kept per camera as their two axes beside the
//! chain's covariance, read back at start.

use rusqlite::{Connection, params};

use super::StoreError;
use super::audit::Actor;
use super::camera_records::{self, Replacement};

/// One camera's stored head chain.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredHead {
    pub camera_id: String,
    /// 12 numbers separated by spaces: the pan axis's direction and point, the tilt axis's.
    pub axes: String,
    /// 64 numbers, row-major, separated by spaces.
    pub covariance: String,
    pub rms_px: f64,
}

/// Replaces the camera's stored head, with its audit record.
pub fn put(connection: &mut Connection, row: &StoredHead, actor: &Actor) -> Result<(), StoreError> {
    let replacement = Replacement {
        operation: "CalibratePanTilt",
        subject: format!(
            "head of camera {} (rms {:.3} px)",
            row.camera_id, row.rms_px
        ),
        audited_text_sql: "SELECT axes FROM camera_head WHERE camera_id = ?1",
        camera_id: &row.camera_id,
        after: &row.axes,
    };
    camera_records::replace(
        connection,
        actor,
        replacement,
        |transaction, created_at_ms| {
            transaction.execute(
                "INSERT INTO camera_head (camera_id, axes, covariance, rms_px, created_at_ms)
             VALUES (?1, ?2, ?3, ?4, ?5)
             ON CONFLICT (camera_id) DO UPDATE SET axes = excluded.axes,
                 covariance = excluded.covariance, rms_px = excluded.rms_px,
                 created_at_ms = excluded.created_at_ms",
                params![
                    row.camera_id,
                    row.axes,
                    row.covariance,
                    row.rms_px,
                    created_at_ms
                ],
            )
        },
    )
}

pub fn all(connection: &Connection) -> Result<Vec<StoredHead>, StoreError> {
    let mut statement = connection.prepare(
        "SELECT camera_id, axes, covariance, rms_px FROM camera_head ORDER BY camera_id",
    )?;
    let rows = statement.query_map([], |row| {
        Ok(StoredHead {
            camera_id: row.get(0)?,
            axes: row.get(1)?,
            covariance: row.get(2)?,
            rms_px: row.get(3)?,
        })
    })?;
    Ok(rows.collect::<Result<_, _>>()?)
}
