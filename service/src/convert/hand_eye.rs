//! Conversions of camera.proto's hand-eye messages (CalibrateHandEye): the mount, a sample's
//! verdict and the result with its covariance and its ROS form.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::hand_eye::{HandEyeCalibration, Mount};

use super::common::transform_message;
use super::row_major;
use crate::error::ServiceError;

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

/// The frames a result's transform goes between: the parent and the camera's optical frame.
pub fn hand_eye_frames(mount: Mount, camera_id: &str) -> (&'static str, String) {
    let parent = match mount {
        Mount::EyeInHand => "flange",
        Mount::EyeToHand => "base",
    };
    (parent, format!("{camera_id}_optical"))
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

/// CalibrateHandEye's last event.
pub fn hand_eye_result(
    result: &HandEyeCalibration,
    camera_id: &str,
) -> pb::CalibrateHandEyeResponse {
    let (parent, child) = hand_eye_frames(result.mount, camera_id);
    let (sigma_rad, sigma_m) = result.sigma();
    let mount = match result.mount {
        Mount::EyeInHand => pb::HandEyeMount::EyeInHand,
        Mount::EyeToHand => pb::HandEyeMount::EyeToHand,
    };
    pb::CalibrateHandEyeResponse {
        event: Some(pb::calibrate_hand_eye_response::Event::Result(
            pb::HandEyeResult {
                mount: mount as i32,
                parent_frame: parent.to_owned(),
                child_frame: child.clone(),
                transform: Some(transform_message(&result.transform)),
                board: Some(transform_message(&result.board)),
                covariance: row_major(&result.covariance),
                sigma_rotation_deg: sigma_rad.to_degrees(),
                sigma_translation_mm: sigma_m * 1e3,
                sample_rms_px: result.sample_rms_px.clone(),
                rms_px: result.rms_px,
                ros_static_transform: ros_static_transform(&result.transform, parent, &child),
            },
        )),
    }
}

/// `x y z qx qy qz qw parent child`: the arguments of ROS's `static_transform_publisher` (ROS 2:
/// `ros2 run tf2_ros static_transform_publisher --x … --frame-id parent --child-frame-id
/// child` takes the same numbers), metres and a unit quaternion.
pub fn ros_static_transform(pose: &nalgebra::Isometry3<f64>, parent: &str, child: &str) -> String {
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
    format!(
        "{:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {parent} {child}",
        t.x, t.y, t.z, q.i, q.j, q.k, q.w
    )
}
