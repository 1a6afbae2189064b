//! The inspection task document: what users write (TOML, or JSON through the API), parsed
//! with the path of any wrong field, checked for every semantic problem at once, and turned
//! into the vision crate's typed [`Task`].
//!
//! ```toml
//! name = "screw"
//! description = "adjusting screw height above its base"
//! [[steps]]
//! name = "base"
//! kind = "locate"
//! template = "screw_base"
//! [[steps]]
//! name = "height"
//! kind = "height_range"
//! fixture = "base"
//! region = [2934, 564, 140, 520]   # x, y, width, height in the template's source image
//! min = 270
//! max = 320
//! ```

use rovis_vision::inspect::{PassRule, Step, Task};
use serde::{Deserialize, Serialize};

use crate::error::{FieldViolation, ServiceError};

mod overrides;
mod steps;
mod to_step;

pub use overrides::with_overrides;
pub use steps::*;
use to_step::Checker;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskDocument {
    pub name: String,
    pub description: String,
    /// Which steps decide the verdict; absent: every step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pass: Option<PassDocument>,
    pub steps: Vec<StepDocument>,
}

/// `[pass]`: the steps whose verdicts make the task's (the others are measured and shown, and
/// do not fail the part), and whether `all` of them must pass or `any` one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassDocument {
    pub steps: Vec<String>,
    #[serde(default)]
    pub rule: PassMode,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PassMode {
    #[default]
    All,
    Any,
}

/// The document's top level as read, its steps still raw (each is parsed by its kind).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    pass: Option<PassDocument>,
    steps: Vec<serde_json::Value>,
}

impl TaskDocument {
    /// Parses TOML, naming the field of a type error (a syntax error names `document`, with
    /// the line and column).
    pub fn from_toml(text: &str) -> Result<Self, ServiceError> {
        let table: toml::Table = toml::from_str(text)
            .map_err(|error| ServiceError::invalid("document", error.to_string()))?;
        let value = serde_json::to_value(table)
            .map_err(|error| ServiceError::invalid("document", error.to_string()))?;
        Self::from_value(value)
    }

    pub fn from_json(text: &str) -> Result<Self, ServiceError> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|error| ServiceError::invalid("document", error.to_string()))?;
        Self::from_value(value)
    }

    /// The document from its JSON form: the top level, then each step by its `kind`, every
    /// error with the path of its field.
    pub fn from_value(value: serde_json::Value) -> Result<Self, ServiceError> {
        let raw: RawTask = serde_path_to_error::deserialize(value).map_err(|error| {
            ServiceError::invalid(
                path_or(&error.path().to_string(), "document"),
                error.inner().to_string(),
            )
        })?;
        let kinds = StepDocument::KINDS.join(", ");
        let mut steps = Vec::with_capacity(raw.steps.len());
        for (index, mut step) in raw.steps.into_iter().enumerate() {
            let at = format!("steps[{index}]");
            let kind = step
                .as_object_mut()
                .and_then(|table| table.remove("kind"))
                .and_then(|kind| kind.as_str().map(str::to_owned))
                .ok_or_else(|| {
                    ServiceError::invalid(
                        format!("{at}.kind"),
                        format!("is required: one of {kinds}"),
                    )
                })?;
            let parsed = StepDocument::parse(&kind, step).ok_or_else(|| {
                ServiceError::invalid(
                    format!("{at}.kind"),
                    format!("'{kind}' is not a step kind; one of {kinds}"),
                )
            })?;
            steps.push(parsed.map_err(|error| {
                let inner = error.path().to_string();
                ServiceError::invalid(
                    if inner == "." || inner.is_empty() {
                        at.clone()
                    } else {
                        format!("{at}.{inner}")
                    },
                    error.inner().to_string(),
                )
            })?);
        }
        Ok(Self {
            name: raw.name,
            description: raw.description,
            pass: raw.pass,
            steps,
        })
    }

    /// The canonical stored form.
    pub fn to_toml(&self) -> Result<String, ServiceError> {
        toml::to_string(self)
            .map_err(|error| ServiceError::Internal(format!("task to TOML: {error}")))
    }

    /// The typed task, or every violation at once (name, parameters, references, templates
    /// `known` lacks).
    pub fn to_task(&self, known: impl Fn(&str) -> bool) -> Result<Task, ServiceError> {
        let mut checker = Checker::default();
        checker.check(
            crate::config::is_safe_name(&self.name),
            "name".into(),
            format!(
                "'{}' must be 1..64 lowercase letters, digits, '-' or '_'",
                self.name
            ),
        );
        checker.check(
            self.description.chars().count() <= 500,
            "description".into(),
            "is longer than 500 characters",
        );
        checker.check(
            self.steps.len() <= 64,
            "steps".into(),
            "a task has at most 64 steps",
        );
        let steps: Vec<Step> = self
            .steps
            .iter()
            .enumerate()
            .map(|(index, step)| step.to_step(index, &mut checker))
            .collect();
        let task = Task {
            name: self.name.clone(),
            steps,
            pass: match &self.pass {
                None => PassRule::All,
                Some(PassDocument {
                    steps,
                    rule: PassMode::All,
                }) => PassRule::AllOf(steps.clone()),
                Some(PassDocument {
                    steps,
                    rule: PassMode::Any,
                }) => PassRule::AnyOf(steps.clone()),
            },
        };
        checker
            .violations
            .extend(task.violations(known).into_iter().map(FieldViolation::from));
        if checker.violations.is_empty() {
            Ok(task)
        } else {
            Err(ServiceError::InvalidArgument {
                violations: checker.violations,
            })
        }
    }
}

fn path_or(path: &str, whole: &str) -> String {
    if path == "." || path.is_empty() {
        whole.to_owned()
    } else {
        path.to_owned()
    }
}

#[cfg(test)]
mod tests;
