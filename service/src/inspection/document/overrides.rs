//! `STEP.PARAM=VALUE` overrides of a stored task (offline testing with other parameters).

use rovis_vision::inspect::Task;

use crate::error::ServiceError;

/// Overrides one request may carry: one per parameter of a few steps, far more than offline
/// testing sets at once.
pub const MAX_OVERRIDES: usize = 64;
/// Longest override value, bytes: a number, a word, or a short list (a region, a hue range).
/// The request's own limit is the image's (64 MiB), and a TOML value parses into many times
/// its size, so a value is held to what a parameter can be before it is parsed.
pub const MAX_OVERRIDE_VALUE_BYTES: usize = 256;
/// Longest step or parameter name, bytes (step names are at most 64 characters).
const MAX_NAME_BYTES: usize = 256;

/// The document with `STEP.PARAM=VALUE` overrides applied (values in TOML syntax), each
/// checked like the document itself; a bad override names `overrides[i]`. Sizes are checked
/// before anything is parsed.
pub fn with_overrides(
    document: &Task,
    overrides: &[(String, String, String)],
) -> Result<Task, ServiceError> {
    if overrides.is_empty() {
        return Ok(document.clone());
    }
    if overrides.len() > MAX_OVERRIDES {
        return Err(ServiceError::invalid(
            "overrides",
            format!("{} overrides, at most {MAX_OVERRIDES}", overrides.len()),
        ));
    }
    for (index, (step, parameter, raw)) in overrides.iter().enumerate() {
        if raw.len() > MAX_OVERRIDE_VALUE_BYTES {
            return Err(ServiceError::invalid(
                format!("overrides[{index}].value"),
                format!(
                    "is {} bytes, at most {MAX_OVERRIDE_VALUE_BYTES}: an override sets one parameter",
                    raw.len()
                ),
            ));
        }
        if step.len() > MAX_NAME_BYTES || parameter.len() > MAX_NAME_BYTES {
            return Err(ServiceError::invalid(
                format!("overrides[{index}]"),
                format!("step and parameter names are at most {MAX_NAME_BYTES} bytes"),
            ));
        }
    }
    let mut value = serde_json::to_value(document)
        .map_err(|error| ServiceError::Internal(format!("task to JSON: {error}")))?;
    for (index, (step, parameter, raw)) in overrides.iter().enumerate() {
        let field = format!("overrides[{index}]");
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("value = {raw}"))
            .ok()
            .and_then(|mut table| table.remove("value"))
            .ok_or_else(|| {
                ServiceError::invalid(
                    field.clone(),
                    format!("'{raw}' is not a value (write numbers as 4 or 0.5, text in quotes)"),
                )
            })?;
        let steps = value
            .get_mut("steps")
            .and_then(serde_json::Value::as_array_mut)
            .ok_or_else(|| ServiceError::Internal("task without steps".into()))?;
        let target = steps
            .iter_mut()
            .find(|candidate| candidate.get("name").and_then(|name| name.as_str()) == Some(step))
            .ok_or_else(|| {
                ServiceError::invalid(field.clone(), format!("the task has no step '{step}'"))
            })?;
        if parameter == "name" || parameter == "kind" {
            return Err(ServiceError::invalid(
                field,
                "a step's name and kind cannot be overridden",
            ));
        }
        let json = serde_json::to_value(parsed)
            .map_err(|error| ServiceError::invalid(field.clone(), error.to_string()))?;
        if let Some(object) = target.as_object_mut() {
            object.insert(parameter.clone(), json);
        }
    }
    super::from_value(value).map_err(|error| {
        ServiceError::invalid(
            "overrides",
            format!("the overridden task is invalid: {error}"),
        )
    })
}
