//! Conversions of camera.proto's hand-eye messages (CalibrateHandEye): the mount, a sample's
//! verdict, and the result with its covariance and its ROS forms.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::hand_eye::{HandEyeCalibration, Mount, sigma};

use rovis_vision::frames::UncertainTransform;

use super::common::{pan_tilt, point3, transform, transform_message};
use super::row_major;
use crate::error::ServiceError;
use crate::model::camera::{CameraMount, HeadChain};

pub fn hand_eye_mount(value: i32) -> Result<Mount, ServiceError> {
    match pb::HandEyeMount::try_from(value) {
        Ok(pb::HandEyeMount::EyeInHand) => Ok(Mount::EyeInHand),
        Ok(pb::HandEyeMount::EyeToHand) => Ok(Mount::EyeToHand),
        _ => Err(ServiceError::invalid(
            "mount",
            format!(
                "{value} is not a mount: HAND_EYE_MOUNT_EYE_IN_HAND (the camera on the flange) or HAND_EYE_MOUNT_EYE_TO_HAND (the camera beside the robot, the board on the flange)"
            ),
        )),
    }
}

/// A robot controller's accuracy when none is stated: about a UR-10's.
const DEFAULT_ROBOT_SIGMA_MM: f64 = 0.1;
const DEFAULT_ROBOT_SIGMA_DEG: f64 = 0.02;

/// A stated accuracy: 0 takes the default; otherwise finite and inside `range`.
pub fn stated_sigma(
    value: f64,
    default: f64,
    field: &str,
    range: std::ops::RangeInclusive<f64>,
) -> Result<f64, ServiceError> {
    if value == 0.0 {
        return Ok(default);
    }
    if !(value.is_finite() && range.contains(&value)) {
        return Err(ServiceError::invalid(
            field,
            format!(
                "{value} is not in {}..{} (0 for the default, {default})",
                range.start(),
                range.end()
            ),
        ));
    }
    Ok(value)
}

/// A robot's stated accuracy per axis, `{prefix}sigma_mm` and `{prefix}sigma_deg` (0: the
/// defaults), as metres and radians.
pub fn robot_accuracy(
    sigma_mm: f64,
    sigma_deg: f64,
    prefix: &str,
) -> Result<(f64, f64), ServiceError> {
    let metres = stated_sigma(
        sigma_mm,
        DEFAULT_ROBOT_SIGMA_MM,
        &format!("{prefix}sigma_mm"),
        0.001..=10.0,
    )? / 1e3;
    let radians = stated_sigma(
        sigma_deg,
        DEFAULT_ROBOT_SIGMA_DEG,
        &format!("{prefix}sigma_deg"),
        0.0001..=5.0,
    )?
    .to_radians();
    Ok((metres, radians))
}

/// The flange's pose at capture with its stated accuracy (`field` names it in a refusal).
pub fn robot_pose(
    message: &pb::RobotPose,
    field: &str,
) -> Result<UncertainTransform, ServiceError> {
    let base_t_flange = transform(
        message.base_t_flange.as_ref(),
        &format!("{field}.base_t_flange"),
    )?;
    let (sigma_m, sigma_rad) =
        robot_accuracy(message.sigma_mm, message.sigma_deg, &format!("{field}."))?;
    Ok(UncertainTransform::isotropic(
        base_t_flange,
        sigma_rad,
        sigma_m,
    ))
}

/// `parent_T_child` with its covariance, as the API writes it.
pub fn frame_transform(
    parent: &str,
    child: &str,
    transform: &UncertainTransform,
) -> pb::FrameTransform {
    pb::FrameTransform {
        parent_frame: parent.to_owned(),
        child_frame: child.to_owned(),
        transform: Some(transform_message(&transform.transform)),
        covariance: row_major(&transform.covariance),
    }
}

