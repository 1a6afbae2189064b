//! `STEP.PARAM=VALUE` overrides of a stored task (offline testing with other parameters).

use super::TaskDocument;
use crate::error::ServiceError;

/// The document with `STEP.PARAM=VALUE` overrides applied (values in TOML syntax), each
/// checked like the document itself; a bad override names `overrides[i]`.
pub fn with_overrides(
    document: &TaskDocument,
    overrides: &[(String, String, String)],
) -> Result<TaskDocument, ServiceError> {
    if overrides.is_empty() {
        return Ok(document.clone());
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
    TaskDocument::from_value(value).map_err(|error| {
        ServiceError::invalid(
            "overrides",
            format!("the overridden task is invalid: {error}"),
        )
    })
}
