//! `[mqtt]`: inspection results published to an MQTT broker (a line's historian or MES).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid};

/// Most results held while the broker is away.
pub const MAX_MQTT_BUFFER: usize = 100_000;

/// Off unless `enabled`; rovisd starts whether or not the broker answers, and says which in
/// /readyz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MqttConfig {
    pub enabled: bool,
    /// The broker as `host:port` (plain TCP, MQTT 3.1.1).
    pub broker: String,
    /// The cell's name in every topic: `{topic_prefix}/{cell}/results/{task}` and
    /// `{topic_prefix}/{cell}/status`.
    pub cell: String,
    pub topic_prefix: String,
    /// Default `rovisd-{cell}`. The broker keeps this client's session (QoS 1 messages in
    /// flight survive a reconnect), so two rovisd must not share one.
    pub client_id: Option<String>,
    pub username: Option<String>,
    /// The password, read from a file (a mounted secret); only with `username`.
    pub password_file: Option<PathBuf>,
    /// Seconds between pings when nothing else is sent; the broker declares rovisd gone (and
    /// publishes the last will, `offline`) after 1.5 times this without a word.
    pub keep_alive_s: u64,
    /// Results held while the broker is away; beyond it new results are dropped and counted
    /// (`rovis_mqtt_dropped_total`): inspection never waits for the broker.
    pub buffer: usize,
}

impl Default for MqttConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            broker: "127.0.0.1:1883".into(),
            cell: "cell".into(),
            topic_prefix: "rovis".into(),
            client_id: None,
            username: None,
            password_file: None,
            keep_alive_s: 30,
            buffer: 1_000,
        }
    }
}

impl MqttConfig {
    /// The broker's host and port.
    pub fn broker_address(&self) -> Result<(String, u16), ConfigError> {
        let bad = || {
            invalid(
                "mqtt.broker",
                format!(
                    "'{}' is not host:port (e.g. 127.0.0.1:1883 or broker.local:1883)",
                    self.broker
                ),
            )
        };
        let (host, port) = self.broker.rsplit_once(':').ok_or_else(bad)?;
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let port: u16 = port.parse().map_err(|_| bad())?;
        if host.is_empty() || port == 0 {
            return Err(bad());
        }
        Ok((host.to_owned(), port))
    }

    pub fn client_id(&self) -> String {
        self.client_id
            .clone()
            .unwrap_or_else(|| format!("rovisd-{}", self.cell))
    }

    /// The topic a task's results go to.
    pub fn results_topic(&self, task: &str) -> String {
        format!("{}/{}/results/{task}", self.topic_prefix, self.cell)
    }

    /// The retained topic that says `online` or `offline`.
    pub fn status_topic(&self) -> String {
        format!("{}/{}/status", self.topic_prefix, self.cell)
    }

    /// The password in force, read from `password_file`.
    pub fn password(&self) -> Result<Option<String>, ConfigError> {
        let Some(path) = &self.password_file else {
            return Ok(None);
        };
        let password = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.clone(),
            source,
        })?;
        Ok(Some(password.trim_end().to_owned()))
    }

    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        if !self.enabled {
            return Ok(());
        }
        self.broker_address()?;
        // Topic levels: no wildcards, and the cell is one level.
        let level = |key: &str, value: &str, slash_allowed: bool| {
            let bad = value.is_empty()
                || value.starts_with('/')
                || value.ends_with('/')
                || value.contains(['+', '#', '\0'])
                || (!slash_allowed && value.contains('/'));
            if bad {
                Err(invalid(
                    key,
                    format!(
                        "'{value}' cannot be part of an MQTT topic: give a name without + # {}and without a leading or trailing /",
                        if slash_allowed { "" } else { "/ " }
                    ),
                ))
            } else {
                Ok(())
            }
        };
        level("mqtt.cell", &self.cell, false)?;
        level("mqtt.topic_prefix", &self.topic_prefix, true)?;
        let client_id = self.client_id();
        if client_id.is_empty() || client_id.len() > 128 {
            return Err(invalid("mqtt.client_id", "must be 1..128 characters"));
        }
        if self.password_file.is_some() && self.username.is_none() {
            return Err(invalid(
                "mqtt.password_file",
                "is set without mqtt.username; give both or neither",
            ));
        }
        if !(1..=3_600).contains(&self.keep_alive_s) {
            return Err(invalid("mqtt.keep_alive_s", "must be 1..3600 seconds"));
        }
        if !(1..=MAX_MQTT_BUFFER).contains(&self.buffer) {
            return Err(invalid(
                "mqtt.buffer",
                format!("must be 1..{MAX_MQTT_BUFFER} results"),
            ));
        }
        Ok(())
    }
}
