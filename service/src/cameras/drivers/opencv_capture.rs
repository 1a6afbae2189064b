//! Any source OpenCV's VideoCapture opens: USB and industrial cameras by index, video files,
//! RTSP streams and GStreamer pipelines.

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::videoio::{self, VideoCapture};
use rovis_vision::stereo::camera_model::CameraCalibration;

use crate::cameras::driver::{CameraDescription, CameraDriver, Capture, CaptureMetadata, Eye};
use crate::config::OpencvCameraConfig;
use crate::config::redact::without_userinfo;

pub struct OpencvDriver {
    config: OpencvCameraConfig,
    description: String,
    /// From the camera's `calibration` key, when configured.
    calibration: Option<CameraCalibration>,
    capture: Option<VideoCapture>,
    size: (u32, u32),
}

impl std::fmt::Debug for OpencvDriver {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter
            .debug_struct("OpencvDriver")
            .field("source", &without_userinfo(&self.config.source))
            .field("open", &self.capture.is_some())
            .finish()
    }
}

impl OpencvDriver {
    pub fn new(
        config: &OpencvCameraConfig,
        description: &str,
        calibration: Option<CameraCalibration>,
    ) -> Self {
        Self {
            calibration,
            config: config.clone(),
            description: description.to_owned(),
            capture: None,
            size: (0, 0),
        }
    }

    fn read_into(&mut self, frame: &mut Mat) -> Result<bool, String> {
        let capture = self.capture.as_mut().ok_or("device not open")?;
        capture
            .read(frame)
            .map_err(|error| format!("read failed: {error}"))
    }

    fn open_source(&self) -> opencv::Result<VideoCapture> {
        // OpenCV 4.6's backends (GStreamer's initialisation above all) are not safe to open
        // from two threads at once: two cameras reconnecting together crashed the process
        // (SIGSEGV) in the end-to-end tests. Opens take turns; reads stay concurrent.
        static OPENING: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _turn = OPENING
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        // A bare number is a device index, as in OpenCV's own tools.
        match self.config.source.trim().parse::<i32>() {
            Ok(index) => VideoCapture::new(index, videoio::CAP_ANY),
            Err(_) => VideoCapture::from_file(&self.config.source, videoio::CAP_ANY),
        }
    }
}

impl CameraDriver for OpencvDriver {
    fn describe(&self) -> CameraDescription {
        CameraDescription {
            driver: "opencv",
            description: if self.description.is_empty() {
                format!("VideoCapture({})", without_userinfo(&self.config.source))
            } else {
                self.description.clone()
            },
            width: self.size.0,
            height: self.size.1,
            eyes: 1,
            pan_tilt: None,
            calibration: self.calibration.clone(),
        }
    }

    fn open(&mut self) -> Result<(), String> {
        let source = &self.config.source;
        let mut capture = self
            .open_source()
            .map_err(|error| format!("cannot open '{source}': {error}"))?;
        if !capture.is_opened().unwrap_or(false) {
            return Err(format!(
                "cannot open '{source}': no such device, file or stream"
            ));
        }
        if let Some(width) = self.config.width {
            let _ = capture.set(videoio::CAP_PROP_FRAME_WIDTH, f64::from(width));
        }
        if let Some(height) = self.config.height {
            let _ = capture.set(videoio::CAP_PROP_FRAME_HEIGHT, f64::from(height));
        }
        let width = capture.get(videoio::CAP_PROP_FRAME_WIDTH).unwrap_or(0.0);
        let height = capture.get(videoio::CAP_PROP_FRAME_HEIGHT).unwrap_or(0.0);
        self.size = (width.max(0.0) as u32, height.max(0.0) as u32);
        self.capture = Some(capture);
        Ok(())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        let mut frame = Mat::default();
        let mut got_frame = self.read_into(&mut frame)?;
        // A recorded video file loops, like the files driver: reopen it at its end (seeking
        // back is not supported by every backend).
        if !got_frame && std::path::Path::new(&self.config.source).is_file() {
            self.close();
            self.open()?;
            got_frame = self.read_into(&mut frame)?;
        }
        if !got_frame || frame.empty() {
            return Err(format!(
                "'{}' delivered no frame (unplugged, or end of stream)",
                self.config.source
            ));
        }
        let capture = self.capture.as_mut().ok_or("device not open")?;
        if frame.channels() == 1 {
            let mut bgr = Mat::default();
            opencv::imgproc::cvt_color(&frame, &mut bgr, opencv::imgproc::COLOR_GRAY2BGR, 0)
                .map_err(|error| error.to_string())?;
            frame = bgr;
        }
        let exposure = capture.get(videoio::CAP_PROP_EXPOSURE).unwrap_or(0.0);
        let gain = capture.get(videoio::CAP_PROP_GAIN).unwrap_or(0.0);
        self.size = (frame.cols() as u32, frame.rows() as u32);
        Ok(Some(Capture {
            eyes: vec![frame],
            metadata: CaptureMetadata {
                exposure_us: if exposure > 0.0 { exposure as u32 } else { 0 },
                gain_db: gain,
                ..CaptureMetadata::default()
            },
            captured_at: None,
        }))
    }

    fn close(&mut self) {
        if let Some(mut capture) = self.capture.take() {
            let _ = capture.release();
        }
    }
}
