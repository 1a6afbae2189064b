//! Conversions of vision.proto's messages: hue intervals, recognised, reconstructed and
//! unmatched objects, the uncertainty curve and taught examples.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::frames::UncertainTransform;
use rovis_vision::segment::{ObjectClass, ShapeFeatures};

use super::common::*;
use super::{frame_transform, row_major};
use crate::error::ServiceError;
use crate::model::camera::{BASE_FRAME, Frames};
use crate::store::StoredExample;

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
    base: Option<&UncertainTransform>,
) -> pb::ReconstructedObject {
    let (name, class) = class_name(Some(object.class));
    let left = &object.left.object;
    let (base_position_m, base_covariance) = in_base(base, &object.position_m, &object.covariance);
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
            .map(|point| {
                let (base_position_m, base_covariance) =
                    in_base(base, &point.position_m, &point.covariance);
                pb::StereoFeaturePoint {
                    name: point.name.to_owned(),
                    left: Some(pixel_uv(&point.left)),
                    right: Some(pixel_uv(&point.right)),
                    position_m: Some(point3(&point.position_m)),
                    reprojection_error_px: point.reprojection_error_px,
                    covariance: row_major(&point.covariance),
                    base_position_m,
                    base_covariance,
                }
            })
            .collect(),
        position_m: Some(point3(&object.position_m)),
        height_m: object.height_m.unwrap_or(0.0),
        width_m: object.width_m.unwrap_or(0.0),
        reprojection_error_px: object.reprojection_error_px,
        depth_sigma_m: object.depth_sigma_m,
        covariance: row_major(&object.covariance),
        base_position_m,
        base_covariance,
        // Reconstruct sets it once the scene has taken the view in.
        scene_object_id: String::new(),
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
    features: &ShapeFeatures,
    stored: Option<&StoredExample>,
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

/// TeachObjectClass' answer: the example stored, the object it was measured on and how many
/// examples its class has now.
pub fn example_taught(
    stored: &StoredExample,
    object: pb::RecognizedObject,
    examples_of_class: usize,
) -> pb::TeachObjectClassResponse {
    pb::TeachObjectClassResponse {
        example: Some(object_example(stored.class, &stored.features, Some(stored))),
        object: Some(object),
        examples_of_class: examples_of_class as u32,
    }
}

/// ListObjectExamples' answer: the built-in examples, then the taught ones.
pub fn example_list(
    built_in: &[(ObjectClass, ShapeFeatures)],
    taught: &[StoredExample],
) -> pb::ListObjectExamplesResponse {
    let built_in = built_in
        .iter()
        .map(|(class, features)| object_example(*class, features, None));
    let taught = taught
        .iter()
        .map(|example| object_example(example.class, &example.features, Some(example)));
    pb::ListObjectExamplesResponse {
        examples: built_in.chain(taught).collect(),
    }
}

pub fn example_forgotten(removed: &StoredExample) -> pb::ForgetObjectExampleResponse {
    pb::ForgetObjectExampleResponse {
        forgotten: Some(object_example(
            removed.class,
            &removed.features,
            Some(removed),
        )),
    }
}

/// SegmentAndRecognize's answer for `roi` of a `width` x `height` image; the curve only when
/// asked for (`with_curve`). The frame's sequence and time are the caller's to fill in.
pub fn segmentation(
    segmentation: &rovis_vision::segment::Segmentation,
    objects: Vec<pb::RecognizedObject>,
    with_curve: bool,
    (roi, (width, height)): (opencv::core::Rect, (u32, u32)),
    overlay: Option<pb::Image>,
) -> pb::SegmentAndRecognizeResponse {
    pb::SegmentAndRecognizeResponse {
        objects,
        curve: if with_curve {
            segmentation.curve.points.iter().map(curve_point).collect()
        } else {
            Vec::new()
        },
        roi: Some(rect(roi)),
        width: u32::from(segmentation.curve.width),
        image_width: width,
        image_height: height,
        frame_sequence: 0,
        capture_time: None,
        overlay,
        s_min: u32::from(segmentation.params.chroma.s_min),
        dim_light: segmentation.params.smooth,
    }
}

/// One frame of TrackSegmentation: the tracked objects (each recognised, in the tracker's
/// order), the tracker's window and width. The frame's sequence and time are the caller's.
pub fn tracking_step(
    step: &rovis_vision::segment::TrackStep,
    objects: Vec<pb::RecognizedObject>,
    (roi, width): (opencv::core::Rect, u8),
    processing_ms: f64,
) -> pb::TrackSegmentationResponse {
    pb::TrackSegmentationResponse {
        frame_sequence: 0,
        capture_time: None,
        objects: step
            .objects
            .iter()
            .zip(objects)
            .map(|(tracked, object)| pb::TrackedObject {
                id: tracked.id,
                object: Some(object),
                iterations: tracked.iterations,
                locked: tracked.locked,
            })
            .collect(),
        full_sweep: step.full_sweep,
        retired_ids: step.retired.clone(),
        roi: Some(rect(roi)),
        width: u32::from(width),
        processing_ms,
        s_min: u32::from(step.segment.chroma.s_min),
        dim_light: step.dim_light,
    }
}

/// Reconstruct's answer for `roi`. The frame's sequence and time are the caller's.
/// Reconstruct's answer: every position in the camera's frame, and in the base frame too when
/// `frames` knows base_T_camera.
pub fn reconstruction(
    result: &rovis_vision::stereo::reconstruct::Reconstruction,
    roi: opencv::core::Rect,
    right_view: Option<pb::Image>,
    frames: &Frames,
) -> pb::ReconstructResponse {
    let base = frames.base_t_camera.as_ref().ok();
    pb::ReconstructResponse {
        objects: result
            .objects
            .iter()
            .map(|object| reconstructed_object(object, base))
            .collect(),
        unmatched: result.unmatched.iter().map(unmatched_object).collect(),
        roi: Some(rect(roi)),
        frame_sequence: 0,
        capture_time: None,
        right_view,
        camera_frame: frames.camera_frame.clone(),
        base_t_camera: base
            .map(|transform| frame_transform(BASE_FRAME, &frames.camera_frame, transform)),
        base_frame_unavailable: frames
            .base_t_camera
            .as_ref()
            .err()
            .cloned()
            .unwrap_or_default(),
        // A camera's frame sets it with the sequence and time.
        head_pose: None,
    }
}

/// A point's position and covariance in the base frame, when `base` (base_T_camera) is known.
fn in_base(
    base: Option<&UncertainTransform>,
    position: &nalgebra::Vector3<f64>,
    covariance: &nalgebra::Matrix3<f64>,
) -> (Option<pb::Point3>, Vec<f64>) {
    match base {
        Some(base) => {
            let placed = base.point(position, covariance);
            (
                Some(point3(&placed.position)),
                row_major(&placed.covariance),
            )
        }
        None => (None, Vec::new()),
    }
}

/// DefineRoi's answer for a click: the ROI around the object found there, its box and the
/// hue interval that segmented it, on a `width` x `height` image.
pub fn click_roi(
    found: &rovis_vision::segment::ClickRoi,
    (width, height): (u32, u32),
    frame_sequence: u64,
) -> pb::DefineRoiResponse {
    pb::DefineRoiResponse {
        roi: Some(rect(found.roi)),
        object_bbox: Some(rect(found.object_bbox)),
        hue_interval: Some(hue_interval(found.start, found.width)),
        image_width: width,
        image_height: height,
        frame_sequence,
        ..Default::default()
    }
}
