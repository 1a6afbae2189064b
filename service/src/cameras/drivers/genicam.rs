//! GenICam cameras (GigE Vision, USB3 Vision) through Aravis: the cell's industrial camera.
//!
//! The device paces itself; each capture takes the newest complete frame Aravis has received
//! and gives every older buffer back, so a reader slower than the camera never sees a stale
//! frame. A frame that arrived incomplete (packets lost after resends) is counted and skipped:
//! it is never published, so never inspected. Silence longer than `frame_timeout_ms` is a
//! failure: the actor closes the device and reopens it with backoff, and health shows it.

use std::time::{Duration, Instant, SystemTime};

use opencv::core::Mat;
use opencv::prelude::*;
use rovis_genicam::{
    BayerCell, Buffer, BufferStatus, Camera, Error, Feature, FeatureError, FeatureValue,
    PixelFormat, Stream, StreamTuning,
};
use rovis_vision::encoding::{BayerPattern, Packing, RawLayout, from_raw};

use crate::cameras::driver::{
    CameraDescription, CameraDriver, Capture, CaptureMetadata, ControlError, Eye,
};
use crate::config::{FeatureSettingValue, GenicamCameraConfig};
use crate::model::camera::{DeviceFrame, FeatureRequest, TransportCounters};

/// How the camera's frames start, read once from the config's `trigger`.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Acquisition {
    Continuous,
    Software,
    /// Each frame started by this input line (a hardware trigger).
    Line(String),
}

impl Acquisition {
    fn of(trigger: &str) -> Self {
        if trigger.eq_ignore_ascii_case("continuous") {
            Acquisition::Continuous
        } else if trigger.eq_ignore_ascii_case("software") {
            Acquisition::Software
        } else {
            Acquisition::Line(trigger.to_owned())
        }
    }

    fn line(&self) -> Option<&str> {
        match self {
            Acquisition::Line(line) => Some(line),
            _ => None,
        }
    }
}

pub struct GenicamDriver {
    config: GenicamCameraConfig,
    acquisition: Acquisition,
    description: String,
    open: Option<Open>,
    size: (u32, u32),
    /// Incomplete frames over the driver's life; packet counters of streams already closed.
    incomplete_frames: u64,
    closed_streams: TransportCounters,
    /// When a triggered camera last showed it is there (a frame, or an answered feature).
    alive_at: Instant,
}

/// How long a line-triggered camera's capture looks for a frame.
const TRIGGERED_POLL: Duration = Duration::from_millis(20);

/// An open device and its running stream.
struct Open {
    camera: Camera,
    stream: Stream,
    payload: usize,
    exposure_us: u32,
    gain_db: f64,
}

impl GenicamDriver {
    pub fn new(config: &GenicamCameraConfig, description: &str) -> Self {
        Self {
            config: config.clone(),
            acquisition: Acquisition::of(&config.trigger),
            description: description.to_owned(),
            open: None,
            size: (0, 0),
            incomplete_frames: 0,
            closed_streams: TransportCounters::default(),
            alive_at: Instant::now(),
        }
    }

    /// Puts the device in the configured acquisition mode: free running, or each frame
    /// started by the software trigger or a line. Selector and activation are set where the
    /// device has them.
    fn arm(&self, camera: &Camera) -> Result<(), Error> {
        let text = |value: &str| FeatureValue::Text(value.into());
        let optional = |name: &str, value: FeatureValue| match camera.set(name, &value) {
            Err(Error::Feature(FeatureError::Unknown { .. })) => Ok(()),
            other => other.map(|_| ()),
        };
        let source = match &self.acquisition {
            Acquisition::Continuous => return optional("TriggerMode", text("Off")),
            Acquisition::Software => "Software",
            Acquisition::Line(line) => line,
        };
        optional("TriggerSelector", text("FrameStart"))?;
        camera.set("TriggerMode", &text("On"))?;
        camera.set("TriggerSource", &text(source))?;
        if let Some(activation) = &self.config.trigger_activation {
            camera.set("TriggerActivation", &text(activation))?;
        }
        Ok(())
    }

    fn tuning(&self) -> StreamTuning {
        StreamTuning {
            packet_resend: self.config.packet_resend,
            packet_timeout: Duration::from_millis(self.config.packet_timeout_ms),
            frame_retention: Duration::from_millis(self.config.frame_retention_ms),
            socket_buffer_bytes: self.config.socket_buffer_bytes,
            ..StreamTuning::default()
        }
    }

    /// Creates the stream for the present payload, starts acquisition, and keeps the camera
    /// open with the size, exposure and gain now in force.
    fn start(&mut self, camera: Camera) -> Result<(), Error> {
        let stream = camera.stream(self.config.buffers as usize, &self.tuning())?;
        let payload = camera.payload()?;
        camera.start_acquisition()?;
        let (exposure_us, gain_db) = exposure_and_gain(&camera);
        self.size = frame_size(&camera).unwrap_or(self.size);
        self.open = Some(Open {
            camera,
            stream,
            payload,
            exposure_us,
            gain_db,
        });
        Ok(())
    }

