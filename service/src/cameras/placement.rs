//! Where a camera was in the robot's base frame when it took a frame: its stored hand-eye
//! mount, times the robot's pose at capture for a camera on the arm. A 3D answer carries it
//! (or why it is not known) beside its camera-frame positions.

use rovis_vision::frames::UncertainTransform;
use rovis_vision::hand_eye::Mount;
use rovis_vision::pan_tilt::PanTilt;

use super::CameraHandle;
use crate::error::ServiceError;
use crate::model::camera::Frames;

/// An uploaded pair's frames: it came with no camera, so no mount places it.
pub fn uploaded(robot: Option<&UncertainTransform>) -> Result<Frames, ServiceError> {
    if robot.is_some() {
        return Err(ServiceError::invalid(
            "robot_pose",
            "an uploaded pair has no camera and so no hand-eye mount the robot's pose could place it with: reconstruct from the camera (camera_id), or leave robot_pose out",
        ));
    }
    Ok(Frames {
        camera_frame: "uploaded_optical".into(),
        base_t_camera: Err(
            "an uploaded pair has no camera mount: reconstruct from a hand-eye calibrated camera for base-frame positions".into(),
        ),
    })
}

/// `camera`'s frames for a frame taken at head pose `head` (the frame's own, for a camera on
/// a pan-tilt head), with the flange's pose `robot` when the caller gave one. A pose the
/// camera's placement does not depend on is refused rather than ignored: the caller believes
/// it is used.
pub fn of_camera(
    camera: &CameraHandle,
    robot: Option<&UncertainTransform>,
    head: Option<PanTilt>,
) -> Result<Frames, ServiceError> {
    let id = camera.id();
    let camera_frame = format!("{id}_optical");
    let mount = camera.mount();
    let base_t_camera = match (mount, robot) {
        (None, Some(_)) => {
            return Err(ServiceError::invalid(
                "robot_pose",
                format!(
                    "camera '{id}' has no hand-eye mount, so the robot's pose cannot place it: calibrate it (`rovis hand-eye --camera {id} --mount eye-in-hand ... --store`) or leave robot_pose out"
                ),
            ));
        }
        (None, None) => Err(format!(
            "camera '{id}' has no hand-eye mount: calibrate it (`rovis hand-eye --camera {id} ... --store`) for base-frame positions"
        )),
        (Some(mount), robot) => match (mount.mount, robot) {
            (Mount::EyeInHand, Some(base_t_flange)) => Ok(base_t_flange.then(&mount.uncertain())),
            (Mount::EyeInHand, None) => Err(format!(
                "camera '{id}' rides on the robot's flange: give robot_pose (base_t_flange when the frame was taken) for base-frame positions"
            )),
            (Mount::EyeToHand, Some(_)) => {
                return Err(ServiceError::invalid(
                    "robot_pose",
                    format!(
                        "camera '{id}' stands beside the robot (eye to hand): its base_T_camera does not depend on the robot's pose; leave robot_pose out"
                    ),
                ));
            }
            // The stored transform holds at the head's pose during calibration; the head's
            // chain carries it to the frame's pose.
            (Mount::EyeToHand, None) if camera.description().pan_tilt.is_some() => {
                match (mount.head_pose, camera.head(), head) {
                    (Some(calibrated_at), Some(chain), Some(now)) => {
                        Ok(mount.uncertain().then(&chain.motion(calibrated_at, now)))
                    }
                    (None, ..) => Err(format!(
                        "camera '{id}' is on a pan-tilt head but its mount was stored without the head's pose: calibrate it again with head_pose"
                    )),
                    (_, None, _) => Err(format!(
                        "camera '{id}' is on a pan-tilt head whose axes are not calibrated: calibrate the head (CalibratePanTilt, `rovis calibrate-head --camera {id} ... --store`) for base-frame positions"
                    )),
                    (_, _, None) => Err(format!(
                        "camera '{id}''s frame carries no head pose to place it by"
                    )),
                }
            }
            (Mount::EyeToHand, None) => Ok(mount.uncertain()),
        },
    };
    Ok(Frames {
        camera_frame,
        base_t_camera,
    })
}
