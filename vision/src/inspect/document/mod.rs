//! Task documents read: TOML (as users write them) or JSON (as the API carries them) into a
//! [`Task`], a wrong field named by its path (`steps[1].min`). What is read is not yet
//! checked: [`Task::violations`] reports every semantic problem at once. Writing is serde's
//! (`toml::to_string(&task)`), in the same form.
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

use serde::Deserialize;

use super::task::{ArchivePolicy, GatePolicy, PassRule, Step, StepKind, Task, Violation};

/// The document's top level as read, its steps still raw (each is read by its kind).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    pass: PassRule,
    #[serde(default)]
    gate: GatePolicy,
    #[serde(default)]
    archive: ArchivePolicy,
    steps: Vec<serde_json::Value>,
}

impl Task {
    /// Reads TOML; a syntax error names `document`, with the line and column.
    pub fn from_toml(text: &str) -> Result<Self, Violation> {
        let table: toml::Table =
            toml::from_str(text).map_err(|error| violation("document", error))?;
        Self::from_value(serde_json::to_value(table).map_err(|error| violation("document", error))?)
    }

    pub fn from_json(text: &str) -> Result<Self, Violation> {
        Self::from_value(serde_json::from_str(text).map_err(|error| violation("document", error))?)
    }

    /// Reads the document's JSON form: the top level, then each step by its `kind`.
    pub fn from_value(value: serde_json::Value) -> Result<Self, Violation> {
        let raw: RawTask = serde_path_to_error::deserialize(value)
            .map_err(|error| violation(&at_path("document", error.path()), error.inner()))?;
        let steps = raw
            .steps
            .into_iter()
            .enumerate()
            .map(|(index, step)| read_step(&format!("steps[{index}]"), step))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            name: raw.name,
            description: raw.description,
            pass: raw.pass,
            gate: raw.gate,
            archive: raw.archive,
            steps,
        })
    }

    /// The canonical stored form.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}

/// One step's table: its `name` and `kind` taken out, the rest read as that kind.
fn read_step(at: &str, mut step: serde_json::Value) -> Result<Step, Violation> {
    let kinds = StepKind::KINDS.join(", ");
    let table = step
        .as_object_mut()
        .ok_or_else(|| violation(at, "a step is a table of its name, kind and parameters"))?;
    let kind = table
        .remove("kind")
        .and_then(|kind| kind.as_str().map(str::to_owned))
        .ok_or_else(|| {
            violation(
                &format!("{at}.kind"),
                format!("is required: one of {kinds}"),
            )
        })?;
    let name = match table.remove("name") {
        Some(serde_json::Value::String(name)) => name,
        Some(_) => return Err(violation(&format!("{at}.name"), "must be text")),
        None => return Err(violation(&format!("{at}.name"), "is required")),
    };
    let mut track = serde_path_to_error::Track::new();
    let parameters = serde_path_to_error::Deserializer::new(step, &mut track);
    let kind = StepKind::deserialize_kind(&kind, parameters)
        .ok_or_else(|| {
            violation(
                &format!("{at}.kind"),
                format!("'{kind}' is not a step kind; one of {kinds}"),
            )
        })?
        .map_err(|error| violation(&at_path(at, &track.path()), error))?;
    Ok(Step { name, kind })
}

/// `within.path`, or `within` itself for the root.
fn at_path(within: &str, path: &serde_path_to_error::Path) -> String {
    let path = path.to_string();
    match (within, path.as_str()) {
        (_, "." | "") => within.to_owned(),
        ("document", _) => path,
        _ => format!("{within}.{path}"),
    }
}

fn violation(path: &str, message: impl ToString) -> Violation {
    Violation {
        path: path.to_owned(),
        message: message.to_string(),
    }
}

#[cfg(test)]
mod tests;
