//! Conversions of simulation.proto's messages: illumination and the synthetic scene's ground
//! truth.

use rovis_proto::rovis::v1 as pb;
use rovis_sim::{GroundTruthObject, Illumination};
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

use super::common::*;
use crate::error::ServiceError;
use crate::model::camera::SceneTruth;

pub fn illumination(value: Illumination) -> pb::Illumination {
    pb::Illumination {
        illuminance_lux: value.illuminance_lux,
        color_temperature_k: value.color_temperature_k,
    }
}

pub fn illumination_from(value: Option<&pb::Illumination>) -> Result<Illumination, ServiceError> {
    let value = value.ok_or_else(|| {
        ServiceError::invalid(
            "illumination",
            "is required: {illuminanceLux, colorTemperatureK}",
        )
    })?;
    Illumination {
        illuminance_lux: value.illuminance_lux,
        color_temperature_k: value.color_temperature_k,
    }
    .validated()
    .map_err(|error| ServiceError::from_vision(error, "illumination"))
}

pub fn ground_truth_object(object: &GroundTruthObject) -> pb::GroundTruthObject {
    pb::GroundTruthObject {
        name: object.name.to_owned(),
        object_class: object_class(object.class) as i32,
        position_m: Some(point3(&object.position_m)),
        height_m: object.height_m,
        width_m: object.width_m,
        points: object
            .points
            .iter()
            .map(|point| pb::GroundTruthPoint {
                name: point.name.to_owned(),
                position_m: Some(point3(&point.position_m)),
                left_px: point.left_px.as_ref().map(point2),
                right_px: point.right_px.as_ref().map(point2),
            })
            .collect(),
        left_bbox: object.left_bbox.map(|rect| pb::Rect {
            x: rect.x.max(0) as u32,
            y: rect.y.max(0) as u32,
            width: rect.width.max(0) as u32,
            height: rect.height.max(0) as u32,
        }),
        hue: u32::from(object.hue),
    }
}

pub fn ground_truth_container(
    truth: &rovis_sim::ContainerTruth,
    eye: &PinholeIntrinsics,
) -> pb::GroundTruthContainer {
    let projected = rovis_vision::container::box_roi::project_box(eye, &truth.box_pose).ok();
    pb::GroundTruthContainer {
        name: truth.name.to_owned(),
        marker_corners: truth
            .marker_corners_px
            .iter()
            .flatten()
            .map(point2)
            .collect(),
        marker_position_m: Some(point3(&truth.marker.translation)),
        marker_rotation: Some(point3(&truth.marker.rotation.scaled_axis())),
        r#box: Some(container_box(&truth.box_pose)),
        box_corners: projected
            .as_ref()
            .and_then(|projected| {
                projected
                    .corners
                    .iter()
                    .map(|corner| corner.as_ref().map(point2))
                    .collect()
            })
            .unwrap_or_default(),
        roi: projected.and_then(|projected| projected.roi).map(rect),
    }
}

pub fn ground_truth(truth: &SceneTruth) -> pb::GetGroundTruthResponse {
    pb::GetGroundTruthResponse {
        containers: truth
            .containers
            .iter()
            .map(|container| ground_truth_container(container, &truth.left_eye))
            .collect(),
        objects: truth.objects.iter().map(ground_truth_object).collect(),
        pan_tilt: Some(pan_tilt(truth.pan_tilt)),
        illumination: Some(illumination(truth.illumination)),
    }
}

/// SetIllumination's answer: the light now set and the first frame taken under it.
pub fn illumination_set(
    value: Illumination,
    effective_from_sequence: u64,
) -> pb::SetIlluminationResponse {
    pb::SetIlluminationResponse {
        illumination: Some(illumination(value)),
        effective_from_sequence,
    }
}
