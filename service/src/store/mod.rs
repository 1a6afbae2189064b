//! The embedded SQLite database for what users create (taught object examples, camera
//! calibrations, containers, inspection templates and tasks). One file, `rovis.sqlite`, in the configured data directory, in WAL mode so
//! that a crash mid-write leaves the last committed state; every write is one transaction.
//!
//! The connection is blocking: async callers go through [`Store::run`], which moves the work
//! to tokio's blocking pool.

pub mod archive;
pub mod audit;
pub mod calibrations;
mod camera_records;
pub mod containers;
pub mod examples;
pub mod golden;
pub mod heads;
pub mod inspection;
pub mod mounts;
pub mod numbers;
pub mod scene;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rusqlite::Connection;

pub use examples::StoredExample;

/// The database's file name inside the data directory.
pub const DATABASE_FILE: &str = "rovis.sqlite";

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("cannot create the data directory {path}: {source}")]
    CreateDir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("database {path}: {source}")]
    Open {
        path: PathBuf,
        source: rusqlite::Error,
    },
    #[error(
        "database {path} has schema version {found}, newer than this rovisd's {supported}; upgrade rovisd"
    )]
    TooNew {
        path: PathBuf,
        found: i64,
        supported: i64,
    },
    #[error("database: {0}")]
    Sql(#[from] rusqlite::Error),
    #[error("database task did not finish: {0}")]
    Task(String),
}

impl StoreError {
    /// Whether the database could not grow: the disk (or the data directory's file system) is
    /// full. SQLite reports that as SQLITE_FULL, and then has changed nothing.
    pub fn is_full(&self) -> bool {
        let sql = match self {
            StoreError::Sql(error) | StoreError::Open { source: error, .. } => error,
            _ => return false,
        };
        sql.sqlite_error_code() == Some(rusqlite::ErrorCode::DiskFull)
    }
}

