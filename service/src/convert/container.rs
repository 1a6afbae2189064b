//! Conversions of container.proto's messages: containers and their detections.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::container::box_roi::ProjectedBox;
use rovis_vision::container::centering::Step;

use super::common::*;

pub fn container(entry: &crate::model::container::ContainerEntry) -> pb::Container {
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
