//! `[[cameras]]`: each camera with its one driver table (synthetic, workcell, files, opencv).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid, is_safe_name};

/// The slowest camera a configuration may describe: one frame per 1000 s. The frame period is
/// the reciprocal, and a tiny rate's would overflow `Duration` at start.
const MIN_FRAME_RATE_HZ: f64 = 0.001;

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
    /// A camera that renders on demand (synthetic) keeps capturing at its frame rate this long
    /// after its last reader, so that a client calling in a loop finds a fresh frame instead
    /// of waiting for a render; 0 renders for each request only. Idle after that, it costs
    /// nothing. Real capture devices always capture.
    #[serde(default = "default_keep_warm_ms")]
    pub keep_warm_ms: u64,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub genicam: Option<GenicamCameraConfig>,
}

fn default_reconnect_initial_ms() -> u64 {
    100
}
fn default_reconnect_max_ms() -> u64 {
    5_000
}
fn default_keep_warm_ms() -> u64 {
    2_000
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
            keep_warm_ms: default_keep_warm_ms(),
            calibration: None,
            synthetic: Some(SyntheticCameraConfig::default()),
            workcell: None,
            files: None,
            opencv: None,
            genicam: None,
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
        let drivers = [
            self.synthetic.as_ref().map(DriverConfig::Synthetic),
            self.workcell.as_ref().map(DriverConfig::Workcell),
            self.files.as_ref().map(DriverConfig::Files),
            self.opencv.as_ref().map(DriverConfig::Opencv),
            self.genicam.as_ref().map(DriverConfig::Genicam),
        ];
        let mut given = drivers.into_iter().flatten();
        match (given.next(), given.next()) {
            (Some(driver), None) => Some(driver),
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
    Genicam(&'a GenicamCameraConfig),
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

/// A GenICam camera (GigE Vision, USB3 Vision) through Aravis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenicamCameraConfig {
    /// The device: its Aravis id ("Basler-21234567"), serial number, IP address or MAC address
    /// (`rovis cameras --discover` lists them).
    pub device: String,
    /// Features written at every open, in this order (PixelFormat before Width, a selector
    /// before what it selects): `[{ name = "ExposureTime", value = 5000.0 }]`. Each is checked
    /// against the device's declared range, as a request's would be.
    #[serde(default)]
    pub features: Vec<FeatureSetting>,
    /// Frame buffers Aravis fills; more absorb a slow reader, each costs one payload.
    #[serde(default = "default_buffers")]
    pub buffers: u32,
    /// GigE Vision: ask the camera to resend lost packets.
    #[serde(default = "default_true")]
    pub packet_resend: bool,
    /// GigE Vision: wait after a resend request before asking again.
    #[serde(default = "default_packet_timeout_ms")]
    pub packet_timeout_ms: u64,
    /// GigE Vision: how long a frame missing packets is kept open after its last packet.
    #[serde(default = "default_frame_retention_ms")]
    pub frame_retention_ms: u64,
    /// GigE Vision: the receive socket's buffer (unset: Aravis's automatic size).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub socket_buffer_bytes: Option<u32>,
    /// With no complete frame for this long, the camera counts as gone: it is closed and
    /// reopened (with the camera's backoff), its health showing the outage. A triggered camera
    /// is instead asked a feature this often, and the wait for a triggered frame is this long.
    #[serde(default = "default_frame_timeout_ms")]
    pub frame_timeout_ms: u64,
    /// How frames are started: "continuous" (the device streams at its own rate), "software"
    /// (one exposure per Trigger call, the one inspected) or a line ("Line0") for a hardware
    /// trigger.
    #[serde(default = "default_trigger")]
    pub trigger: String,
    /// A hardware trigger's edge or level (TriggerActivation: "RisingEdge", "FallingEdge").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trigger_activation: Option<String>,
}

fn default_trigger() -> String {
    "continuous".into()
}

fn default_buffers() -> u32 {
    8
}
fn default_true() -> bool {
    true
}
fn default_packet_timeout_ms() -> u64 {
    20
}
fn default_frame_retention_ms() -> u64 {
    100
}
fn default_frame_timeout_ms() -> u64 {
    2_000
}

/// One feature written at open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureSetting {
    pub name: String,
    pub value: FeatureSettingValue,
}

/// A feature's value as TOML gives it; the device's declaration decides whether it fits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FeatureSettingValue {
    Boolean(bool),
    Integer(i64),
    Float(f64),
    Text(String),
}

