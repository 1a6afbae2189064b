//! Conversions of camera.proto's messages: camera descriptions, health, capture metadata and
//! calibrations.

use nalgebra::{Dim, Matrix, RawStorage};
use rovis_proto::rovis::v1 as pb;
use rovis_vision::pan_tilt::{PanTilt, PanTiltLimits};
use rovis_vision::stereo::calibration::{ChessboardPattern, StereoCalibrationResult};
use rovis_vision::stereo::camera_model::{CameraCalibration, PinholeIntrinsics};

use super::common::*;
use crate::error::ServiceError;
use crate::model::camera::{
    CameraDescription, CameraHealth, CameraState, CaptureMetadata, Eye, Frame,
};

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
        frames_incomplete: health.frames_incomplete,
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
    // Only a simulated scene knows its light; a real camera's frames say 0 (unknown).
    #[cfg(feature = "sim")]
    let (illuminance_lux, color_temperature_k) =
        metadata.illumination.map_or((0.0, 0.0), |value| {
            (value.illuminance_lux, value.color_temperature_k)
        });
    #[cfg(not(feature = "sim"))]
    let (illuminance_lux, color_temperature_k) = (0.0, 0.0);
    pb::CaptureMetadata {
        exposure_us: metadata.exposure_us,
        gain_db: metadata.gain_db,
        illuminance_lux,
        color_temperature_k,
        pan_tilt: metadata.pan_tilt.map(pan_tilt),
        source: metadata.source.clone().unwrap_or_default(),
        device: metadata.device.as_ref().map(|device| pb::DeviceFrame {
            frame_id: device.frame_id,
            timestamp_ns: device.timestamp_ns,
            pixel_format: device.pixel_format.clone(),
            offset_x: device.offset_x,
            offset_y: device.offset_y,
            trigger_line: device.trigger_line.clone().unwrap_or_default(),
        }),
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

pub fn camera_list(cameras: Vec<pb::CameraInfo>) -> pb::ListCamerasResponse {
    pb::ListCamerasResponse { cameras }
}

/// GetCalibration's answer: the calibration and the same as OpenCV's YAML files (no
/// extrinsics file for a single camera), and the camera's mount when it has one.
pub fn calibration_with_files(
    value: &CameraCalibration,
    intrinsics_yml: String,
    extrinsics_yml: Option<String>,
    mount: Option<&crate::model::camera::CameraMount>,
    head: Option<pb::PanTiltResult>,
) -> pb::GetCalibrationResponse {
    pb::GetCalibrationResponse {
        calibration: Some(calibration(value)),
        intrinsics_yml,
        extrinsics_yml: extrinsics_yml.unwrap_or_default(),
        hand_eye: mount.map(super::stored_mount),
        head,
    }
}

pub fn pan_tilt_reading(pose: PanTilt, limits: Option<PanTiltLimits>) -> pb::GetPanTiltResponse {
    pb::GetPanTiltResponse {
        pose: Some(pan_tilt(pose)),
        limits: limits.map(pan_tilt_limits),
    }
}

/// SetPanTilt's answer: the pose the head reached and the first frame taken there.
pub fn pan_tilt_set(pose: PanTilt, effective_from_sequence: u64) -> pb::SetPanTiltResponse {
    pb::SetPanTiltResponse {
        pose: Some(pan_tilt(pose)),
        effective_from_sequence,
    }
}

/// A frame's chosen eyes, already encoded, as the contract's frame.
pub fn frame(camera_id: &str, frame: &Frame, images: Vec<(Eye, pb::Image)>) -> pb::Frame {
    pb::Frame {
        camera_id: camera_id.to_owned(),
        sequence: frame.sequence,
        capture_time: Some(timestamp(frame.captured_at)),
        images: images
            .into_iter()
            .map(|(which, image)| pb::EyeImage {
                eye: eye(which) as i32,
                image: Some(image),
            })
            .collect(),
        metadata: Some(capture_metadata(&frame.metadata)),
    }
}

pub fn frame_answer(frame: pb::Frame) -> pb::GetFrameResponse {
    pb::GetFrameResponse { frame: Some(frame) }
}

pub fn frame_message(frame: pb::Frame) -> pb::StreamFramesResponse {
    pb::StreamFramesResponse { frame: Some(frame) }
}

/// Calibrate's event for one pair: accepted, or refused with why (`reason`).
pub fn calibration_pair(
    index: usize,
    total: usize,
    name: String,
    refused: Option<String>,
) -> pb::CalibrateResponse {
    pb::CalibrateResponse {
        event: Some(pb::calibrate_response::Event::Pair(pb::PairVerdict {
            index: index as u32 + 1,
            total: total as u32,
            name,
            accepted: refused.is_none(),
            reason: refused.unwrap_or_default(),
        })),
    }
}

/// Calibrate's last event: the calibration of the pairs `names`, their errors, its files and
/// whether it was stored for a camera.
pub fn calibration_result(
    result: &StereoCalibrationResult,
    names: &[String],
    (intrinsics_yml, extrinsics_yml): (String, String),
    stored: bool,
) -> pb::CalibrateResponse {
    pb::CalibrateResponse {
        event: Some(pb::calibrate_response::Event::Result(
            pb::CalibrationResult {
                calibration: Some(calibration(&result.calibration)),
                rms_px: result.rms_px,
                per_view: names
                    .iter()
                    .zip(&result.per_view_rms_px)
                    .map(|(name, (left, right))| pb::ViewError {
                        name: name.clone(),
                        left_rms_px: *left,
                        right_rms_px: *right,
                    })
                    .collect(),
                epipolar_error_px: result.epipolar_error_px,
                rectified_row_error_px: result.rectified_row_error_px,
                pairs_used: names.len() as u32,
                intrinsics_yml,
                extrinsics_yml,
                stored,
            },
        )),
    }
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

/// DiscoverDevices' answer.
pub fn discovered_devices(devices: Vec<rovis_genicam::DeviceInfo>) -> pb::DiscoverDevicesResponse {
    pb::DiscoverDevicesResponse {
        devices: devices.into_iter().map(genicam_device).collect(),
    }
}

/// ListFeatures' answer.
pub fn camera_features(
    camera_id: &str,
    features: Vec<rovis_genicam::Feature>,
) -> pb::ListFeaturesResponse {
    pb::ListFeaturesResponse {
        camera_id: camera_id.to_owned(),
        features: features.into_iter().map(camera_feature).collect(),
    }
}

/// A discovered GenICam device.
pub fn genicam_device(device: rovis_genicam::DeviceInfo) -> pb::GenicamDevice {
    pb::GenicamDevice {
        id: device.id,
        vendor: device.vendor,
        model: device.model,
        serial: device.serial,
        address: device.address,
        physical_id: device.physical_id,
        protocol: device.protocol,
    }
}

pub fn feature_value(value: &rovis_genicam::FeatureValue) -> pb::FeatureValue {
    use pb::feature_value::Value;
    use rovis_genicam::FeatureValue as Given;
    pb::FeatureValue {
        value: Some(match value {
            Given::Integer(number) => Value::Integer(*number),
            Given::Float(number) => Value::Float(*number),
            Given::Boolean(flag) => Value::Boolean(*flag),
            Given::Text(text) => Value::Text(text.clone()),
        }),
    }
}

/// A request's value to write, or INVALID_ARGUMENT when it has none.
pub fn feature_value_from(
    value: Option<&pb::FeatureValue>,
) -> Result<rovis_genicam::FeatureValue, ServiceError> {
    use pb::feature_value::Value;
    use rovis_genicam::FeatureValue as Wanted;
    match value.and_then(|value| value.value.as_ref()) {
        Some(Value::Integer(number)) => Ok(Wanted::Integer(*number)),
        Some(Value::Float(number)) => Ok(Wanted::Float(*number)),
        Some(Value::Boolean(flag)) => Ok(Wanted::Boolean(*flag)),
        Some(Value::Text(text)) => Ok(Wanted::Text(text.clone())),
        None => Err(ServiceError::invalid(
            "value",
            "is missing: give integer, float, boolean or text (or execute for a command)",
        )),
    }
}

pub fn camera_feature(feature: rovis_genicam::Feature) -> pb::CameraFeature {
    use rovis_genicam::{Access, FeatureKind, Range};
    let kind = match feature.kind {
        FeatureKind::Integer => pb::FeatureType::Integer,
        FeatureKind::Float => pb::FeatureType::Float,
        FeatureKind::Boolean => pb::FeatureType::Boolean,
        FeatureKind::Enumeration => pb::FeatureType::Enumeration,
        FeatureKind::String => pb::FeatureType::String,
        FeatureKind::Command => pb::FeatureType::Command,
        FeatureKind::Category | FeatureKind::Other => pb::FeatureType::Other,
    };
    let access = match feature.access {
        Access::ReadOnly => pb::FeatureAccess::ReadOnly,
        Access::WriteOnly => pb::FeatureAccess::WriteOnly,
        Access::ReadWrite => pb::FeatureAccess::ReadWrite,
        Access::NotAvailable => pb::FeatureAccess::NotAvailable,
    };
    pb::CameraFeature {
        name: feature.name,
        display_name: feature.display_name,
        description: feature.description,
        r#type: kind as i32,
        access: access as i32,
        value: feature.value.as_ref().map(feature_value),
        range: feature.range.map(|range| match range {
            Range::Integer {
                min,
                max,
                increment,
            } => pb::camera_feature::Range::IntegerRange(pb::IntegerRange {
                min,
                max,
                increment,
            }),
            Range::Float { min, max } => {
                pb::camera_feature::Range::FloatRange(pb::FloatRange { min, max })
            }
        }),
        unit: feature.unit,
        entries: feature.entries,
    }
}
