//! Conversions of vision.proto's messages: hue intervals, recognised, reconstructed and
//! unmatched objects, the uncertainty curve and taught examples.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::segment::ObjectClass;

use super::common::*;
use crate::error::ServiceError;

/// The interval [start, start + width] as the wire's {lo, hi}, hi wrapping past 179.
pub fn hue_interval(start: u8, width: u8) -> pb::HueInterval {
    let steps = rovis_vision::segment::HUE_STEPS as u32;
    pb::HueInterval {
        lo: u32::from(start),
        hi: (u32::from(start) + u32::from(width)) % steps,
    }
}

pub fn curve_point(point: &rovis_vision::segment::CurvePoint) -> pb::CurvePoint {
    pb::CurvePoint {
        increment: u32::from(point.increment),
        segmented: point.segmented,
        interior: point.interior,
        uncertainty: point.uncertainty,
    }
}

pub fn recognized_object(
    candidate: &rovis_vision::segment::Candidate,
    class_name: &str,
    class: pb::ObjectClass,
    confidence: f64,
    points: &[rovis_vision::segment::FeaturePoint],
) -> pb::RecognizedObject {
    let object = &candidate.object;
    pb::RecognizedObject {
        class_name: class_name.to_owned(),
        object_class: class as i32,
        confidence,
        hue_interval: Some(hue_interval(object.start, object.width)),
        uncertainty: candidate.uncertainty,
        area_px: object.area_px,
        bbox: Some(rect(object.bbox)),
        feature_points: points
            .iter()
            .map(|point| pb::FeaturePoint {
                name: point.name.to_owned(),
                u: point.position.x,
                v: point.position.y,
            })
            .collect(),
        centroid: Some(point2(&object.centroid)),
        hu_moments: object.hu_moments.to_vec(),
        mask: None,
    }
}

pub fn pixel_uv(point: &nalgebra::Point2<f64>) -> pb::Pixel {
    pb::Pixel {
        u: point.x,
        v: point.y,
    }
}

pub fn reconstructed_object(
    object: &rovis_vision::stereo::reconstruct::ReconstructedObject,
) -> pb::ReconstructedObject {
    let (name, class) = class_name(Some(object.class));
    let left = &object.left.object;
    pb::ReconstructedObject {
        class_name: name.to_owned(),
        object_class: class as i32,
        confidence: object.confidence,
        hue_interval: Some(hue_interval(left.start, left.width)),
        left_bbox: Some(rect(left.bbox)),
        right_bbox: Some(rect(object.right_bbox)),
        feature_points: object
            .points
            .iter()
            .map(|point| pb::StereoFeaturePoint {
                name: point.name.to_owned(),
                left: Some(pixel_uv(&point.left)),
                right: Some(pixel_uv(&point.right)),
                position_m: Some(point3(&point.position_m)),
                reprojection_error_px: point.reprojection_error_px,
            })
            .collect(),
        position_m: Some(point3(&object.position_m)),
        height_m: object.height_m.unwrap_or(0.0),
        width_m: object.width_m.unwrap_or(0.0),
        reprojection_error_px: object.reprojection_error_px,
        depth_sigma_m: object.depth_sigma_m,
    }
}

pub fn unmatched_object(
    object: &rovis_vision::stereo::reconstruct::UnmatchedObject,
) -> pb::UnmatchedObject {
    pb::UnmatchedObject {
        class_name: object.class.name().to_owned(),
        left_bbox: Some(rect(object.left.object.bbox)),
        reason: object.reason.clone(),
    }
}

/// A class that examples can be taught for (not noise: noise is what matches no class).
pub fn teachable_class(value: i32, field: &str) -> Result<ObjectClass, ServiceError> {
    match pb::ObjectClass::try_from(value) {
        Ok(pb::ObjectClass::Bottle) => Ok(ObjectClass::Bottle),
        Ok(pb::ObjectClass::Glass) => Ok(ObjectClass::Glass),
        Ok(pb::ObjectClass::Handle) => Ok(ObjectClass::Handle),
        Ok(pb::ObjectClass::Noise) => Err(ServiceError::invalid(
            field,
            "noise is what matches no class and cannot be taught; teach OBJECT_CLASS_BOTTLE, _GLASS or _HANDLE",
        )),
        Ok(pb::ObjectClass::Unspecified) => Err(ServiceError::invalid(
            field,
            "is required: OBJECT_CLASS_BOTTLE, OBJECT_CLASS_GLASS or OBJECT_CLASS_HANDLE",
        )),
        Err(_) => Err(ServiceError::invalid(
            field,
            format!("unknown class {value}; use OBJECT_CLASS_BOTTLE, _GLASS or _HANDLE"),
        )),
    }
}

/// A reference example: built in (`stored` is `None`) or taught.
pub fn object_example(
    class: ObjectClass,
    features: &rovis_vision::segment::ShapeFeatures,
    stored: Option<&crate::store::StoredExample>,
) -> pb::ObjectExample {
    let (name, object_class) = class_name(Some(class));
    pb::ObjectExample {
        id: stored.map_or(0, |example| example.id),
        class_name: name.to_owned(),
        object_class: object_class as i32,
        hu_moments: features.hu.to_vec(),
        elongation: features.elongation,
        fill: features.fill,
        taper: features.taper,
        built_in: stored.is_none(),
        note: stored.map_or_else(
            || "built in: the synthetic FRIEND scene under office light".to_owned(),
            |example| example.note.clone(),
        ),
        created_at: stored.map(|example| timestamp(example.created_at)),
    }
}
