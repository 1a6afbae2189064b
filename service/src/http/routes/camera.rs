//! The HTTP operations of CameraService (`mod.rs` joins every table).

use super::*;
use crate::http::camera;

pub(super) fn operations() -> Vec<Operation> {
    vec![
        operation(
            Get,
            "/v1/cameras",
            As("ListCameras"),
            "ListCameras",
            None,
            Message("ListCamerasResponse"),
            get(camera::list),
        ),
        operation(
            Get,
            "/v1/cameras/{id}",
            As("ListCameras"),
            "One camera",
            None,
            Message("CameraInfo"),
            get(camera::one),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/frame.png",
            As("GetFrame"),
            "The newest frame as PNG; query eye=left|right, after_sequence=N; headers x-rovis-sequence, x-rovis-capture-time",
            None,
            PNG,
            get(camera::frame_png),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/frame.jpg",
            As("GetFrame"),
            "The newest frame as JPEG; query eye, quality=1..100, after_sequence",
            None,
            JPEG,
            get(camera::frame_jpg),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/stream.mjpg",
            As("StreamFrames"),
            "Live view: multipart/x-mixed-replace JPEG frames from a shared encoder (at most 10 fps, 1280 px); query eye",
            None,
            Media("multipart/x-mixed-replace"),
            get(camera::stream_mjpg),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/calibration",
            As("GetCalibration"),
            "GetCalibration",
            None,
            Message("GetCalibrationResponse"),
            get(camera::calibration),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/pan-tilt",
            As("GetPanTilt"),
            "GetPanTilt",
            None,
            Message("GetPanTiltResponse"),
            get(camera::get_pan_tilt),
        ),
        operation(
            Put,
            "/v1/cameras/{id}/pan-tilt",
            As("SetPanTilt"),
            "SetPanTilt",
            Some(Message("PanTiltPose")),
            Message("SetPanTiltResponse"),
            put(camera::set_pan_tilt),
        ),
        operation(
            Post,
            "/v1/calibrate",
            As("Calibrate"),
            "Calibrate as Server-Sent Events: a `progress` event per pair and one with the result (CalibrateResponse), an `error` event on failure",
            Some(Message("CalibrateRequest")),
            Media("text/event-stream"),
            post(camera::calibrate),
        ),
    ]
}
