//! The one place where protobuf messages and domain types meet. Inbound conversions validate
//! and name the offending field; outbound ones never fail.

use std::time::{SystemTime, UNIX_EPOCH};

use nalgebra::{Dim, Matrix, RawStorage};
use rovis_proto::rovis::v1 as pb;
use rovis_vision::camera_model::{CameraCalibration, PinholeIntrinsics};
use rovis_vision::encoding::ImageFormat;
use rovis_vision::sim::{GroundTruthObject, Illumination, ObjectClass, PanTilt, PanTiltLimits};

use crate::camera::{
    CameraDescription, CameraHandle, CameraHealth, CameraState, CaptureMetadata, Eye, SceneTruth,
};
use crate::error::ServiceError;

/// Which eyes a frame request wants.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EyeSelection {
    /// Every eye the camera has.
    All,
    One(Eye),
}

pub fn eye_selection(value: i32, field: &str) -> Result<EyeSelection, ServiceError> {
    match pb::Eye::try_from(value) {
        Ok(pb::Eye::Unspecified) => Ok(EyeSelection::All),
        Ok(pb::Eye::Left) => Ok(EyeSelection::One(Eye::Left)),
        Ok(pb::Eye::Right) => Ok(EyeSelection::One(Eye::Right)),
        Err(_) => Err(ServiceError::invalid(
            field,
            format!("unknown eye {value}; use EYE_LEFT, EYE_RIGHT or EYE_UNSPECIFIED"),
        )),
    }
}

/// JPEG quality when the request leaves it at 0.
const DEFAULT_JPEG_QUALITY: u8 = 90;

pub fn image_format(encoding: i32, jpeg_quality: u32) -> Result<ImageFormat, ServiceError> {
    let quality = match jpeg_quality {
        0 => DEFAULT_JPEG_QUALITY,
        1..=100 => jpeg_quality as u8,
        _ => {
            return Err(ServiceError::invalid(
                "jpeg_quality",
                format!("{jpeg_quality} is not in 1..100 (0 means {DEFAULT_JPEG_QUALITY})"),
            ));
        }
    };
    match pb::ImageEncoding::try_from(encoding) {
        Ok(pb::ImageEncoding::Unspecified | pb::ImageEncoding::Png) => Ok(ImageFormat::Png),
        Ok(pb::ImageEncoding::Jpeg) => Ok(ImageFormat::Jpeg { quality }),
        Ok(pb::ImageEncoding::RawBgr8) => Ok(ImageFormat::Raw),
        Ok(pb::ImageEncoding::RawGray8) => Err(ServiceError::invalid(
            "encoding",
            "cameras deliver colour; use PNG, JPEG or RAW_BGR8",
        )),
        Err(_) => Err(ServiceError::invalid(
            "encoding",
            format!("unknown encoding {encoding}; use PNG, JPEG or RAW_BGR8"),
        )),
    }
}

pub fn image_encoding(format: ImageFormat) -> pb::ImageEncoding {
    match format {
        ImageFormat::Png => pb::ImageEncoding::Png,
        ImageFormat::Jpeg { .. } => pb::ImageEncoding::Jpeg,
        ImageFormat::Raw => pb::ImageEncoding::RawBgr8,
    }
}

pub fn eye(eye: Eye) -> pb::Eye {
    match eye {
        Eye::Left => pb::Eye::Left,
        Eye::Right => pb::Eye::Right,
    }
}

pub fn timestamp(time: SystemTime) -> pbjson_types::Timestamp {
    let since_epoch = time.duration_since(UNIX_EPOCH).unwrap_or_default();
    pbjson_types::Timestamp {
        seconds: since_epoch.as_secs() as i64,
        nanos: since_epoch.subsec_nanos() as i32,
    }
}

