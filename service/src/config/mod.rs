//! rovisd's typed configuration, loaded in layers: compiled-in defaults, then the TOML file,
//! then `ROVIS_SECTION__KEY` environment variables, then command-line flags. Unknown keys are
//! rejected and every value is validated at load, with messages that name the key.

pub mod calibration_file;
mod containers;

pub use containers::ContainerConfig;

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// A 14 MP frame (4608x3288, 3 bytes per pixel) is 45.5 MB; the default message limit fits it
/// with room for encoding overhead and a second eye's metadata.
pub const DEFAULT_MAX_MESSAGE_BYTES: u32 = 64 * 1024 * 1024;
/// The smallest message limit that still carries a 14 MP raw frame.
const MIN_MAX_MESSAGE_BYTES: u32 = 4608 * 3288 * 3 + 64 * 1024;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub server: ServerConfig,
    pub auth: AuthConfig,
    pub tls: TlsConfig,
    pub log: LogConfig,
    pub storage: StorageConfig,
    pub inspection: InspectionConfig,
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
            cameras: vec![
                CameraConfig::synthetic("bumblebee"),
                CameraConfig::workcell("workcell"),
            ],
            containers: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerConfig {
    /// gRPC listen address; port 0 picks a free port (the bound address is logged).
    pub grpc_addr: SocketAddr,
    /// HTTP listen address (health, metrics, JSON, debug).
    pub http_addr: SocketAddr,
    /// Requests in flight at once over gRPC and HTTP together; more are refused at once with
    /// RESOURCE_EXHAUSTED / HTTP 503 rather than queued. Health checks are never refused.
    pub max_concurrent_requests: u32,
    /// Largest gRPC message accepted or sent, in bytes.
    pub max_message_bytes: u32,
    /// Upper bound on any request's duration; a client's shorter grpc-timeout wins.
    pub request_timeout_ms: u64,
    /// How long a frame request waits for a camera that has not delivered a frame yet.
    pub frame_wait_ms: u64,
    /// Threads for CPU-heavy work (encoding, vision); 0 means one per core.
    pub cpu_workers: u32,
    /// Serves the simulation controls and ground truth (SimulationService, /v1/debug/...).
    pub debug_endpoints: bool,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            grpc_addr: SocketAddr::from(([127, 0, 0, 1], 50051)),
            http_addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            max_concurrent_requests: 64,
            max_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
            request_timeout_ms: 30_000,
            frame_wait_ms: 2_000,
            cpu_workers: 0,
            debug_endpoints: true,
        }
    }
}

/// Optional bearer-token authentication for gRPC (`authorization` metadata) and HTTP (header).
/// Health and readiness stay open so that orchestrators can probe without a secret.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuthConfig {
    pub token: Option<String>,
    /// A file holding the token (trailing whitespace ignored); keeps secrets out of the config.
    pub token_file: Option<PathBuf>,
}

/// TLS for both listeners, on when a certificate is configured.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TlsConfig {
    /// PEM certificate chain.
    pub cert_path: Option<PathBuf>,
    /// PEM private key.
    pub key_path: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    pub format: LogFormat,
    /// A tracing-subscriber filter such as "info" or "rovis_service=debug,info".
    pub filter: String,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            format: LogFormat::Text,
            filter: "info".into(),
        }
    }
}

/// Where what users create (taught object examples, ...) is kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StorageConfig {
    /// Directory of the SQLite database `rovis.sqlite`, created when missing; a relative path
    /// is relative to the working directory.
    pub data_dir: PathBuf,
}

impl Default for StorageConfig {
    fn default() -> Self {
        Self {
            data_dir: PathBuf::from("rovis-data"),
        }
    }
}

