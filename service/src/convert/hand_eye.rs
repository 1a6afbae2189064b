//! Conversions of camera.proto's hand-eye messages (CalibrateHandEye): the mount, a sample's
//! verdict, and the result with its covariance and its ROS forms.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::hand_eye::{HandEyeCalibration, Mount, sigma};

use super::common::transform_message;
use super::row_major;
use crate::error::ServiceError;
use crate::model::camera::CameraMount;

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
    }
}

/// A camera's kept mount, as GetCalibration answers it.
pub fn stored_mount(mount: &CameraMount) -> pb::HandEyeResult {
    result_message(mount, true)
}

/// CalibrateHandEye's event for one sample: its board found, or not and why.
pub fn hand_eye_sample(
    index: usize,
    total: usize,
    name: String,
    missing: Option<String>,
) -> pb::CalibrateHandEyeResponse {
    pb::CalibrateHandEyeResponse {
        event: Some(pb::calibrate_hand_eye_response::Event::Sample(
            pb::HandEyeSampleVerdict {
                index: index as u32 + 1,
                total: total as u32,
                name,
                found: missing.is_none(),
                reason: missing.unwrap_or_default(),
            },
        )),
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