fn camera_state(state: CameraState) -> pb::CameraState {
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

pub fn camera_info(camera: &CameraHandle) -> pb::CameraInfo {
    let description: CameraDescription = camera.description();
    let eyes = [Eye::Left, Eye::Right]
        .into_iter()
        .take(description.eyes)
        .map(|value| eye(value) as i32)
        .collect();
    pb::CameraInfo {
        id: camera.id().to_owned(),
        driver: description.driver.to_owned(),
        description: description.description,
        width: description.width,
        height: description.height,
        eyes,
        frame_rate_hz: camera.frame_rate_hz(),
        has_pan_tilt: description.pan_tilt.is_some(),
        pan_tilt_limits: description.pan_tilt.map(pan_tilt_limits),
        has_calibration: description.calibration.is_some(),
        health: Some(camera_health(&camera.health())),
    }
}

pub fn pan_tilt(pose: PanTilt) -> pb::PanTiltPose {
    pb::PanTiltPose {
        pan_deg: pose.pan_deg,
        tilt_deg: pose.tilt_deg,
    }
}

pub fn pan_tilt_from(pose: Option<&pb::PanTiltPose>) -> Result<PanTilt, ServiceError> {
    let pose =
        pose.ok_or_else(|| ServiceError::invalid("pose", "is required: {panDeg, tiltDeg}"))?;
    for (field, value) in [
        ("pose.pan_deg", pose.pan_deg),
        ("pose.tilt_deg", pose.tilt_deg),
    ] {
        if !value.is_finite() {
            return Err(ServiceError::invalid(
                field,
                "must be a finite number of degrees",
            ));
        }
    }
    Ok(PanTilt {
        pan_deg: pose.pan_deg,
        tilt_deg: pose.tilt_deg,
    })
}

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

pub fn capture_metadata(metadata: &CaptureMetadata) -> pb::CaptureMetadata {
    pb::CaptureMetadata {
        exposure_us: metadata.exposure_us,
        gain_db: metadata.gain_db,
        illuminance_lux: metadata
            .illumination
            .map_or(0.0, |value| value.illuminance_lux),
        color_temperature_k: metadata
            .illumination
            .map_or(0.0, |value| value.color_temperature_k),
        pan_tilt: metadata.pan_tilt.map(pan_tilt),
        source: metadata.source.clone().unwrap_or_default(),
    }
}

/// Row-major values of a matrix, as OpenCV and the proto store them (nalgebra is column-major).
fn row_major<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(matrix: &Matrix<f64, R, C, S>) -> Vec<f64> {
    let (rows, columns) = matrix.shape();
    (0..rows)
        .flat_map(|row| (0..columns).map(move |column| matrix[(row, column)]))
        .collect()
}

fn intrinsics(eye: &PinholeIntrinsics) -> pb::CameraIntrinsics {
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

fn object_class(class: ObjectClass) -> pb::ObjectClass {
    match class {
        ObjectClass::Bottle => pb::ObjectClass::Bottle,
        ObjectClass::Glass => pb::ObjectClass::Glass,
        ObjectClass::Handle => pb::ObjectClass::Handle,
    }
}

fn point3(point: &nalgebra::Vector3<f64>) -> pb::Point3 {
    pb::Point3 {
        x: point.x,
        y: point.y,
        z: point.z,
    }
}

pub fn point2(point: &nalgebra::Point2<f64>) -> pb::Point2 {
    pb::Point2 {
        x: point.x,
        y: point.y,
    }
}

fn ground_truth_object(object: &GroundTruthObject) -> pb::GroundTruthObject {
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

fn ground_truth_container(
    truth: &rovis_vision::sim::ContainerTruth,
    eye: &PinholeIntrinsics,
) -> pb::GroundTruthContainer {
    let projected = rovis_vision::container_box::project_box(eye, &truth.box_pose).ok();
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

pub fn rect(rect: opencv::core::Rect) -> pb::Rect {
    pb::Rect {
        x: rect.x.max(0) as u32,
        y: rect.y.max(0) as u32,
        width: rect.width.max(0) as u32,
        height: rect.height.max(0) as u32,
    }
}

/// A request's rectangle; values beyond i32 become out-of-image rectangles that validation refuses.
pub fn rect_from(rect: pb::Rect) -> opencv::core::Rect {
    let clamp = |value: u32| value.min(i32::MAX as u32) as i32;
    opencv::core::Rect::new(
        clamp(rect.x),
        clamp(rect.y),
        clamp(rect.width),
        clamp(rect.height),
    )
}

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

/// A container box from a request (at `field`), checked for presence; the values are checked
/// by the projection or the geometry's validation.
pub fn box_pose(
    message: &pb::ContainerBox,
    field: &str,
) -> Result<rovis_vision::container_box::BoxPose, ServiceError> {
    let vector = |point: Option<pb::Point3>, name: &str, hint: &str| {
        point
            .map(|point| nalgebra::Vector3::new(point.x, point.y, point.z))
            .ok_or_else(|| {
                ServiceError::invalid(format!("{field}.{name}"), format!("is required: {hint}"))
            })
    };
    Ok(rovis_vision::container_box::BoxPose {
        center_m: vector(message.center_m, "center_m", "{x, y, z} in metres")?,
        rotation: message
            .rotation
            .map_or_else(nalgebra::Vector3::zeros, |point| {
                nalgebra::Vector3::new(point.x, point.y, point.z)
            }),
        size_m: vector(message.size_m, "size_m", "{x, y, z} edge lengths in metres")?,
    })
}

pub fn container_box(pose: &rovis_vision::container_box::BoxPose) -> pb::ContainerBox {
    pb::ContainerBox {
        center_m: Some(point3(&pose.center_m)),
        rotation: Some(point3(&pose.rotation)),
        size_m: Some(point3(&pose.size_m)),
    }
}

pub fn container(entry: &crate::containers::ContainerEntry) -> pb::Container {
    use crate::containers::Origin;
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
        model_width: entry.model.width(),
        model_height: entry.model.height(),
        model_features: entry.model.feature_count() as u32,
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
        &rovis_vision::container_box::BoxPose,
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

fn pixel_uv(point: &nalgebra::Point2<f64>) -> pb::Pixel {
    pb::Pixel {
        u: point.x,
        v: point.y,
    }
}

pub fn reconstructed_object(
    object: &rovis_vision::reconstruct::ReconstructedObject,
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
    object: &rovis_vision::reconstruct::UnmatchedObject,
) -> pb::UnmatchedObject {
    pb::UnmatchedObject {
        class_name: object.class.name().to_owned(),
        left_bbox: Some(rect(object.left.object.bbox)),
        reason: object.reason.clone(),
    }
}

/// A class verdict in contract terms; `None` is noise.
pub fn class_name(class: Option<ObjectClass>) -> (&'static str, pb::ObjectClass) {
    match class {
        Some(class) => (class.name(), object_class(class)),
        None => ("noise", pb::ObjectClass::Noise),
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
        built_in: stored.is_none(),
        note: stored.map_or_else(
            || "built in: the synthetic FRIEND scene under office light".to_owned(),
            |example| example.note.clone(),
        ),
        created_at: stored.map(|example| timestamp(example.created_at)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrices_go_out_row_major() {
        let eye = PinholeIntrinsics {
            width: 10,
            height: 8,
            fx: 5.0,
            fy: 6.0,
            cx: 4.5,
            cy: 3.5,
            distortion: vec![],
        };
        assert_eq!(
            intrinsics(&eye).camera_matrix,
            vec![5.0, 0.0, 4.5, 0.0, 6.0, 3.5, 0.0, 0.0, 1.0]
        );
    }

    #[test]
    fn bad_enum_values_and_qualities_name_the_field() {
        let ServiceError::InvalidArgument { violations } = eye_selection(7, "eye").unwrap_err()
        else {
            panic!()
        };
        assert_eq!(violations[0].field, "eye");
        let ServiceError::InvalidArgument { violations } = image_format(1, 101).unwrap_err() else {
            panic!()
        };
        assert_eq!(violations[0].field, "jpeg_quality");
        assert_eq!(image_format(0, 0).unwrap(), ImageFormat::Png);
        assert_eq!(
            image_format(2, 0).unwrap(),
            ImageFormat::Jpeg { quality: 90 }
        );
    }
}
