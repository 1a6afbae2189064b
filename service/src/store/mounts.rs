//! Camera mounts made by CalibrateHandEye, kept per camera as the ROS static transform's YAML
//! (the text `rovis hand-eye -o` writes) beside its covariance, read back at start.

use rusqlite::{Connection, params};

use super::StoreError;
use super::audit::Actor;
use super::camera_records::{self, Replacement};

/// One camera's stored mount.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredMount {
    pub camera_id: String,
    /// "eye_in_hand" or "eye_to_hand".
    pub mount: String,
    pub ros_yaml: String,
    /// 36 numbers, row-major, separated by spaces.
    pub covariance: String,
    pub rms_px: f64,
    /// The head's pose an eye-to-hand mount of a pan-tilt camera holds at.
    pub head_pose: Option<(f64, f64)>,
}

/// Replaces the camera's stored mount, with its audit record.
pub fn put(
    connection: &mut Connection,
    row: &StoredMount,
    actor: &Actor,
) -> Result<(), StoreError> {
    let replacement = Replacement {
        operation: "CalibrateHandEye",
        subject: format!(
            "mount of camera {} ({}, rms {:.3} px)",
            row.camera_id, row.mount, row.rms_px
        ),
        audited_text_sql: "SELECT ros_yaml FROM camera_mount WHERE camera_id = ?1",
        camera_id: &row.camera_id,
        after: &row.ros_yaml,
    };
    camera_records::replace(
        connection,
        actor,
        replacement,
        |transaction, created_at_ms| {
            transaction.execute(
            "INSERT INTO camera_mount (camera_id, mount, ros_yaml, covariance, rms_px, created_at_ms,
                 head_pan_deg, head_tilt_deg)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)
             ON CONFLICT (camera_id) DO UPDATE SET mount = excluded.mount,
                 ros_yaml = excluded.ros_yaml, covariance = excluded.covariance,
                 rms_px = excluded.rms_px, created_at_ms = excluded.created_at_ms,
                 head_pan_deg = excluded.head_pan_deg, head_tilt_deg = excluded.head_tilt_deg",
            params![
                row.camera_id,
                row.mount,
                row.ros_yaml,
                row.covariance,
                row.rms_px,
                created_at_ms,
                row.head_pose.map(|pose| pose.0),
                row.head_pose.map(|pose| pose.1),
            ],
        )
        },
    )
}

pub fn all(connection: &Connection) -> Result<Vec<StoredMount>, StoreError> {
    let mut statement = connection.prepare(
        "SELECT camera_id, mount, ros_yaml, covariance, rms_px, head_pan_deg, head_tilt_deg
         FROM camera_mount ORDER BY camera_id",
    )?;
    let rows = statement.query_map([], |row| {
        Ok(StoredMount {
            camera_id: row.get(0)?,
            mount: row.get(1)?,
            ros_yaml: row.get(2)?,
            covariance: row.get(3)?,
            rms_px: row.get(4)?,
            head_pose: match (row.get::<_, Option<f64>>(5)?, row.get::<_, Option<f64>>(6)?) {
                (Some(pan), Some(tilt)) => Some((pan, tilt)),
                _ => None,
            },
        })
    })?;
    Ok(rows.collect::<Result<_, _>>()?)
}