/// Largest `inspection.history_per_task`: results are small, but a history is for looking
/// back over a shift, not an archive.
pub const MAX_HISTORY_PER_TASK: u32 = 10_000;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InspectionConfig {
    /// Task documents (`*.toml`) applied at start-up, in name order: configuration as code for
    /// a fleet of cells. A changed file becomes the task's next version; an invalid one stops
    /// rovisd with its violations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tasks_dir: Option<PathBuf>,
    /// Results kept per task (newest first), with a thumbnail each; 0 keeps none.
    pub history_per_task: u32,
}

impl Default for InspectionConfig {
    fn default() -> Self {
        Self {
            tasks_dir: None,
            history_per_task: 200,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LogFormat {
    Text,
    Json,
}

/// One camera. Exactly one of the driver tables (`synthetic`, `workcell`, `files`, `opencv`)
/// is given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Name used in every request: lowercase letters, digits, '-' and '_'.
    pub id: String,
    #[serde(default)]
    pub description: String,
    /// Frames per second; unset: 10, or 1 for the workcell camera (a 14 MP frame takes about
    /// 0.2 s to render).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_rate_hz: Option<f64>,
    /// First wait before reopening a failed device; doubles per failure up to the maximum.
    #[serde(default = "default_reconnect_initial_ms")]
    pub reconnect_initial_ms: u64,
    #[serde(default = "default_reconnect_max_ms")]
    pub reconnect_max_ms: u64,
    /// Calibration of a `files` or `opencv` camera: a folder with OpenCV's intrinsics.yml (and
    /// extrinsics.yml for a stereo camera) or ROS camera_info left.yaml (and right.yaml), or one
    /// YAML file with every key. Synthetic cameras know theirs exactly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub synthetic: Option<SyntheticCameraConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workcell: Option<WorkcellCameraConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub files: Option<FilesCameraConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opencv: Option<OpencvCameraConfig>,
}

fn default_reconnect_initial_ms() -> u64 {
    100
}
fn default_reconnect_max_ms() -> u64 {
    5_000
}

impl CameraConfig {
    /// A synthetic stereo camera with default scene and illumination.
    pub fn synthetic(id: &str) -> Self {
        Self {
            id: id.into(),
            description: "synthetic Bumblebee-like stereo camera looking into a FRIEND fridge"
                .into(),
            frame_rate_hz: None,
            reconnect_initial_ms: default_reconnect_initial_ms(),
            reconnect_max_ms: default_reconnect_max_ms(),
            calibration: None,
            synthetic: Some(SyntheticCameraConfig::default()),
            workcell: None,
            files: None,
            opencv: None,
        }
    }

    /// The synthetic workcell camera over headlamp assemblies, cycling good and defective ones.
    pub fn workcell(id: &str) -> Self {
        Self {
            description: "synthetic 14 MP camera over the headlamp workcell: good and defective assemblies in turn".into(),
            synthetic: None,
            workcell: Some(WorkcellCameraConfig::default()),
            ..Self::synthetic(id)
        }
    }

    /// Frames per second in force.
    pub fn frame_rate_hz(&self) -> f64 {
        self.frame_rate_hz
            .unwrap_or(if self.workcell.is_some() { 1.0 } else { 10.0 })
    }

    /// The driver this camera uses, once validated.
    pub fn driver(&self) -> Option<DriverConfig<'_>> {
        match (&self.synthetic, &self.workcell, &self.files, &self.opencv) {
            (Some(synthetic), None, None, None) => Some(DriverConfig::Synthetic(synthetic)),
            (None, Some(workcell), None, None) => Some(DriverConfig::Workcell(workcell)),
            (None, None, Some(files), None) => Some(DriverConfig::Files(files)),
            (None, None, None, Some(opencv)) => Some(DriverConfig::Opencv(opencv)),
            _ => None,
        }
    }
}

/// The driver section of a camera.
#[derive(Debug, Clone, Copy)]
pub enum DriverConfig<'a> {
    Synthetic(&'a SyntheticCameraConfig),
    Workcell(&'a WorkcellCameraConfig),
    Files(&'a FilesCameraConfig),
    Opencv(&'a OpencvCameraConfig),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SyntheticCameraConfig {
    pub illuminance_lux: f64,
    pub color_temperature_k: f64,
    /// Initial head pose; positive tilt looks down.
    pub pan_deg: f64,
    pub tilt_deg: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel along each axis (anti-aliasing); 1..4.
    pub supersampling: u32,
}

impl Default for SyntheticCameraConfig {
    fn default() -> Self {
        Self {
            illuminance_lux: 570.0,
            color_temperature_k: 4000.0,
            pan_deg: 0.0,
            tilt_deg: 15.0,
            seed: 1,
            width: 1024,
            height: 768,
            supersampling: 2,
        }
    }
}

/// The headlamp workcell, synthetic: a 4608x3288 colour camera over one assembly per frame,
/// `good_per_defect` good ones, then a defective one, through every defect the paper's four
/// tasks look for; the housing's play and the light vary per frame (from the seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorkcellCameraConfig {
    pub seed: u64,
    pub good_per_defect: u32,
}

impl Default for WorkcellCameraConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            good_per_defect: 1,
        }
    }
}