fn needs_simulator(index: usize, camera: &CameraConfig) -> ConfigError {
    invalid(
        format!("cameras[{index}] ('{}')", camera.id),
        "the synthetic and workcell drivers are the simulator's, and this rovisd is built without \
         it (cargo feature `sim`): use [cameras.files] or [cameras.opencv], or a default build",
    )
}

fn validate_genicam(
    genicam: &GenicamCameraConfig,
    key: &dyn Fn(&str) -> String,
) -> Result<(), ConfigError> {
    if genicam.device.trim().is_empty() {
        return Err(invalid(
            key("genicam.device"),
            "is empty: give the device's id, serial number or address (`rovis cameras --discover` lists them)",
        ));
    }
    if !(2..=64).contains(&genicam.buffers) {
        return Err(invalid(key("genicam.buffers"), "must be 2..64"));
    }
    if !(100..=60_000).contains(&genicam.frame_timeout_ms) {
        return Err(invalid(
            key("genicam.frame_timeout_ms"),
            "must be 100..60000",
        ));
    }
    if genicam.packet_timeout_ms > 10_000 || genicam.frame_retention_ms > 10_000 {
        return Err(invalid(
            key("genicam.packet_timeout_ms/frame_retention_ms"),
            "must be at most 10000",
        ));
    }
    let is_name = |text: &str| !text.is_empty() && text.chars().all(|c| c.is_ascii_alphanumeric());
    if !is_name(&genicam.trigger) {
        return Err(invalid(
            key("genicam.trigger"),
            format!(
                "'{}' is not a trigger: \"continuous\", \"software\" or a line name like \"Line0\"",
                genicam.trigger
            ),
        ));
    }
    if let Some(activation) = &genicam.trigger_activation
        && !is_name(activation)
    {
        return Err(invalid(
            key("genicam.trigger_activation"),
            format!("'{activation}' is not a TriggerActivation entry like \"RisingEdge\""),
        ));
    }
    for (index, feature) in genicam.features.iter().enumerate() {
        if feature.name.trim().is_empty() {
            return Err(invalid(
                key(&format!("genicam.features[{index}].name")),
                "is empty",
            ));
        }
    }
    Ok(())
}

/// Every camera's keys, and ids unique among them; a `simulator` of false (a build without the
/// `sim` feature) refuses the simulator's drivers.
pub(super) fn validate(cameras: &[CameraConfig], simulator: bool) -> Result<(), ConfigError> {
    let mut seen = std::collections::BTreeSet::new();
    for (index, camera) in cameras.iter().enumerate() {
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
        if !(MIN_FRAME_RATE_HZ..=240.0).contains(&rate) {
            return Err(invalid(
                key("frame_rate_hz"),
                format!("{rate} must be in [{MIN_FRAME_RATE_HZ}, 240]"),
            ));
        }
        if camera.reconnect_initial_ms == 0 || camera.reconnect_max_ms < camera.reconnect_initial_ms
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
                    "give exactly one driver table: [cameras.synthetic], [cameras.workcell], [cameras.files], [cameras.opencv] or [cameras.genicam]",
                ));
            }
            Some(DriverConfig::Synthetic(_) | DriverConfig::Workcell(_)) if !simulator => {
                return Err(needs_simulator(index, camera));
            }
            #[cfg(not(feature = "sim"))]
            Some(DriverConfig::Synthetic(_) | DriverConfig::Workcell(_)) => {
                return Err(needs_simulator(index, camera));
            }
            #[cfg(feature = "sim")]
            Some(DriverConfig::Synthetic(synthetic)) => {
                if camera.calibration.is_some() {
                    return Err(invalid(
                        key("calibration"),
                        "a synthetic camera knows its calibration exactly; remove the key",
                    ));
                }
                let illumination = rovis_sim::Illumination {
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
                rovis_vision::pan_tilt::PanTiltLimits::SIMULATED_HEAD
                    .check(rovis_vision::pan_tilt::PanTilt {
                        pan_deg: synthetic.pan_deg,
                        tilt_deg: synthetic.tilt_deg,
                    })
                    .map_err(|error| invalid(key("synthetic"), error.to_string()))?;
            }
            #[cfg(feature = "sim")]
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
            Some(DriverConfig::Genicam(genicam)) => validate_genicam(genicam, &key)?,
        }
        if let Some(path) = &camera.calibration {
            crate::config::calibration_file::load(path)
                .map_err(|reason| invalid(key("calibration"), reason))?;
        }
    }
    Ok(())
}
