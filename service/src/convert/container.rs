//! Conversions of container.proto's messages: containers and their detections.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::container::box_roi::ProjectedBox;
use rovis_vision::container::centering::Step;

use super::common::*;
use crate::model::container::{ContainerEntry, Located};

pub fn container(entry: &ContainerEntry) -> pb::Container {
    use crate::model::container::Origin;
    let origin = match entry.origin {
        Origin::BuiltIn => pb::ContainerOrigin::BuiltIn,
        Origin::Config => pb::ContainerOrigin::Config,
        Origin::Stored => pb::ContainerOrigin::Stored,
    };
    pb::Container {
        name: entry.name.clone(),
        description: entry.description.clone(),
        marker_width_m: entry.geometry.marker_width_m,
        marker_height_m: entry.geometry.marker_height_m,
        r#box: Some(container_box(&entry.geometry.box_in_marker)),
        model_width: entry.model_size.0,
        model_height: entry.model_size.1,
        model_features: entry.model_features as u32,
        origin: origin as i32,
        created_at_ms: entry.created_at_ms,
    }
}

pub fn container_created(entry: &ContainerEntry) -> pb::CreateContainerResponse {
    pb::CreateContainerResponse {
        container: Some(container(entry)),
    }
}

pub fn container_list<'a>(
    entries: impl Iterator<Item = &'a ContainerEntry>,
) -> pb::ListContainersResponse {
    pb::ListContainersResponse {
        containers: entries.map(container).collect(),
    }
}

/// GetContainer's answer: the container and its marker's model image.
pub fn container_with_model(entry: &ContainerEntry) -> pb::GetContainerResponse {
    pb::GetContainerResponse {
        container: Some(container(entry)),
        model: Some(png_image(
            entry.model_size.0,
            entry.model_size.1,
            entry.model_png.clone(),
        )),
    }
}

pub fn container_deleted(entry: &ContainerEntry) -> pb::DeleteContainerResponse {
    pb::DeleteContainerResponse {
        deleted: Some(container(entry)),
    }
}

/// A marker found in a frame, with its pose and the container's box when they were measured.
pub fn container_detection(
    container: &str,
    detection: &rovis_vision::container::Detection,
    posed: Option<(
        &rovis_vision::container::MarkerPose,
        &rovis_vision::container::box_roi::BoxPose,
    )>,
) -> pb::ContainerDetection {
    let mut message = pb::ContainerDetection {
        container: container.to_owned(),
        marker_corners: detection.corners.iter().map(point2).collect(),
        marker_center: Some(point2(&detection.center)),
        matches: detection.matches as u32,
        inliers: detection.inliers.len() as u32,
        refined_points: detection.refined.len() as u32,
        homography_rms_px: detection.homography_rms_px,
        ..Default::default()
    };
    if let Some((pose, box_pose)) = posed {
        message.posed = true;
        message.marker_position_m = Some(point3(&pose.translation));
        message.marker_rotation = Some(point3(&pose.rotation.scaled_axis()));
        message.reprojection_rms_px = pose.reprojection_rms_px;
        message.r#box = Some(container_box(box_pose));
    }
    message
}

/// A centring step as the contract's action; the last allowed step that still moves is the
/// step limit.
pub fn centering_action(step: Step, last: bool) -> pb::CenteringAction {
    match step {
        Step::Centred => pb::CenteringAction::Centred,
        Step::AtLimit => pb::CenteringAction::AtLimit,
        Step::NotFound => pb::CenteringAction::NotFound,
        Step::Turn(_) | Step::Search(_) if last => pb::CenteringAction::StepLimit,
        Step::Turn(_) => pb::CenteringAction::Turn,
        Step::Search(_) => pb::CenteringAction::Search,
    }
}

/// The projected corners, or none when one is behind the camera.
pub fn box_corners(projected: &ProjectedBox) -> Vec<pb::Point2> {
    projected
        .corners
        .iter()
        .map(|corner| corner.as_ref().map(point2))
        .collect::<Option<Vec<_>>>()
        .unwrap_or_default()
}

/// DetectContainer's answer on a `width` x `height` image: the container found (with its pose,
/// box and ROI when posed) or why not; `pose_note` says why an unposed find has no pose.
pub fn container_detected(
    container: &str,
    (width, height): (u32, u32),
    found: Result<&Located, String>,
    pose_note: Option<String>,
    overlay: Option<pb::Image>,
) -> pb::DetectContainerResponse {
    let mut response = pb::DetectContainerResponse {
        image_width: width,
        image_height: height,
        overlay,
        ..Default::default()
    };
    match found {
        Err(reason) => response.reason = reason,
        Ok(located) => {
            response.found = true;
            response.pose_note = pose_note.unwrap_or_default();
            response.detection = Some(container_detection(
                container,
                &located.detection,
                located
                    .posed
                    .as_ref()
                    .map(|posed| (&posed.marker, &posed.box_pose)),
            ));
            if let Some(posed) = &located.posed {
                response.box_corners = box_corners(&posed.projected);
                response.roi = posed.projected.roi.map(rect);
                response.clipped = posed.projected.clipped;
            }
        }
    }
    response
}

/// DefineRoi's answer for a projected box bounded by `roi` in the eye's image.
pub fn box_roi(
    roi: opencv::core::Rect,
    intrinsics: &rovis_vision::stereo::camera_model::PinholeIntrinsics,
    projected: &ProjectedBox,
) -> pb::DefineRoiResponse {
    pb::DefineRoiResponse {
        roi: Some(rect(roi)),
        image_width: intrinsics.width,
        image_height: intrinsics.height,
        box_corners: box_corners(projected),
        clipped: projected.clipped,
        ..Default::default()
    }
}

/// One CenterContainer step's message as far as the frame goes (the head's pose, the frame);
/// what was seen and decided is filled in by the step.
pub fn centering_step(
    step: u32,
    pose: rovis_vision::pan_tilt::PanTilt,
    frame_sequence: u64,
) -> pb::CenterContainerStep {
    pb::CenterContainerStep {
        step,
        pan_tilt: Some(pan_tilt(pose)),
        frame_sequence,
        ..Default::default()
    }
}