/// Replays images from a folder in name order, looping. A folder with `left*` and `right*`
/// files is a stereo camera (pairs matched by the rest of the name); otherwise every image is a frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilesCameraConfig {
    pub path: PathBuf,
}

/// Anything OpenCV's VideoCapture opens: a device index ("0"), a file, an RTSP URL, or a GStreamer pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpencvCameraConfig {
    pub source: String,
    /// Requested capture size; the device may choose another.
    #[serde(default)]
    pub width: Option<u32>,
    #[serde(default)]
    pub height: Option<u32>,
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
            set_path(&mut merged, &keys, parse_env_value(raw)).map_err(|reason| {
                ConfigError::Environment {
                    name: name.clone(),
                    reason,
                }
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

    /// Checks every value that types alone cannot.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let server = &self.server;
        if server.max_concurrent_requests == 0 {
            return Err(invalid(
                "server.max_concurrent_requests",
                "must be at least 1",
            ));
        }
        if server.max_message_bytes < MIN_MAX_MESSAGE_BYTES {
            return Err(invalid(
                "server.max_message_bytes",
                format!(
                    "{} is too small for a 14 MP frame; use at least {MIN_MAX_MESSAGE_BYTES}",
                    server.max_message_bytes
                ),
            ));
        }
        if server.request_timeout_ms == 0 || server.frame_wait_ms == 0 {
            return Err(invalid(
                "server.request_timeout_ms / frame_wait_ms",
                "must be positive",
            ));
        }
        if server.grpc_addr == server.http_addr && server.grpc_addr.port() != 0 {
            return Err(invalid(
                "server.http_addr",
                "must differ from server.grpc_addr",
            ));
        }
        if self.storage.data_dir.as_os_str().is_empty() {
            return Err(invalid(
                "storage.data_dir",
                "is empty; give a directory for the database",
            ));
        }
        if let Some(token) = &self.auth.token
            && token.trim().is_empty()
        {
            return Err(invalid(
                "auth.token",
                "is empty; remove it to turn authentication off",
            ));
        }
        if self.auth.token.is_some() && self.auth.token_file.is_some() {
            return Err(invalid(
                "auth.token_file",
                "give either auth.token or auth.token_file, not both",
            ));
        }
        match (&self.tls.cert_path, &self.tls.key_path) {
            (Some(_), None) => {
                return Err(invalid("tls.key_path", "is required with tls.cert_path"));
            }
            (None, Some(_)) => {
                return Err(invalid("tls.cert_path", "is required with tls.key_path"));
            }
            _ => {}
        }
        let mut seen = std::collections::BTreeSet::new();
        for (index, camera) in self.cameras.iter().enumerate() {
            let key = |field: &str| format!("cameras[{index}].{field}");
            if !is_safe_name(&camera.id) {
                return Err(invalid(
                    key("id"),
                    format!(
                        "'{}' must be 1..64 lowercase letters, digits, '-' or '_'",
                        camera.id
                    ),
                ));
            }
            if !seen.insert(camera.id.as_str()) {
                return Err(invalid(
                    key("id"),
                    format!("'{}' is used by two cameras", camera.id),
                ));
            }
            let rate = camera.frame_rate_hz();
            if !(rate > 0.0 && rate <= 240.0) {
                return Err(invalid(
                    key("frame_rate_hz"),
                    format!("{rate} must be in (0, 240]"),
                ));
            }
            if camera.reconnect_initial_ms == 0
                || camera.reconnect_max_ms < camera.reconnect_initial_ms
            {
                return Err(invalid(
                    key("reconnect_max_ms"),
                    "needs 0 < reconnect_initial_ms <= reconnect_max_ms",
                ));
            }
            match camera.driver() {
                None => {
                    return Err(invalid(
                        format!("cameras[{index}] ('{}')", camera.id),
                        "give exactly one driver table: [cameras.synthetic], [cameras.workcell], [cameras.files] or [cameras.opencv]",
                    ));
                }
                Some(DriverConfig::Synthetic(synthetic)) => {
                    if camera.calibration.is_some() {
                        return Err(invalid(
                            key("calibration"),
                            "a synthetic camera knows its calibration exactly; remove the key",
                        ));
                    }
                    let illumination = rovis_vision::sim::Illumination {
                        illuminance_lux: synthetic.illuminance_lux,
                        color_temperature_k: synthetic.color_temperature_k,
                    };
                    illumination
                        .validated()
                        .map_err(|error| invalid(key("synthetic"), error.to_string()))?;
                    if !(16..=8192).contains(&synthetic.width)
                        || !(16..=8192).contains(&synthetic.height)
                    {
                        return Err(invalid(
                            key("synthetic.width/height"),
                            "must be 16..8192 pixels",
                        ));
                    }
                    if !(1..=4).contains(&synthetic.supersampling) {
                        return Err(invalid(key("synthetic.supersampling"), "must be 1..4"));
                    }
                    rovis_vision::sim::PanTiltLimits::SIMULATED_HEAD
                        .check(rovis_vision::sim::PanTilt {
                            pan_deg: synthetic.pan_deg,
                            tilt_deg: synthetic.tilt_deg,
                        })
                        .map_err(|error| invalid(key("synthetic"), error.to_string()))?;
                }
                Some(DriverConfig::Workcell(_)) => {
                    if camera.calibration.is_some() {
                        return Err(invalid(
                            key("calibration"),
                            "the workcell camera is not calibrated (inspection works in pixels); remove the key",
                        ));
                    }
                }
                Some(DriverConfig::Files(files)) => {
                    if files.path.as_os_str().is_empty() {
                        return Err(invalid(key("files.path"), "is empty"));
                    }
                }
                Some(DriverConfig::Opencv(opencv)) => {
                    if opencv.source.trim().is_empty() {
                        return Err(invalid(key("opencv.source"), "is empty"));
                    }
                }
            }
            if let Some(path) = &camera.calibration {
                crate::config::calibration_file::load(path)
                    .map_err(|reason| invalid(key("calibration"), reason))?;
            }
        }
        if self.inspection.history_per_task > MAX_HISTORY_PER_TASK {
            return Err(invalid(
                "inspection.history_per_task",
                format!(
                    "{} is more than {MAX_HISTORY_PER_TASK}",
                    self.inspection.history_per_task
                ),
            ));
        }
        if let Some(folder) = &self.inspection.tasks_dir
            && !folder.is_dir()
        {
            return Err(invalid(
                "inspection.tasks_dir",
                format!("{} is not a folder", folder.display()),
            ));
        }
        let mut names = std::collections::BTreeSet::new();
        for (index, container) in self.containers.iter().enumerate() {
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

    /// The bearer token in force, read from `auth.token_file` when given.
    pub fn auth_token(&self) -> Result<Option<String>, ConfigError> {
        if let Some(path) = &self.auth.token_file {
            let token = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
                path: path.clone(),
                source,
            })?;
            let token = token.trim_end().to_owned();
            if token.is_empty() {
                return Err(invalid(
                    "auth.token_file",
                    format!("{} is empty", path.display()),
                ));
            }
            return Ok(Some(token));
        }
        Ok(self.auth.token.clone())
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

/// An environment value is read as a TOML value when it parses as one (numbers, booleans,
/// arrays), and as a plain string otherwise, so `ROVIS_SERVER__GRPC_ADDR=0.0.0.0:50051` works unquoted.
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

#[cfg(test)]
mod tests {
    use super::*;

    fn environment(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs
            .iter()
            .map(|(name, value)| (name.to_string(), value.to_string()))
            .collect()
    }

    fn write(text: &str) -> tempfile::NamedTempFile {
        let file = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(file.path(), text).unwrap();
        file
    }

    #[test]
    fn no_file_gives_the_synthetic_bumblebee_and_workcell() {
        let config = Config::load(None, &BTreeMap::new(), &Overrides::default()).unwrap();
        let ids: Vec<&str> = config
            .cameras
            .iter()
            .map(|camera| camera.id.as_str())
            .collect();
        assert_eq!(ids, ["bumblebee", "workcell"]);
        assert!(matches!(
            config.cameras[0].driver(),
            Some(DriverConfig::Synthetic(_))
        ));
        assert!(matches!(
            config.cameras[1].driver(),
            Some(DriverConfig::Workcell(_))
        ));
        // Rendering 14 MP takes a while: the workcell's rate defaults lower.
        assert_eq!(config.cameras[0].frame_rate_hz(), 10.0);
        assert_eq!(config.cameras[1].frame_rate_hz(), 1.0);
        assert_eq!(config.inspection.history_per_task, 200);
        assert_eq!(config.server.grpc_addr.to_string(), "127.0.0.1:50051");
        assert_eq!(config.server.http_addr.to_string(), "127.0.0.1:8080");
    }

    #[test]
    fn layers_apply_in_order_file_environment_flags() {
        let file = write(
            r#"
            [server]
            grpc_addr = "0.0.0.0:6000"
            max_concurrent_requests = 8
            [[cameras]]
            id = "left-arm"
            [cameras.files]
            path = "/data/run1"
            "#,
        );
        let env = environment(&[
            ("ROVIS_SERVER__MAX_CONCURRENT_REQUESTS", "16"),
            ("ROVIS_SERVER__HTTP_ADDR", "0.0.0.0:9000"),
            ("ROVIS_SERVER", "http://ignored-client-variable"),
            ("PATH", "/usr/bin"),
        ]);
        let overrides = Overrides {
            grpc_addr: Some("127.0.0.1:0".parse().unwrap()),
            ..Default::default()
        };
        let config = Config::load(Some(file.path()), &env, &overrides).unwrap();
        assert_eq!(
            config.server.grpc_addr.to_string(),
            "127.0.0.1:0",
            "flag beats file"
        );
        assert_eq!(
            config.server.http_addr.to_string(),
            "0.0.0.0:9000",
            "environment beats default"
        );
        assert_eq!(
            config.server.max_concurrent_requests, 16,
            "environment beats file"
        );
        assert_eq!(
            config.cameras.len(),
            1,
            "a file's cameras replace the default camera"
        );
        assert!(matches!(
            config.cameras[0].driver(),
            Some(DriverConfig::Files(_))
        ));
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let typo = write("[server]\ngrpc_adr = \"127.0.0.1:1\"\n");
        let error =
            Config::load(Some(typo.path()), &BTreeMap::new(), &Overrides::default()).unwrap_err();
        assert!(error.to_string().contains("grpc_adr"), "{error}");

        let env = environment(&[("ROVIS_SERVER__MAX_CONCURRENT_REQUESTS", "0")]);
        let error = Config::load(None, &env, &Overrides::default()).unwrap_err();
        assert!(
            error.to_string().contains("server.max_concurrent_requests"),
            "{error}"
        );

        let two_drivers = write(
            "[[cameras]]\nid = \"x\"\n[cameras.files]\npath = \"/tmp\"\n[cameras.opencv]\nsource = \"0\"\n",
        );
        let error = Config::load(
            Some(two_drivers.path()),
            &BTreeMap::new(),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(error.to_string().contains("exactly one driver"), "{error}");

        let dark = write("[[cameras]]\nid = \"sim\"\n[cameras.synthetic]\nilluminance_lux = 0.0\n");
        let error =
            Config::load(Some(dark.path()), &BTreeMap::new(), &Overrides::default()).unwrap_err();
        assert!(error.to_string().contains("illuminance_lux"), "{error}");

        let duplicate = write(
            "[[cameras]]\nid = \"a\"\n[cameras.synthetic]\n[[cameras]]\nid = \"a\"\n[cameras.synthetic]\n",
        );
        let error = Config::load(
            Some(duplicate.path()),
            &BTreeMap::new(),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(error.to_string().contains("used by two cameras"), "{error}");

        let small = environment(&[("ROVIS_SERVER__MAX_MESSAGE_BYTES", "1000")]);
        let error = Config::load(None, &small, &Overrides::default()).unwrap_err();
        assert!(error.to_string().contains("14 MP"), "{error}");

        let calibrated_workcell = write(
            "[[cameras]]\nid = \"w\"\ncalibration = \"/tmp\"\n[cameras.workcell]\nseed = 3\n",
        );
        let error = Config::load(
            Some(calibrated_workcell.path()),
            &BTreeMap::new(),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(
            error.to_string().contains("cameras[0].calibration"),
            "{error}"
        );
        for (variable, value, named) in [
            (
                "ROVIS_INSPECTION__TASKS_DIR",
                "/no/such/folder",
                "inspection.tasks_dir",
            ),
            (
                "ROVIS_INSPECTION__HISTORY_PER_TASK",
                "1000000",
                "inspection.history_per_task",
            ),
        ] {
            let error = Config::load(
                None,
                &environment(&[(variable, value)]),
                &Overrides::default(),
            )
            .unwrap_err();
            assert!(error.to_string().contains(named), "{error}");
        }
    }

    #[test]
    fn the_kubernetes_config_map_holds_a_valid_config() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/kubernetes/configmap.yaml");
        let yaml = std::fs::read_to_string(path).unwrap();
        let embedded: String = yaml
            .lines()
            .skip_while(|line| !line.trim_start().starts_with("rovis.toml: |"))
            .skip(1)
            .map(|line| format!("{}\n", line.strip_prefix("    ").unwrap_or(line)))
            .collect();
        let file = write(&embedded);
        let config =
            Config::load(Some(file.path()), &BTreeMap::new(), &Overrides::default()).unwrap();
        assert!(!config.server.debug_endpoints);
        assert_eq!(
            config.server.http_addr.to_string(),
            "0.0.0.0:8080",
            "probes reach it from outside the pod"
        );
    }

    #[test]
    fn the_example_config_in_deploy_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/rovis.toml");
        let config = Config::load(Some(&path), &BTreeMap::new(), &Overrides::default()).unwrap();
        assert!(config.cameras.iter().any(|camera| camera.id == "bumblebee"));
        assert!(
            config
                .cameras
                .iter()
                .any(|camera| camera.id == "workcell" && camera.frame_rate_hz() == 1.0)
        );
    }
}