/// Schema steps in order; the database's `user_version` counts those applied. Append only.
const MIGRATIONS: &[&str] = &[
    "CREATE TABLE object_example (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        class TEXT NOT NULL CHECK (class IN ('bottle', 'glass', 'handle')),
        hu1 REAL NOT NULL, hu2 REAL NOT NULL, hu3 REAL NOT NULL, hu4 REAL NOT NULL,
        elongation REAL NOT NULL,
        fill REAL NOT NULL,
        note TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL
    );",
    "CREATE TABLE camera_calibration (
        camera_id TEXT PRIMARY KEY,
        intrinsics_yml TEXT NOT NULL,
        extrinsics_yml TEXT NOT NULL,
        rms_px REAL NOT NULL,
        created_at_ms INTEGER NOT NULL
    );",
    "CREATE TABLE container (
        name TEXT PRIMARY KEY,
        description TEXT NOT NULL,
        model_png BLOB NOT NULL,
        marker_width_m REAL NOT NULL,
        marker_height_m REAL NOT NULL,
        box_cx REAL NOT NULL, box_cy REAL NOT NULL, box_cz REAL NOT NULL,
        box_rx REAL NOT NULL, box_ry REAL NOT NULL, box_rz REAL NOT NULL,
        box_sx REAL NOT NULL, box_sy REAL NOT NULL, box_sz REAL NOT NULL,
        created_at_ms INTEGER NOT NULL
    );",
    "CREATE TABLE inspection_template (
        name TEXT PRIMARY KEY,
        description TEXT NOT NULL,
        image_png BLOB NOT NULL,
        x INTEGER NOT NULL, y INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL,
        source_width INTEGER NOT NULL, source_height INTEGER NOT NULL,
        sha256 TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL
    );
    CREATE TABLE inspection_task (
        name TEXT NOT NULL,
        version INTEGER NOT NULL,
        document TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL,
        PRIMARY KEY (name, version)
    );",
    "CREATE TABLE inspection_result (
        id INTEGER PRIMARY KEY AUTOINCREMENT,
        task TEXT NOT NULL,
        passed INTEGER NOT NULL,
        inspected_at_ms INTEGER NOT NULL,
        response BLOB NOT NULL,
        thumbnail BLOB NOT NULL
    );
    CREATE INDEX inspection_result_by_task ON inspection_result (task, id);
    CREATE TRIGGER inspection_task_gone AFTER DELETE ON inspection_task
    WHEN NOT EXISTS (SELECT 1 FROM inspection_task WHERE name = OLD.name)
    BEGIN DELETE FROM inspection_result WHERE task = OLD.name; END;",
    // NULL for examples taught before the classifier compared tapers: it leaves them out.
    "ALTER TABLE object_example ADD COLUMN taper REAL;",
    // NULL for containers stored before their feature count was kept: counted once at start.
    "ALTER TABLE container ADD COLUMN model_features INTEGER;",
    // One active version per task: what version 0 runs. A database from before takes each
    // task's latest, which is what version 0 meant then.
    "CREATE TABLE inspection_task_active (
        name TEXT PRIMARY KEY,
        version INTEGER NOT NULL,
        activated_at_ms INTEGER NOT NULL
    );
    INSERT INTO inspection_task_active (name, version, activated_at_ms)
        SELECT name, MAX(version), CAST(strftime('%s', 'now') AS INTEGER) * 1000
        FROM inspection_task GROUP BY name;
    CREATE TRIGGER inspection_task_active_gone AFTER DELETE ON inspection_task
    WHEN NOT EXISTS (SELECT 1 FROM inspection_task WHERE name = OLD.name)
    BEGIN DELETE FROM inspection_task_active WHERE name = OLD.name; END;",
    // The content (sha256) of each template a version names, as JSON {name: hash}; '{}' for
    // versions stored before, pinned at the next start to the templates they run with.
    "ALTER TABLE inspection_task ADD COLUMN template_hashes TEXT NOT NULL DEFAULT '{}';",
    // The audit trail (audit.rs): append-only, hash-chained, never evicted.
    "CREATE TABLE audit (
        id INTEGER PRIMARY KEY,
        at_ms INTEGER NOT NULL,
        who TEXT NOT NULL,
        operation TEXT NOT NULL,
        subject TEXT NOT NULL,
        before_sha256 TEXT NOT NULL,
        after_sha256 TEXT NOT NULL,
        reason TEXT NOT NULL,
        hash TEXT NOT NULL
    );
    CREATE TRIGGER audit_no_update BEFORE UPDATE ON audit
    BEGIN SELECT RAISE(ABORT, 'the audit trail is append-only'); END;
    CREATE TRIGGER audit_no_delete BEFORE DELETE ON audit
    BEGIN SELECT RAISE(ABORT, 'the audit trail is append-only'); END;",
    // Each task's golden set (golden.rs): lossless images with the verdict they must get.
    "CREATE TABLE golden_image (
        task TEXT NOT NULL,
        name TEXT NOT NULL,
        image_png BLOB NOT NULL,
        width INTEGER NOT NULL,
        height INTEGER NOT NULL,
        expected_passed INTEGER NOT NULL,
        sha256 TEXT NOT NULL,
        created_at_ms INTEGER NOT NULL,
        PRIMARY KEY (task, name)
    );",
    // The replay archive (archive.rs): records of production results, their frames in files
    // beside the database, the documents and templates they ran with kept by content.
    "CREATE TABLE archive_record (
        result_id INTEGER PRIMARY KEY,
        task TEXT NOT NULL,
        version INTEGER NOT NULL,
        passed INTEGER NOT NULL,
        inspected_at_ms INTEGER NOT NULL,
        response BLOB NOT NULL,
        document_sha256 TEXT NOT NULL,
        template_hashes TEXT NOT NULL,
        frame_file TEXT NOT NULL,
        frame_bytes INTEGER NOT NULL,
        frame_sha256 TEXT NOT NULL,
        width INTEGER NOT NULL,
        height INTEGER NOT NULL,
        build TEXT NOT NULL,
        settings TEXT NOT NULL,
        archived_at_ms INTEGER NOT NULL,
        label TEXT NOT NULL
    );
    CREATE INDEX archive_record_by_task ON archive_record (task, result_id);
    CREATE TABLE archive_document (sha256 TEXT PRIMARY KEY, document TEXT NOT NULL);
    CREATE TABLE archive_template (
        sha256 TEXT PRIMARY KEY,
        name TEXT NOT NULL,
        description TEXT NOT NULL,
        image_png BLOB NOT NULL,
        x INTEGER NOT NULL, y INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL,
        source_width INTEGER NOT NULL, source_height INTEGER NOT NULL,
        created_at_ms INTEGER NOT NULL
    );",
    // Values a golden image's steps must measure, as JSON [{step, value, tolerance}].
    "ALTER TABLE golden_image ADD COLUMN expected_steps TEXT NOT NULL DEFAULT '[]';",
    // A camera's place on or beside the robot (CalibrateHandEye): the ROS static transform's
    // YAML and the covariance of the transform (36 numbers, row-major).
    "CREATE TABLE camera_mount (
        camera_id TEXT PRIMARY KEY,
        mount TEXT NOT NULL CHECK (mount IN ('eye_in_hand', 'eye_to_hand')),
        ros_yaml TEXT NOT NULL,
        covariance TEXT NOT NULL,
        rms_px REAL NOT NULL,
        created_at_ms INTEGER NOT NULL
    );",
    // A pan-tilt camera's head chain (CalibratePanTilt): the two axes (12 numbers: the pan
    // axis's direction and point, then the tilt axis's) and their covariance (64); and the head
    // pose an eye-to-hand mount of such a camera holds at.
    "CREATE TABLE camera_head (
        camera_id TEXT PRIMARY KEY,
        axes TEXT NOT NULL,
        covariance TEXT NOT NULL,
        rms_px REAL NOT NULL,
        created_at_ms INTEGER NOT NULL
    );
    ALTER TABLE camera_mount ADD COLUMN head_pan_deg REAL;
    ALTER TABLE camera_mount ADD COLUMN head_tilt_deg REAL;",
    // The World Model's scene (SceneService): its objects in the base frame (position 3 and
    // covariance 9 numbers, row-major; a cylinder's radius and height or a box's edges; the
    // primitive's pose x y z qw qx qy qz), and the id counter and revision.
    "CREATE TABLE scene_object (
        id TEXT PRIMARY KEY,
        class TEXT NOT NULL CHECK (class IN ('bottle', 'glass', 'handle')),
        position TEXT NOT NULL,
        covariance TEXT NOT NULL,
        shape TEXT NOT NULL CHECK (shape IN ('cylinder', 'box')),
        dimensions TEXT NOT NULL,
        pose TEXT NOT NULL,
        observations INTEGER NOT NULL,
        misses INTEGER NOT NULL,
        source_camera TEXT NOT NULL,
        first_seen_ms INTEGER NOT NULL,
        last_seen_ms INTEGER NOT NULL
    );
    CREATE TABLE scene_state (
        id INTEGER PRIMARY KEY CHECK (id = 0),
        next_id INTEGER NOT NULL,
        revision INTEGER NOT NULL
    );",
];

