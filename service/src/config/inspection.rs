//! `[inspection]`: task documents applied at start and the result history.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid};

/// Largest `inspection.history_per_task`: results are small, but a history is for looking
/// back over a shift, not an archive.
pub const MAX_HISTORY_PER_TASK: u32 = 10_000;

/// Largest `inspection.max_tasks`.
pub const MAX_TASKS: u32 = 100_000;

/// Largest `inspection.task_versions_kept`.
pub const MAX_TASK_VERSIONS_KEPT: u32 = 10_000;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InspectionConfig {
    /// Task documents (`*.toml`) applied at start-up, in name order: configuration as code for
    /// a fleet of cells. A changed file becomes the task's next version; an invalid one stops
    /// rovisd with its violations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tasks_dir: Option<PathBuf>,
    /// Results kept per task (newest first), with a thumbnail each; 0 keeps none.
    pub history_per_task: u32,
    /// Versions kept per task, the newest (the one inspections run) always among them; older
    /// ones are deleted when a new version is stored.
    pub task_versions_kept: u32,
    /// Tasks stored at most (each keeps its versions and history); PutTask of a new name
    /// beyond it is refused.
    pub max_tasks: u32,
    /// Golden images per task at most (each is a lossless frame in the database; 40 of 14 MP
    /// are about 1 GB).
    pub max_golden_images: u32,
    /// The most work one inspection may cost, in millions of pixel visits as estimated from
    /// its parameters, templates and frame before it runs (`rovis_vision::inspect::cost`); the
    /// shipped tasks cost 20 to 110 on 14 MP frames.
    pub max_work_mpx: f64,
    /// The most memory one inspection's step may allocate, megabytes, estimated likewise
    /// (turned template copies of a rotation search included).
    pub max_memory_mb: f64,
    /// The replay archive's size at most, megabytes: production results each task's
    /// `[archive]` policy keeps, with their frame lossless (a 14 MP frame is 10 to 30 MB as
    /// PNG). Past it the oldest records go first; 0 archives nothing. The audit trail and the
    /// history are not part of it.
    pub archive_max_mb: u64,
    /// Results waiting for the archive writer at most (each holds its frame in memory); one
    /// more is not archived, counted in `rovis_archive_dropped_total`. The writer runs at a low
    /// priority beside inspections and never delays a verdict.
    pub archive_queue: u32,
}

/// The largest archive, megabytes.
const MAX_ARCHIVE_MB: u64 = 1_000_000;

/// The most results waiting to be archived (64 frames of 14 MP are 2.7 GB of memory).
const MAX_ARCHIVE_QUEUE: u32 = 64;

impl Default for InspectionConfig {
    fn default() -> Self {
        Self {
            tasks_dir: None,
            history_per_task: 200,
            task_versions_kept: 50,
            max_tasks: 256,
            max_golden_images: 100,
            max_work_mpx: 4000.0,
            max_memory_mb: 768.0,
            archive_max_mb: 2048,
            archive_queue: 4,
        }
    }
}

impl InspectionConfig {
    /// What one inspection may cost.
    pub fn budget(&self) -> rovis_vision::inspect::cost::Budget {
        rovis_vision::inspect::cost::Budget {
            work_mpx: self.max_work_mpx,
            memory_mb: self.max_memory_mb,
        }
    }

    /// A bounded history and budget, and an existing tasks folder.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        for (key, value, most) in [
            ("inspection.max_work_mpx", self.max_work_mpx, 1e6),
            ("inspection.max_memory_mb", self.max_memory_mb, 65_536.0),
        ] {
            if !(value.is_finite() && value > 0.0 && value <= most) {
                return Err(invalid(key, format!("{value} is not in (0, {most}]")));
            }
        }
        if !(1..=10_000).contains(&self.max_golden_images) {
            return Err(invalid(
                "inspection.max_golden_images",
                format!("{} is not in 1..=10000", self.max_golden_images),
            ));
        }
        if !(1..=MAX_TASKS).contains(&self.max_tasks) {
            return Err(invalid(
                "inspection.max_tasks",
                format!("{} is not in 1..{MAX_TASKS}", self.max_tasks),
            ));
        }
        if self.archive_max_mb > MAX_ARCHIVE_MB {
            return Err(invalid(
                "inspection.archive_max_mb",
                format!(
                    "{} is more than {MAX_ARCHIVE_MB} (1 TB)",
                    self.archive_max_mb
                ),
            ));
        }
        if !(1..=MAX_ARCHIVE_QUEUE).contains(&self.archive_queue) {
            return Err(invalid(
                "inspection.archive_queue",
                format!("{} is not in 1..{MAX_ARCHIVE_QUEUE}", self.archive_queue),
            ));
        }
        if self.history_per_task > MAX_HISTORY_PER_TASK {
            return Err(invalid(
                "inspection.history_per_task",
                format!(
                    "{} is more than {MAX_HISTORY_PER_TASK}",
                    self.history_per_task
                ),
            ));
        }
        if !(1..=MAX_TASK_VERSIONS_KEPT).contains(&self.task_versions_kept) {
            return Err(invalid(
                "inspection.task_versions_kept",
                format!(
                    "{} is not in 1..{MAX_TASK_VERSIONS_KEPT}",
                    self.task_versions_kept
                ),
            ));
        }
        if let Some(folder) = &self.tasks_dir
            && !folder.is_dir()
        {
            return Err(invalid(
                "inspection.tasks_dir",
                format!("{} is not a folder", folder.display()),
            ));
        }
        Ok(())
    }
}