    /// Stops acquisition and starts again with a new stream, after a feature changed the
    /// frame's size or format. The old stream goes first: the device sends to one stream
    /// channel, which the new stream then takes.
    fn restart_stream(&mut self) -> Result<(), Error> {
        let Open { camera, stream, .. } = self.open.take().ok_or_else(not_open)?;
        let _ = camera.stop_acquisition();
        self.closed_streams = add(self.closed_streams, stream_counters(&stream));
        drop(stream);
        self.start(camera)
    }

    fn set_feature(&mut self, name: &str, value: &FeatureValue) -> Result<Feature, Error> {
        let open = self.open.as_mut().ok_or_else(not_open)?;
        let feature = match open.camera.set(name, value) {
            // Size and format are locked while acquiring on most devices: stop, set, restart.
            Err(Error::Feature(FeatureError::Unavailable { .. })) => {
                open.camera.stop_acquisition()?;
                let result = open.camera.set(name, value);
                let started = open.camera.start_acquisition();
                let feature = result?;
                started?;
                feature
            }
            other => other?,
        };
        let open = self.open.as_mut().ok_or_else(not_open)?;
        if open.camera.payload()? != open.payload {
            self.restart_stream()?;
        } else {
            (open.exposure_us, open.gain_db) = exposure_and_gain(&open.camera);
            self.size = frame_size(&open.camera).unwrap_or(self.size);
        }
        Ok(feature)
    }

    /// The newest complete buffer of those received, counting and giving back the others;
    /// waits up to `timeout` for one.
    fn newest_complete<'a>(
        stream: &'a Stream,
        timeout: Duration,
        incomplete: &mut u64,
    ) -> Option<Buffer<'a>> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let first = stream.pop(left)?;
            let mut newest = None;
            for buffer in std::iter::once(first).chain(std::iter::from_fn(|| stream.try_pop())) {
                if buffer.status() == BufferStatus::Complete {
                    newest = Some(buffer);
                } else {
                    *incomplete += 1;
                }
            }
            if newest.is_some() {
                return newest;
            }
        }
    }
}

fn not_open() -> Error {
    Error::Device("the camera is not open (it is reconnecting)".into())
}

fn add(a: TransportCounters, b: TransportCounters) -> TransportCounters {
    TransportCounters {
        incomplete_frames: a.incomplete_frames + b.incomplete_frames,
        missing_packets: a.missing_packets + b.missing_packets,
        resend_requests: a.resend_requests + b.resend_requests,
        resent_packets: a.resent_packets + b.resent_packets,
    }
}

fn stream_counters(stream: &Stream) -> TransportCounters {
    let statistics = stream.statistics();
    TransportCounters {
        incomplete_frames: 0,
        missing_packets: statistics.get("n_missing_packets"),
        resend_requests: statistics.get("n_resend_requests"),
        resent_packets: statistics.get("n_resent_packets"),
    }
}

/// The exposure and gain in force, for each frame's metadata (read once per change, not per
/// frame: each read is a round trip to the device).
fn exposure_and_gain(camera: &Camera) -> (u32, f64) {
    let number = |name: &str| number(camera, name);
    let exposure = number("ExposureTime").or_else(|| number("ExposureTimeAbs"));
    let gain = number("Gain").or_else(|| number("GainRaw"));
    (
        exposure.map_or(0, |us| us.clamp(0.0, u32::MAX as f64) as u32),
        gain.unwrap_or(0.0),
    )
}

/// The frame size the device is set to (ListCameras shows it before the next frame).
fn frame_size(camera: &Camera) -> Option<(u32, u32)> {
    let integer = |name: &str| u32::try_from(number(camera, name)? as i64).ok();
    Some((integer("Width")?, integer("Height")?))
}

/// A numeric feature's present value; None when the device lacks it or cannot say.
fn number(camera: &Camera, name: &str) -> Option<f64> {
    match camera.feature(name).ok()?.value? {
        FeatureValue::Float(value) => Some(value),
        FeatureValue::Integer(value) => Some(value as f64),
        _ => None,
    }
}

fn feature_value(value: &FeatureSettingValue) -> FeatureValue {
    match value {
        FeatureSettingValue::Boolean(flag) => FeatureValue::Boolean(*flag),
        FeatureSettingValue::Integer(number) => FeatureValue::Integer(*number),
        FeatureSettingValue::Float(number) => FeatureValue::Float(*number),
        FeatureSettingValue::Text(text) => FeatureValue::Text(text.clone()),
    }
}