#[derive(Debug)]
pub struct Store {
    connection: Mutex<Connection>,
    /// `None` for an in-memory database.
    path: Option<PathBuf>,
}

impl Store {
    /// Opens (creating when needed) the database in `data_dir` and brings its schema up to date.
    pub fn open(data_dir: &Path) -> Result<Self, StoreError> {
        std::fs::create_dir_all(data_dir).map_err(|source| StoreError::CreateDir {
            path: data_dir.into(),
            source,
        })?;
        let path = data_dir.join(DATABASE_FILE);
        let opened = Connection::open(&path).and_then(|connection| {
            connection.pragma_update(None, "journal_mode", "WAL")?;
            connection.pragma_update(None, "synchronous", "FULL")?;
            connection.busy_timeout(std::time::Duration::from_secs(5))?;
            Ok(connection)
        });
        let mut connection = opened.map_err(|source| StoreError::Open {
            path: path.clone(),
            source,
        })?;
        migrate(&mut connection, &path)?;
        Ok(Self {
            connection: Mutex::new(connection),
            path: Some(path),
        })
    }

    /// A database that lives as long as the process (nothing is kept).
    pub fn in_memory() -> Result<Self, StoreError> {
        let mut connection = Connection::open_in_memory()?;
        migrate(&mut connection, Path::new(":memory:"))?;
        Ok(Self {
            connection: Mutex::new(connection),
            path: None,
        })
    }

    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// Runs `work` with the connection on the blocking pool.
    pub async fn run<T: Send + 'static>(
        self: &Arc<Self>,
        work: impl FnOnce(&mut Connection) -> Result<T, StoreError> + Send + 'static,
    ) -> Result<T, StoreError> {
        let store = self.clone();
        tokio::task::spawn_blocking(move || store.with(work))
            .await
            .map_err(|error| StoreError::Task(error.to_string()))?
    }

    /// Runs `work` with the connection on this thread.
    pub fn with<T>(
        &self,
        work: impl FnOnce(&mut Connection) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        // A panic while holding the lock cannot leave a half-done transaction behind (SQLite
        // rolls it back when the transaction is dropped), so the connection stays usable.
        let mut connection = self
            .connection
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        work(&mut connection)
    }
}

/// Deletes the rows `select` finds for `key` (by `delete`), with the audit row `change`
/// describes, in one transaction; returns the first of them as it was, or `None` when there
/// was none (and nothing changed).
pub(crate) fn take<T>(
    connection: &mut Connection,
    select: &str,
    delete: &str,
    key: &str,
    from_row: impl FnOnce(&rusqlite::Row<'_>) -> rusqlite::Result<T>,
    actor: &audit::Actor,
    change: impl FnOnce(&T) -> audit::Change,
) -> Result<Option<T>, StoreError> {
    use rusqlite::OptionalExtension;
    let transaction = connection.transaction()?;
    let taken = transaction.query_row(select, [key], from_row).optional()?;
    if let Some(taken) = &taken {
        transaction.execute(delete, [key])?;
        audit::append(&transaction, actor, &change(taken))?;
        transaction.commit()?;
    }
    Ok(taken)
}

fn migrate(connection: &mut Connection, path: &Path) -> Result<(), StoreError> {
    let version: i64 = connection.pragma_query_value(None, "user_version", |row| row.get(0))?;
    let supported = MIGRATIONS.len() as i64;
    if version > supported {
        return Err(StoreError::TooNew {
            path: path.into(),
            found: version,
            supported,
        });
    }
    for (index, step) in MIGRATIONS.iter().enumerate().skip(version as usize) {
        let transaction = connection.transaction()?;
        transaction.execute_batch(step)?;
        transaction.pragma_update(None, "user_version", index as i64 + 1)?;
        transaction.commit()?;
    }
    Ok(())
}
