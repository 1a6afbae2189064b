//! Conversions of common.proto's messages: eyes, image encodings, geometry (rigid transforms
//! too), timestamps, object classes, pan-tilt poses and container boxes.

use std::time::{SystemTime, UNIX_EPOCH};

use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::{BayerPattern, ImageFormat, RawLayout};
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::segment::ObjectClass;

use crate::error::ServiceError;
use crate::model::camera::{Eye, EyeSelection};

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

/// What an uploaded `Image` holds: a PNG or JPEG file (its size in its header), or raw pixels
/// of a layout (its size in the message).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UploadEncoding {
    File,
    Raw(RawLayout),
}

/// An uploaded image's encoding; INVALID_ARGUMENT naming `field` for an unknown one.
pub fn upload_encoding(encoding: i32, field: &str) -> Result<UploadEncoding, ServiceError> {
    let raw = |layout| Ok(UploadEncoding::Raw(layout));
    match pb::ImageEncoding::try_from(encoding) {
        Ok(pb::ImageEncoding::Png | pb::ImageEncoding::Jpeg | pb::ImageEncoding::Unspecified) => {
            Ok(UploadEncoding::File)
        }
        Ok(pb::ImageEncoding::RawBgr8) => raw(RawLayout::Bgr8),
        Ok(pb::ImageEncoding::RawGray8) => raw(RawLayout::Gray8),
        Ok(pb::ImageEncoding::RawBayerRggb8) => raw(RawLayout::Bayer(BayerPattern::Rggb)),
        Ok(pb::ImageEncoding::RawBayerBggr8) => raw(RawLayout::Bayer(BayerPattern::Bggr)),
        Ok(pb::ImageEncoding::RawBayerGrbg8) => raw(RawLayout::Bayer(BayerPattern::Grbg)),
        Ok(pb::ImageEncoding::RawBayerGbrg8) => raw(RawLayout::Bayer(BayerPattern::Gbrg)),
        Err(_) => Err(ServiceError::invalid(
            format!("{field}.encoding"),
            format!("unknown encoding {encoding}"),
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
        Ok(
            pb::ImageEncoding::RawGray8
            | pb::ImageEncoding::RawBayerRggb8
            | pb::ImageEncoding::RawBayerBggr8
            | pb::ImageEncoding::RawBayerGrbg8
            | pb::ImageEncoding::RawBayerGbrg8,
        ) => Err(ServiceError::invalid(
            "encoding",
            "rovisd answers colour images; use PNG, JPEG or RAW_BGR8 (grey and Bayer are for uploads)",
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

/// An image encoded as `format`, as the contract's message. CPU work: call it on the pool.
pub fn image(image: &opencv::core::Mat, format: ImageFormat) -> Result<pb::Image, ServiceError> {
    let data = rovis_vision::encoding::encode(image, format)
        .map_err(|error| ServiceError::from_vision(error, "encoding"))?;
    Ok(pb::Image {
        encoding: image_encoding(format) as i32,
        width: opencv::prelude::MatTraitConst::cols(image) as u32,
        height: opencv::prelude::MatTraitConst::rows(image) as u32,
        data,
    })
}

/// A stored PNG as the contract's image.
pub fn png_image(width: u32, height: u32, data: Vec<u8>) -> pb::Image {
    pb::Image {
        encoding: pb::ImageEncoding::Png as i32,
        width,
        height,
        data,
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

/// Milliseconds since the Unix epoch, as the store keeps times (0 before it).
pub fn unix_ms(time: SystemTime) -> i64 {
    time.duration_since(UNIX_EPOCH)
        .map_or(0, |since| since.as_millis() as i64)
}

/// A store's milliseconds since the Unix epoch (negative: the epoch) as a Timestamp.
pub fn timestamp_ms(ms: i64) -> pbjson_types::Timestamp {
    timestamp(UNIX_EPOCH + std::time::Duration::from_millis(ms.max(0) as u64))
}

pub fn pan_tilt(pose: PanTilt) -> pb::PanTiltPose {
    pb::PanTiltPose {
        pan_deg: pose.pan_deg,
        tilt_deg: pose.tilt_deg,
    }
}

pub fn pan_tilt_from(pose: Option<&pb::PanTiltPose>) -> Result<PanTilt, ServiceError> {
    pan_tilt_at(pose, "pose")
}

/// A head pose the request carries in `field`.
pub fn pan_tilt_at(pose: Option<&pb::PanTiltPose>, field: &str) -> Result<PanTilt, ServiceError> {
    let pose =
        pose.ok_or_else(|| ServiceError::invalid(field, "is required: {panDeg, tiltDeg}"))?;
    for (field, value) in [
        (format!("{field}.pan_deg"), pose.pan_deg),
        (format!("{field}.tilt_deg"), pose.tilt_deg),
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

pub fn object_class(class: ObjectClass) -> pb::ObjectClass {
    match class {
        ObjectClass::Bottle => pb::ObjectClass::Bottle,
        ObjectClass::Glass => pb::ObjectClass::Glass,
        ObjectClass::Handle => pb::ObjectClass::Handle,
    }
}

pub fn point3(point: &nalgebra::Vector3<f64>) -> pb::Point3 {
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

/// A container box from a request (at `field`), checked for presence; the values are checked
/// by the projection or the geometry's validation.
pub fn box_pose(
    message: &pb::ContainerBox,
    field: &str,
) -> Result<rovis_vision::container::box_roi::BoxPose, ServiceError> {
    let vector = |point: Option<pb::Point3>, name: &str, hint: &str| {
        point
            .map(|point| nalgebra::Vector3::new(point.x, point.y, point.z))
            .ok_or_else(|| {
                ServiceError::invalid(format!("{field}.{name}"), format!("is required: {hint}"))
            })
    };
    Ok(rovis_vision::container::box_roi::BoxPose {
        center_m: vector(message.center_m, "center_m", "{x, y, z} in metres")?,
        rotation: message
            .rotation
            .map_or_else(nalgebra::Vector3::zeros, |point| {
                nalgebra::Vector3::new(point.x, point.y, point.z)
            }),
        size_m: vector(message.size_m, "size_m", "{x, y, z} edge lengths in metres")?,
    })
}

pub fn container_box(pose: &rovis_vision::container::box_roi::BoxPose) -> pb::ContainerBox {
    pb::ContainerBox {
        center_m: Some(point3(&pose.center_m)),
        rotation: Some(point3(&pose.rotation)),
        size_m: Some(point3(&pose.size_m)),
    }
}

/// A class verdict in contract terms; `None` is noise.
pub fn class_name(class: Option<ObjectClass>) -> (&'static str, pb::ObjectClass) {
    match class {
        Some(class) => (class.name(), object_class(class)),
        None => ("noise", pb::ObjectClass::Noise),
    }
}

/// A rigid transform from a request, refused (naming `field`) when it is missing, not finite,
/// its quaternion not of unit norm (within 1e-6: not a rotation), or its translation farther
/// than a cell is (a pose in millimetres).
pub fn transform(
    message: Option<&pb::Transform>,
    field: &str,
) -> Result<nalgebra::Isometry3<f64>, ServiceError> {
    let message = message.ok_or_else(|| {
        ServiceError::invalid(
            field,
            "is required: {translation: {x, y, z} metres, rotation: {w, x, y, z}}",
        )
    })?;
    let translation = message.translation.unwrap_or_default();
    let rotation = message.rotation.ok_or_else(|| {
        ServiceError::invalid(
            format!("{field}.rotation"),
            "is required: a unit quaternion {w, x, y, z}",
        )
    })?;
    let quaternion = nalgebra::Quaternion::new(rotation.w, rotation.x, rotation.y, rotation.z);
    let norm = quaternion.norm();
    if !(norm.is_finite() && (norm - 1.0).abs() <= 1e-6) {
        return Err(ServiceError::invalid(
            format!("{field}.rotation"),
            format!(
                "has norm {norm}, not 1: a rotation is a unit quaternion (give the controller's at full precision)"
            ),
        ));
    }
    let pose = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(translation.x, translation.y, translation.z),
        nalgebra::UnitQuaternion::new_unchecked(quaternion),
    );
    rovis_vision::hand_eye::poses::check(&pose)
        .map_err(|reason| ServiceError::invalid(field, reason))?;
    Ok(pose)
}

/// A rigid transform as the API writes it.
pub fn transform_message(pose: &nalgebra::Isometry3<f64>) -> pb::Transform {
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
    pb::Transform {
        translation: Some(pb::Point3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        rotation: Some(pb::Quaternion {
            w: q.w,
            x: q.i,
            y: q.j,
            z: q.k,
        }),
    }
}