fn packed(packing: rovis_genicam::Packing) -> Packing {
    match packing {
        rovis_genicam::Packing::GigE { bits } => Packing::GigE { bits },
        rovis_genicam::Packing::Lsb { bits } => Packing::Lsb { bits },
    }
}

/// How a frame's pixel format is read into an image.
fn layout(format: PixelFormat) -> Option<RawLayout> {
    let pattern = |cell| match cell {
        BayerCell::Rggb => BayerPattern::Rggb,
        BayerCell::Bggr => BayerPattern::Bggr,
        BayerCell::Grbg => BayerPattern::Grbg,
        BayerCell::Gbrg => BayerPattern::Gbrg,
    };
    Some(match format {
        PixelFormat::Mono8 => RawLayout::Gray8,
        PixelFormat::Mono16 { bits } => RawLayout::Gray16 { bits },
        PixelFormat::Bayer8 { cell } => RawLayout::Bayer(pattern(cell)),
        PixelFormat::Bayer16 { cell, bits } => RawLayout::Bayer16 {
            pattern: pattern(cell),
            bits,
        },
        PixelFormat::MonoPacked { packing } => RawLayout::GrayPacked {
            packing: packed(packing),
        },
        PixelFormat::BayerPacked { cell, packing } => RawLayout::BayerPacked {
            pattern: pattern(cell),
            packing: packed(packing),
        },
        PixelFormat::Rgb8 => RawLayout::Rgb8,
        PixelFormat::Bgr8 => RawLayout::Bgr8,
        PixelFormat::Other(_) => return None,
    })
}

/// The buffer's image in the vision crate's 8-bit BGR: the one copy between the receive buffer
/// and the vision input (the conversion writes the new image; the buffer is read in place).
fn image(buffer: &Buffer<'_>) -> Result<(Mat, PixelFormat), String> {
    let format = buffer.pixel_format();
    let layout = layout(format).ok_or_else(|| {
        format!(
            "the camera sends {}, which rovisd does not read: set PixelFormat to Mono8, a Bayer \
             8/10/12/16-bit format (packed or not), Mono10/12/16 (packed or not), RGB8 or BGR8",
            format.name()
        )
    })?;
    let (width, height) = (buffer.width(), buffer.height());
    let needed = layout.bytes_for(u64::from(width) * u64::from(height)) as usize;
    let data = buffer.data();
    let pixels = data.get(..needed).ok_or_else(|| {
        format!(
            "a {width}x{height} {} frame needs {needed} bytes, the buffer holds {}",
            format.name(),
            data.len()
        )
    })?;
    let image = from_raw(pixels, width, height, layout).map_err(|error| error.to_string())?;
    Ok((image, format))
}

/// A received buffer as a capture, with what the device says of it.
fn capture_of(
    buffer: &Buffer<'_>,
    open: &Open,
    trigger_line: Option<&str>,
) -> Result<Capture, String> {
    let (image, format) = image(buffer)?;
    let (offset_x, offset_y) = buffer.offset();
    let received = buffer.system_timestamp_ns();
    let device = DeviceFrame {
        frame_id: buffer.frame_id(),
        timestamp_ns: buffer.device_timestamp_ns(),
        pixel_format: format.name(),
        offset_x,
        offset_y,
        trigger_line: trigger_line.map(str::to_owned),
    };
    Ok(Capture {
        eyes: vec![image],
        metadata: CaptureMetadata {
            exposure_us: open.exposure_us,
            gain_db: open.gain_db,
            device: Some(device),
            ..CaptureMetadata::default()
        },
        captured_at: (received > 0)
            .then(|| SystemTime::UNIX_EPOCH + Duration::from_nanos(received)),
    })
}

fn control_error(error: Error) -> ControlError {
    match error {
        Error::Feature(error) => {
            let field = if matches!(error, FeatureError::Unknown { .. }) {
                "name"
            } else {
                "value"
            };
            ControlError::Refused {
                field,
                reason: error.to_string(),
            }
        }
        Error::Device(reason) => ControlError::Failed(reason),
    }
}

impl CameraDriver for GenicamDriver {
    fn describe(&self) -> CameraDescription {
        CameraDescription {
            driver: "genicam",
            description: self.description.clone(),
            width: self.size.0,
            height: self.size.1,
            eyes: 1,
            pan_tilt: None,
            calibration: None,
        }
    }

