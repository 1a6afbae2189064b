//! rovisd's typed configuration, loaded in layers (`layers`): compiled-in defaults, then the
//! TOML file, then `ROVIS_SECTION__KEY` environment variables, then command-line flags. Unknown
//! keys are rejected and every value is validated at load, with messages that name the key.
//! One file per section: `server` (with `[auth]` and `[tls]`), `logging`, `storage`,
//! `inspection`, `mqtt`, `opcua`, `cameras`, `containers`; `calibration_file` reads the calibration files a
//! camera names.

mod auth;
pub mod calibration_file;
mod cameras;
mod containers;
mod inspection;
mod layers;
mod logging;
mod mqtt;
mod opcua;
pub mod redact;
mod server;
mod storage;

use std::net::SocketAddr;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use auth::{AuthConfig, DEFAULT_TOKEN_NAME, IdentityConfig, NamedToken, Role, TokenConfig};
pub use cameras::{
    CameraConfig, DriverConfig, FeatureSetting, FeatureSettingValue, FilesCameraConfig,
    GenicamCameraConfig, OpencvCameraConfig, SyntheticCameraConfig, WorkcellCameraConfig,
};
pub use containers::ContainerConfig;
pub use inspection::{InspectionConfig, MAX_HISTORY_PER_TASK};
pub use logging::{LogConfig, LogFormat};
pub use mqtt::{MAX_MQTT_BUFFER, MqttConfig};
pub use opcua::{OpcuaConfig, OpcuaSecurity, OpcuaUser};
pub use server::{DEFAULT_MAX_MESSAGE_BYTES, ServerConfig, TlsConfig};
pub use storage::StorageConfig;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub server: ServerConfig,
    pub auth: AuthConfig,
    pub tls: TlsConfig,
    pub log: LogConfig,
    pub storage: StorageConfig,
    pub inspection: InspectionConfig,
    /// Inspection results to an MQTT broker; off by default.
    pub mqtt: MqttConfig,
    /// An OPC UA server for PLCs (OPC 40100 shape); off by default.
    pub opcua: OpcuaConfig,
    /// With no config file, the synthetic stereo camera `bumblebee` (FRIEND fridge) and the
    /// synthetic headlamp camera `workcell`.
    pub cameras: Vec<CameraConfig>,
    /// Containers of the World Model besides those created through the API.
    pub containers: Vec<ContainerConfig>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            server: ServerConfig::default(),
            auth: AuthConfig::default(),
            tls: TlsConfig::default(),
            log: LogConfig::default(),
            storage: StorageConfig::default(),
            inspection: InspectionConfig::default(),
            mqtt: MqttConfig::default(),
            opcua: OpcuaConfig::default(),
            cameras: default_cameras(),
            containers: Vec::new(),
        }
    }
}

/// With the simulator, the FRIEND stereo camera and the headlamp workcell, so a bare rovisd
/// shows both papers' cells; without it, none (a real cell configures its own).
fn default_cameras() -> Vec<CameraConfig> {
    cameras_by_default(cfg!(feature = "sim"))
}

fn cameras_by_default(simulator: bool) -> Vec<CameraConfig> {
    if simulator {
        vec![
            CameraConfig::synthetic("bumblebee"),
            CameraConfig::workcell("workcell"),
        ]
    } else {
        Vec::new()
    }
}

impl Config {
    /// Checks every section; the first problem is reported with its key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.server.validate()?;
        self.storage.validate()?;
        self.auth.validate(self.tls.client_ca_path.is_some())?;
        let anonymous_opcua =
            (self.opcua.enabled && self.opcua.allow_anonymous).then_some(self.opcua.listen);
        self.auth.validate_exposure(&self.server, anonymous_opcua)?;
        self.tls.validate()?;
        self.tls.validate_identities(&self.server)?;
        cameras::validate(&self.cameras, cfg!(feature = "sim"))?;
        self.inspection.validate()?;
        self.mqtt.validate()?;
        self.opcua.validate()?;
        validate_containers(&self.containers)
    }
}

/// Each container's keys, and names unique among them.
fn validate_containers(containers: &[ContainerConfig]) -> Result<(), ConfigError> {
    let mut names = std::collections::BTreeSet::new();
    for (index, container) in containers.iter().enumerate() {
        container.validate(index)?;
        if !names.insert(container.name.as_str()) {
            return Err(invalid(
                format!("containers[{index}].name"),
                format!("'{}' is used by two containers", container.name),
            ));
        }
    }
    Ok(())
}

/// What went wrong while loading the configuration: always names the file, variable or key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("config file {path} is not valid TOML: {source}")]
    Parse {
        path: PathBuf,
        source: toml::de::Error,
    },
    #[error("environment variable {name}: {reason}")]
    Environment { name: String, reason: String },
    #[error("invalid configuration (defaults + file + ROVIS_* environment): {0}")]
    Schema(toml::de::Error),
    #[error("invalid configuration: {key}: {reason}")]
    Invalid { key: String, reason: String },
}

/// Names users give (camera ids, containers): 1..64 lowercase letters, digits, '-' and '_', so
/// they are safe in URLs, file names and logs.
pub fn is_safe_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
}

fn invalid(key: impl Into<String>, reason: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        reason: reason.into(),
    }
}

/// Values from the command line, applied last.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub grpc_addr: Option<SocketAddr>,
    pub http_addr: Option<SocketAddr>,
    pub log_format: Option<LogFormat>,
    pub data_dir: Option<PathBuf>,
}

#[cfg(test)]
mod tests;
