//! The workcell demo, while a `workcell` camera is configured: the templates of the paper's four
//! tasks (cut from the nominal synthetic assembly) and the tasks themselves
//! (`deploy/tasks/*.toml`, compiled in), each added only when absent: a user's new versions of
//! them stand (a deleted one comes back at the next start while the camera is configured).

use rovis_sim::headlamp::{HeadlampAssembly, TEMPLATES, Variation, headlamp};

use super::tasks::put_task;
use super::templates::template_row;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// The paper's four inspection tasks of the headlamp workcell: name and document.
pub const BUILT_IN_TASKS: [(&str, &str); 4] = [
    (
        "housing",
        include_str!("../../../deploy/tasks/housing.toml"),
    ),
    ("screw", include_str!("../../../deploy/tasks/screw.toml")),
    (
        "lwr_drive",
        include_str!("../../../deploy/tasks/lwr_drive.toml"),
    ),
    (
        "bulb_holder",
        include_str!("../../../deploy/tasks/bulb_holder.toml"),
    ),
];

/// The built-in tasks as typed tasks (they are valid: a unit test of the workcell says so).
pub fn built_in_tasks() -> Result<Vec<(&'static str, rovis_vision::inspect::Task)>, ServiceError> {
    BUILT_IN_TASKS
        .iter()
        .map(|(name, document)| {
            let task =
                super::document::validated(super::document::from_toml(document)?, |template| {
                    TEMPLATES.iter().any(|spec| spec.name == template)
                })?;
            Ok((*name, task))
        })
        .collect()
}

pub(super) async fn add(state: &AppState) -> Result<(), ServiceError> {
    let inspection = &state.inspection;
    let present = inspection.snapshot();
    let missing: Vec<_> = TEMPLATES
        .iter()
        .filter(|spec| !present.contains_key(spec.name))
        .copied()
        .collect();
    if !missing.is_empty() {
        let rows = state
            .cpu
            .run(move || {
                let nominal =
                    headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1).map_err(|error| {
                        ServiceError::vision_failure(error, "rendering the nominal assembly")
                    })?;
                missing
                    .iter()
                    .map(|spec| {
                        template_row(
                            spec.name.to_owned(),
                            spec.description.to_owned(),
                            &nominal.image,
                            spec.rect,
                        )
                    })
                    .collect::<Result<Vec<_>, _>>()
            })
            .await??;
        for (row, cut) in rows {
            // The workcell's own templates are not held to the users' quota.
            let stored = inspection.insert_template(row, cut, usize::MAX).await?;
            tracing::info!(template = %stored.name, "workcell template added");
        }
    }
    for (name, document) in BUILT_IN_TASKS {
        let exists = inspection
            .db(move |connection| crate::store::inspection::task(connection, name, 0))
            .await?
            .is_some();
        if !exists {
            put_task(state, &convert::toml_task_request(document)).await?;
        }
    }
    Ok(())
}