    fn open(&mut self) -> Result<(), String> {
        let device = &self.config.device;
        let camera = Camera::open(device).map_err(|error| error.to_string())?;
        self.arm(&camera).map_err(|error| {
            format!("cannot set the trigger '{}': {error}", self.config.trigger)
        })?;
        for setting in &self.config.features {
            camera
                .set(&setting.name, &feature_value(&setting.value))
                .map_err(|error| {
                    format!("the config's feature {} was refused: {error}", setting.name)
                })?;
        }
        self.start(camera).map_err(|error| error.to_string())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        let timeout = Duration::from_millis(self.config.frame_timeout_ms);
        let open = self.open.as_ref().ok_or("the camera is not open")?;
        if self.acquisition != Acquisition::Continuous {
            // Frames come when the trigger fires. A line's may come any time: look briefly
            // (the actor serves commands between captures). A software trigger's is taken by
            // the Trigger command itself, so only a hand-fired TriggerSoftware's is looked for,
            // without waiting: the actor is then free for the next Trigger at once. And ask the
            // device a feature now and then to know it is still there.
            let poll = match self.acquisition {
                Acquisition::Line(_) => TRIGGERED_POLL,
                _ => Duration::ZERO,
            };
            if let Some(buffer) =
                Self::newest_complete(&open.stream, poll, &mut self.incomplete_frames)
            {
                // A line's frame is its part; a software trigger's frame came through
                // software_trigger unless someone executed TriggerSoftware by hand.
                let capture = capture_of(&buffer, open, self.acquisition.line())?;
                self.alive_at = Instant::now();
                return Ok(Some(capture));
            }
            if self.alive_at.elapsed() >= timeout {
                open.camera
                    .feature("Width")
                    .map_err(|error| format!("the triggered camera stopped answering: {error}"))?;
                self.alive_at = Instant::now();
            }
            return Ok(None);
        }
        let buffer = Self::newest_complete(&open.stream, timeout, &mut self.incomplete_frames)
            .ok_or_else(|| {
                format!(
                    "no complete frame for {} ms: the camera stopped sending (check its power, \
                     cable and address; `rovis cameras --discover` lists what answers)",
                    self.config.frame_timeout_ms
                )
            })?;
        let capture = capture_of(&buffer, open, None)?;
        drop(buffer);
        self.size = (capture.eyes[0].cols() as u32, capture.eyes[0].rows() as u32);
        Ok(Some(capture))
    }

    fn software_trigger(&mut self) -> Result<Option<Capture>, ControlError> {
        match &self.acquisition {
            Acquisition::Line(line) => return Err(ControlError::LineTriggered(line.clone())),
            Acquisition::Continuous => return Ok(None),
            Acquisition::Software => {}
        }
        let timeout = Duration::from_millis(self.config.frame_timeout_ms);
        let open = self
            .open
            .as_ref()
            .ok_or_else(|| control_error(not_open()))?;
        // Frames already received are from earlier exposures: given back unread, so the one
        // answered is this trigger's, never an older buffered frame.
        while let Some(stale) = open.stream.try_pop() {
            if stale.status() != BufferStatus::Complete {
                self.incomplete_frames += 1;
            }
        }
        open.camera
            .execute("TriggerSoftware")
            .map_err(control_error)?;
        let buffer = Self::newest_complete(&open.stream, timeout, &mut self.incomplete_frames)
            .ok_or_else(|| {
                ControlError::Failed(format!(
                    "the software trigger gave no complete frame within {} ms",
                    self.config.frame_timeout_ms
                ))
            })?;
        let capture = capture_of(&buffer, open, None).map_err(ControlError::Failed)?;
        self.alive_at = Instant::now();
        Ok(Some(capture))
    }

    fn close(&mut self) {
        if let Some(open) = self.open.take() {
            let _ = open.camera.stop_acquisition();
            self.closed_streams = add(self.closed_streams, stream_counters(&open.stream));
        }
    }

    fn transport(&self) -> Option<TransportCounters> {
        let open = self
            .open
            .as_ref()
            .map(|open| stream_counters(&open.stream))
            .unwrap_or_default();
        Some(TransportCounters {
            incomplete_frames: self.incomplete_frames,
            ..add(self.closed_streams, open)
        })
    }

    fn features(&mut self, request: &FeatureRequest) -> Result<Vec<Feature>, ControlError> {
        fn camera(driver: &GenicamDriver) -> Result<&Camera, ControlError> {
            driver
                .open
                .as_ref()
                .map(|open| &open.camera)
                .ok_or_else(|| control_error(not_open()))
        }
        match request {
            FeatureRequest::List => {
                let camera = camera(self)?;
                Ok(camera
                    .feature_names()
                    .iter()
                    .filter_map(|name| camera.feature(name).ok())
                    .collect())
            }
            FeatureRequest::Get(name) => camera(self)?
                .feature(name)
                .map(|feature| vec![feature])
                .map_err(control_error),
            FeatureRequest::Set(name, value) => self
                .set_feature(name, value)
                .map(|feature| vec![feature])
                .map_err(control_error),
            FeatureRequest::Execute(name) => {
                let camera = camera(self)?;
                camera.execute(name).map_err(control_error)?;
                camera
                    .feature(name)
                    .map(|feature| vec![feature])
                    .map_err(control_error)
            }
        }
    }
}
