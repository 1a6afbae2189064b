//! Conversions of camera.proto's messages: camera descriptions, health, capture metadata and
//! calibrations.

use nalgebra::{Dim, Matrix, RawStorage};
use rovis_proto::rovis::v1 as pb;
use rovis_vision::pan_tilt::PanTiltLimits;
use rovis_vision::stereo::calibration::ChessboardPattern;
use rovis_vision::stereo::camera_model::{CameraCalibration, PinholeIntrinsics};

use super::common::*;
use crate::error::ServiceError;
use crate::model::camera::{CameraDescription, CameraHealth, CameraState, CaptureMetadata, Eye};

pub fn camera_state(state: CameraState) -> pb::CameraState {
    match state {
        CameraState::Starting => pb::CameraState::Starting,
        CameraState::Streaming => pb::CameraState::Streaming,
        CameraState::Reconnecting => pb::CameraState::Reconnecting,
        CameraState::Stopped => pb::CameraState::Stopped,
    }
}

pub fn camera_health(health: &CameraHealth) -> pb::CameraHealth {
    pb::CameraHealth {
        state: camera_state(health.state) as i32,
        last_error: health.last_error.clone().unwrap_or_default(),
        frames_captured: health.frames_captured,
        frames_dropped: health.frames_dropped,
        reconnect_attempts: health.reconnect_attempts,
        last_frame_time: health.last_frame_time.map(timestamp),
        last_sequence: health.last_sequence,
    }
}

pub fn pan_tilt_limits(limits: PanTiltLimits) -> pb::PanTiltLimits {
    pb::PanTiltLimits {
        min_pan_deg: limits.min_pan_deg,
        max_pan_deg: limits.max_pan_deg,
        min_tilt_deg: limits.min_tilt_deg,
        max_tilt_deg: limits.max_tilt_deg,
    }
}

/// A camera as ListCameras describes it.
pub fn camera_info(
    id: &str,
    frame_rate_hz: f64,
    description: CameraDescription,
    health: &CameraHealth,
) -> pb::CameraInfo {
    let eyes = [Eye::Left, Eye::Right]
        .into_iter()
        .take(description.eyes)
        .map(|value| eye(value) as i32)
        .collect();
    pb::CameraInfo {
        id: id.to_owned(),
        driver: description.driver.to_owned(),
        description: description.description,
        width: description.width,
        height: description.height,
        eyes,
        frame_rate_hz,
        has_pan_tilt: description.pan_tilt.is_some(),
        pan_tilt_limits: description.pan_tilt.map(pan_tilt_limits),
        has_calibration: description.calibration.is_some(),
        health: Some(camera_health(health)),
    }
}

pub fn capture_metadata(metadata: &CaptureMetadata) -> pb::CaptureMetadata {
    pb::CaptureMetadata {
        exposure_us: metadata.exposure_us,
        gain_db: metadata.gain_db,
        illuminance_lux: metadata
            .illumination
            .map_or(0.0, |value| value.illuminance_lux),
        color_temperature_k: metadata
            .illumination
            .map_or(0.0, |value| value.color_temperature_k),
        pan_tilt: metadata.pan_tilt.map(pan_tilt),
        source: metadata.source.clone().unwrap_or_default(),
    }
}

/// Row-major values of a matrix, as OpenCV and the proto store them (nalgebra is column-major).
pub fn row_major<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
    matrix: &Matrix<f64, R, C, S>,
) -> Vec<f64> {
    let (rows, columns) = matrix.shape();
    (0..rows)
        .flat_map(|row| (0..columns).map(move |column| matrix[(row, column)]))
        .collect()
}

pub fn intrinsics(eye: &PinholeIntrinsics) -> pb::CameraIntrinsics {
    pb::CameraIntrinsics {
        width: eye.width,
        height: eye.height,
        camera_matrix: row_major(&eye.camera_matrix()),
        distortion: eye.distortion.clone(),
    }
}

pub fn calibration(calibration: &CameraCalibration) -> pb::CameraCalibration {
    let mut message = pb::CameraCalibration {
        left: Some(intrinsics(&calibration.left)),
        rms_reprojection_error_px: calibration.rms_reprojection_error_px,
        source: calibration.source.clone(),
        ..Default::default()
    };
    if let Some(stereo) = &calibration.stereo {
        message.right = Some(intrinsics(&stereo.right));
        message.rotation = row_major(&stereo.rotation);
        message.translation = stereo.translation.iter().copied().collect();
        message.rectification_left = row_major(&stereo.rectification_left);
        message.rectification_right = row_major(&stereo.rectification_right);
        message.projection_left = row_major(&stereo.projection_left);
        message.projection_right = row_major(&stereo.projection_right);
        message.disparity_to_depth = row_major(&stereo.disparity_to_depth);
    }
    message
}

/// The chessboard of a Calibrate request, checked.
pub fn chessboard_pattern(
    pattern: Option<pb::ChessboardPattern>,
) -> Result<ChessboardPattern, ServiceError> {
    let pattern = pattern.ok_or_else(|| {
        ServiceError::invalid(
            "pattern",
            "is required: {columns, rows} inner corners and squareM",
        )
    })?;
    for (field, value) in [
        ("pattern.columns", pattern.columns),
        ("pattern.rows", pattern.rows),
    ] {
        if !(2..=100).contains(&value) {
            return Err(ServiceError::invalid(
                field,
                format!(
                    "{value} is not in 2..100 (count inner corners: a 10x7-square board has 9x6)"
                ),
            ));
        }
    }
    if !(pattern.square_m > 0.0 && pattern.square_m <= 1.0) {
        return Err(ServiceError::invalid(
            "pattern.square_m",
            format!("{} is not in (0, 1] metres", pattern.square_m),
        ));
    }
    Ok(ChessboardPattern {
        columns: pattern.columns,
        rows: pattern.rows,
        square_m: pattern.square_m,
    })
}
