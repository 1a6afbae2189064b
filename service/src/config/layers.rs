//! The layers: compiled-in defaults, then the TOML file, then `ROVIS_SECTION__KEY`
//! environment variables, then command-line flags.

use std::collections::BTreeMap;
use std::path::Path;

use super::{Config, ConfigError, Overrides, invalid};

/// The prefix of environment variables that override config keys.
const ENV_PREFIX: &str = "ROVIS_";
/// Separates the section from the key in an environment variable name.
const ENV_SEPARATOR: &str = "__";

impl Config {
    /// Loads the layers. `environment` is passed in (not read here) so tests need not touch the
    /// process environment; only `ROVIS_SECTION__KEY` variables (with a double underscore) count.
    pub fn load(
        file: Option<&Path>,
        environment: &BTreeMap<String, String>,
        overrides: &Overrides,
    ) -> Result<Self, ConfigError> {
        let mut merged = toml::Value::try_from(Config::default())
            .map_err(|error| invalid("defaults", error.to_string()))?;
        if let Some(path) = file {
            let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
                path: path.into(),
                source,
            })?;
            let from_file: toml::Value =
                toml::from_str(&text).map_err(|source| ConfigError::Parse {
                    path: path.into(),
                    source,
                })?;
            // The debug endpoints (SimulationService, ground truth) belong to the embedded
            // synthetic demo; a deployment's file turns them on only by saying so.
            set_path(
                &mut merged,
                &["server".to_owned(), "debug_endpoints".to_owned()],
                toml::Value::Boolean(false),
            )
            .map_err(|reason| invalid("server.debug_endpoints", reason))?;
            merge(&mut merged, from_file);
        }
        for (name, raw) in environment {
            let Some(path) = name
                .strip_prefix(ENV_PREFIX)
                .filter(|rest| rest.contains(ENV_SEPARATOR))
            else {
                continue;
            };
            let keys: Vec<String> = path.split(ENV_SEPARATOR).map(str::to_lowercase).collect();
            if keys.iter().any(String::is_empty) {
                return Err(ConfigError::Environment {
                    name: name.clone(),
                    reason: "empty section or key".into(),
                });
            }
            let value = env_value(&merged, &keys, raw);
            set_path(&mut merged, &keys, value).map_err(|reason| ConfigError::Environment {
                name: name.clone(),
                reason,
            })?;
        }
        let mut config: Config = merged.try_into().map_err(ConfigError::Schema)?;
        if let Some(address) = overrides.grpc_addr {
            config.server.grpc_addr = address;
        }
        if let Some(address) = overrides.http_addr {
            config.server.http_addr = address;
        }
        if let Some(format) = overrides.log_format {
            config.log.format = format;
        }
        if let Some(data_dir) = &overrides.data_dir {
            config.storage.data_dir = data_dir.clone();
        }
        config.validate()?;
        Ok(config)
    }
}

/// Deep-merges `overlay` into `base`: tables merge key by key, anything else is replaced.
fn merge(base: &mut toml::Value, overlay: toml::Value) {
    match (base, overlay) {
        (toml::Value::Table(base_table), toml::Value::Table(overlay_table)) => {
            for (key, value) in overlay_table {
                match base_table.get_mut(&key) {
                    Some(existing) => merge(existing, value),
                    None => {
                        base_table.insert(key, value);
                    }
                }
            }
        }
        (base, overlay) => *base = overlay,
    }
}

/// An environment value as the key's type wants it. A key that takes a string gets the text
/// verbatim: `ROVIS_AUTH__TOKEN=123456` is the token "123456" and `'abc'` keeps its quotes
/// (read as TOML, the first would be a number that aborts the start, and the second would
/// silently lose them). Any other key (numbers, booleans, arrays) reads the text as a TOML
/// value. Which kind a key is comes from trying: the config deserializes with the string in
/// place, or it does not.
fn env_value(merged: &toml::Value, keys: &[String], raw: &str) -> toml::Value {
    let verbatim = toml::Value::String(raw.to_owned());
    let mut trial = merged.clone();
    let takes_string =
        set_path(&mut trial, keys, verbatim.clone()).is_ok() && trial.try_into::<Config>().is_ok();
    if takes_string {
        verbatim
    } else {
        parse_env_value(raw)
    }
}

/// The text as a TOML value when it parses as one, else as a plain string (the schema then
/// names the key whose type it does not fit).
fn parse_env_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("value = {raw}"))
        .ok()
        .and_then(|mut table| table.remove("value"))
        .unwrap_or_else(|| toml::Value::String(raw.to_owned()))
}

fn set_path(root: &mut toml::Value, keys: &[String], value: toml::Value) -> Result<(), String> {
    let Some((last, parents)) = keys.split_last() else {
        return Err("no key".into());
    };
    let mut current = root;
    for key in parents {
        let toml::Value::Table(table) = current else {
            return Err(format!("'{key}' is not inside a table"));
        };
        current = table
            .entry(key.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    let toml::Value::Table(table) = current else {
        return Err(format!("cannot set '{last}': its parent is not a table"));
    };
    table.insert(last.clone(), value);
    Ok(())
}