fn result_message(mount: &CameraMount, stored: bool) -> pb::HandEyeResult {
    let (sigma_rad, sigma_m) = sigma(&mount.covariance);
    let kind = match mount.mount {
        Mount::EyeInHand => pb::HandEyeMount::EyeInHand,
        Mount::EyeToHand => pb::HandEyeMount::EyeToHand,
    };
    pb::HandEyeResult {
        mount: kind as i32,
        parent_frame: mount.transform.parent.clone(),
        child_frame: mount.transform.child.clone(),
        transform: Some(transform_message(&mount.transform.transform)),
        board: None,
        covariance: row_major(&mount.covariance),
        sigma_rotation_deg: sigma_rad.to_degrees(),
        sigma_translation_mm: sigma_m * 1e3,
        sample_rms_px: Vec::new(),
        rms_px: mount.rms_px,
        ros_static_transform: mount.transform.arguments(),
        ros_yaml: mount.yaml(),
        stored,
        head_pose: mount.head_pose.map(pan_tilt),
    }
}

/// A camera's kept mount, as GetCalibration answers it.
pub fn stored_mount(mount: &CameraMount) -> pb::HandEyeResult {
    result_message(mount, true)
}

/// One sample's board found, or not and why (both calibrations' progress).
fn sample_verdict(
    index: usize,
    total: usize,
    name: String,
    missing: Option<String>,
) -> pb::HandEyeSampleVerdict {
    pb::HandEyeSampleVerdict {
        index: index as u32 + 1,
        total: total as u32,
        name,
        found: missing.is_none(),
        reason: missing.unwrap_or_default(),
    }
}

/// CalibrateHandEye's event for one sample.
pub fn hand_eye_sample(
    index: usize,
    total: usize,
    name: String,
    missing: Option<String>,
) -> pb::CalibrateHandEyeResponse {
    pb::CalibrateHandEyeResponse {
        event: Some(pb::calibrate_hand_eye_response::Event::Sample(
            sample_verdict(index, total, name, missing),
        )),
    }
}

/// CalibratePanTilt's event for one sample.
pub fn pan_tilt_sample(
    index: usize,
    total: usize,
    name: String,
    missing: Option<String>,
) -> pb::CalibratePanTiltResponse {
    pb::CalibratePanTiltResponse {
        event: Some(pb::calibrate_pan_tilt_response::Event::Sample(
            sample_verdict(index, total, name, missing),
        )),
    }
}

/// A head's chain as the API writes it: its axes, their offsets and covariance, each sample's
/// fit (empty for a kept one) and the camera's pose's σ at the worst pose of `limits`.
pub fn head_result(
    head: &HeadChain,
    limits: Option<rovis_vision::pan_tilt::PanTiltLimits>,
    sample_rms_px: &[f64],
    stored: bool,
) -> pb::PanTiltResult {
    let axis = |axis: &rovis_vision::pan_tilt::chain::Axis| pb::HeadAxis {
        direction: Some(point3(&axis.direction.into_inner())),
        point_m: Some(point3(&axis.point)),
    };
    let (pan_offset, tilt_offset) = head.chain.offsets_m();
    let (sigma_rad, sigma_m) =
        head.worst_sigma(limits.unwrap_or(rovis_vision::pan_tilt::PanTiltLimits::SIMULATED_HEAD));
    pb::PanTiltResult {
        pan_axis: Some(axis(&head.chain.pan)),
        tilt_axis: Some(axis(&head.chain.tilt)),
        pan_offset_mm: pan_offset * 1e3,
        tilt_offset_mm: tilt_offset * 1e3,
        covariance: row_major(&head.covariance),
        sample_rms_px: sample_rms_px.to_vec(),
        rms_px: head.rms_px,
        worst_sigma_rotation_deg: sigma_rad.to_degrees(),
        worst_sigma_translation_mm: sigma_m * 1e3,
        stored,
    }
}

/// CalibratePanTilt's last event.
pub fn pan_tilt_calibrated(result: pb::PanTiltResult) -> pb::CalibratePanTiltResponse {
    pb::CalibratePanTiltResponse {
        event: Some(pb::calibrate_pan_tilt_response::Event::Result(result)),
    }
}

/// CalibrateHandEye's last event: the result, with the board and each sample's fit.
pub fn hand_eye_result(
    result: &HandEyeCalibration,
    mount: &CameraMount,
    stored: bool,
) -> pb::CalibrateHandEyeResponse {
    let message = pb::HandEyeResult {
        board: Some(transform_message(&result.board)),
        sample_rms_px: result.sample_rms_px.clone(),
        ..result_message(mount, stored)
    };
    pb::CalibrateHandEyeResponse {
        event: Some(pb::calibrate_hand_eye_response::Event::Result(message)),
    }
}
