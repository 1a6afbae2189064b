//! Task documents at the service's edge: read (TOML, or JSON through the API) into the vision
//! crate's one task model with every error at its field's path, and checked for what the
//! service adds to the model's own checks (its name rule, sizes). The model, its step kinds,
//! parameters, defaults and ranges are `rovis_vision::inspect` (steps.rs, task.rs).

use rovis_vision::inspect::{Task, Violation};

use crate::error::{FieldViolation, ServiceError};

mod overrides;

pub use overrides::with_overrides;

/// Reads TOML, naming the field of a type error (a syntax error names `document`, with the
/// line and column).
pub fn from_toml(text: &str) -> Result<Task, ServiceError> {
    Task::from_toml(text).map_err(refused)
}

pub fn from_json(text: &str) -> Result<Task, ServiceError> {
    Task::from_json(text).map_err(refused)
}

pub fn from_value(value: serde_json::Value) -> Result<Task, ServiceError> {
    Task::from_value(value).map_err(refused)
}

/// The canonical stored form.
pub fn to_toml(task: &Task) -> Result<String, ServiceError> {
    task.to_toml()
        .map_err(|error| ServiceError::Internal(format!("task to TOML: {error}")))
}

/// The task if it is valid, or every violation at once: the service's rules for its name,
/// description and length, then the model's (parameters, references, templates `known`
/// lacks).
pub fn validated(task: Task, known: impl Fn(&str) -> bool) -> Result<Task, ServiceError> {
    let mut violations = Vec::new();
    let mut check = |ok: bool, field: &str, description: String| {
        if !ok {
            violations.push(FieldViolation {
                field: field.into(),
                description,
            });
        }
    };
    check(
        crate::config::is_safe_name(&task.name),
        "name",
        format!(
            "'{}' must be 1..64 lowercase letters, digits, '-' or '_'",
            task.name
        ),
    );
    check(
        task.description.chars().count() <= 500,
        "description",
        "is longer than 500 characters".into(),
    );
    check(
        task.steps.len() <= 64,
        "steps",
        "a task has at most 64 steps".into(),
    );
    violations.extend(task.violations(known).into_iter().map(FieldViolation::from));
    if violations.is_empty() {
        Ok(task)
    } else {
        Err(ServiceError::InvalidArgument { violations })
    }
}

fn refused(violation: Violation) -> ServiceError {
    ServiceError::InvalidArgument {
        violations: vec![violation.into()],
    }
}

#[cfg(test)]
mod tests;
