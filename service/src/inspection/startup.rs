//! What rovisd applies to the inspection store at start-up, after the store is open and before
//! it listens:
//!
//! - the workcell demo (`workcell_demo`, with the simulator), while a `workcell` camera is
//!   configured;
//! - every `*.toml` of `inspection.tasks_dir`, in name order: configuration as code for a fleet
//!   of cells. The folder wins: a changed file becomes the task's next version and is activated
//!   as ActivateTask would (a file equal to the latest draft activates it). An invalid file
//!   stops rovisd with its path and every violation, rather than running a cell with a task
//!   missing.

use std::path::Path;

use anyhow::Context;

use super::tasks::{activate_task, put_task};
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// The largest task file read from `inspection.tasks_dir`, bytes (PutTask's own limit applies
/// too; this only keeps a stray large file from being read whole).
const MAX_FILE_BYTES: u64 = 1024 * 1024;

pub async fn apply_at_start(state: &AppState) -> anyhow::Result<()> {
    pin_unpinned_versions(state)
        .await
        .context("pinning stored task versions to their templates")?;
    #[cfg(feature = "sim")]
    if state
        .config
        .cameras
        .iter()
        .any(|camera| camera.workcell.is_some())
    {
        super::workcell_demo::add(state)
            .await
            .context("adding the workcell's templates and tasks")?;
    }
    if let Some(folder) = &state.config.inspection.tasks_dir {
        apply_folder(state, folder).await?;
    }
    Ok(())
}

/// Versions stored before each version kept its templates' hashes are pinned to the templates
/// they run with now (a template a version names could not be deleted or replaced since).
async fn pin_unpinned_versions(state: &AppState) -> Result<(), ServiceError> {
    let templates = state.inspection.snapshot();
    let pinned = state
        .inspection
        .db(move |connection| {
            crate::store::inspection::pin_unpinned(
                connection,
                |document| {
                    super::document::from_toml(document)
                        .map(|task| super::tasks::template_hashes(&task, &templates))
                        .unwrap_or_default()
                },
                &crate::store::audit::Actor::server(),
            )
        })
        .await?;
    if pinned > 0 {
        tracing::info!(
            versions = pinned,
            "task versions pinned to their templates' content"
        );
    }
    Ok(())
}

async fn apply_folder(state: &AppState, folder: &Path) -> anyhow::Result<()> {
    let mut files: Vec<_> = std::fs::read_dir(folder)
        .with_context(|| format!("inspection.tasks_dir: cannot read {}", folder.display()))?
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| {
            path.extension()
                .is_some_and(|extension| extension == "toml")
        })
        .collect();
    files.sort();
    for path in files {
        let size = std::fs::metadata(&path).map_or(0, |metadata| metadata.len());
        anyhow::ensure!(
            size <= MAX_FILE_BYTES,
            "inspection.tasks_dir: {} is {size} bytes, more than a task document can be",
            path.display()
        );
        let document = std::fs::read_to_string(&path)
            .with_context(|| format!("inspection.tasks_dir: cannot read {}", path.display()))?;
        let response = put_task(state, &convert::toml_task_request(&document))
            .await
            .with_context(|| format!("inspection.tasks_dir: {}", path.display()))?;
        let mut task = response.task.unwrap_or_default();
        if task.version != task.active_version {
            let request = convert::activation_request(&task.name, task.version);
            match activate_task(state, &request).await {
                Ok(activated) => task = activated.task.unwrap_or_default(),
                // A file the gate refuses stays a draft: the line keeps running the version
                // that passed, and the log says why the new one did not go live.
                Err(ServiceError::GateRefused { summary, .. }) => {
                    tracing::error!(
                        file = %path.display(),
                        task = %task.name,
                        version = task.version,
                        active = task.active_version,
                        %summary,
                        "the gate refuses the tasks folder's version; it stays a draft"
                    );
                }
                Err(error) => {
                    return Err(anyhow::Error::new(error).context(format!(
                        "inspection.tasks_dir: activating {}",
                        path.display()
                    )));
                }
            }
        }
        tracing::info!(
            file = %path.display(),
            task = %task.name,
            version = task.version,
            changed = response.changed,
            "task applied from the tasks folder"
        );
    }
    Ok(())
}
