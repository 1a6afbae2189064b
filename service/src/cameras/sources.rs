//! Where a vision request's image comes from: a camera eye's newest frame or an upload.

use std::sync::Arc;

use opencv::core::Mat;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding;
use rovis_vision::stereo::camera_model::CameraCalibration;

use crate::cameras::EyeSelection;
use crate::cameras::frames::eyes_for;
use crate::cameras::{CameraHandle, Eye, Frame};
use crate::convert::{self, UploadEncoding};
use crate::error::ServiceError;
use crate::state::AppState;

/// The image a vision job works on.
#[derive(Debug)]
pub enum SourceImage {
    Camera {
        camera: Arc<str>,
        frame: Arc<Frame>,
        eye: Eye,
    },
    /// Decoded once, shared with the recent-uploads cache.
    Uploaded(Arc<Mat>),
}

impl SourceImage {
    pub fn mat(&self) -> Result<&Mat, ServiceError> {
        match self {
            SourceImage::Camera { frame, eye, .. } => frame.eye(*eye),
            SourceImage::Uploaded(image) => Ok(image),
        }
    }

    pub fn frame(&self) -> Option<&Frame> {
        match self {
            SourceImage::Camera { frame, .. } => Some(frame),
            SourceImage::Uploaded(_) => None,
        }
    }

    /// Where the image came from, for people: "upload", or the camera and frame with what the
    /// frame was replayed from ("workcell frame 12: assembly 11: LWR drive missing").
    pub fn describe(&self) -> String {
        match self {
            SourceImage::Camera { camera, frame, .. } => match &frame.metadata.source {
                Some(source) => format!("{camera} frame {}: {source}", frame.sequence),
                None => format!("{camera} frame {}", frame.sequence),
            },
            SourceImage::Uploaded(_) => "upload".into(),
        }
    }
}

/// The part of a source image under `rect` (a copy), refused at `field` when it is not inside.
pub fn cut(image: &Mat, rect: opencv::core::Rect, field: &str) -> Result<Mat, ServiceError> {
    rovis_vision::inspect::checks::region(image, rect).map_err(|error| match error {
        error @ rovis_vision::VisionError::RoiOutOfBounds { .. } => {
            ServiceError::invalid(field, error.to_string())
        }
        other => ServiceError::from_vision(other, field),
    })
}

/// The camera, eye and calibration of a request whose work needs the calibration (container
/// ROIs): INVALID_ARGUMENT for an upload (`why` says what the calibration is for),
/// FAILED_PRECONDITION for an uncalibrated camera.
pub fn calibrated_camera<'a>(
    state: &'a AppState,
    source: Option<&pb::FrameSource>,
    why: &str,
) -> Result<(&'a CameraHandle, Eye, CameraCalibration), ServiceError> {
    let Some(pb::frame_source::Source::Camera(camera_ref)) =
        source.and_then(|source| source.source.as_ref())
    else {
        return Err(ServiceError::invalid(
            "source",
            format!("a container ROI needs a camera source {{cameraId, eye}}: {why}"),
        ));
    };
    let (camera, eye) = camera_eye(state, camera_ref, "source.camera.eye")?;
    let calibration = crate::cameras::describe::calibration_of(camera)?;
    Ok((camera, eye, calibration))
}

/// The camera and the one eye a request names (`field` is the eye's field path); the
/// unspecified eye means the left one.
pub fn camera_eye<'a>(
    state: &'a AppState,
    camera_ref: &pb::CameraRef,
    field: &str,
) -> Result<(&'a CameraHandle, Eye), ServiceError> {
    let camera = state.cameras.get(&camera_ref.camera_id)?;
    let eye = match convert::eye_selection(camera_ref.eye, field)? {
        EyeSelection::All => Eye::Left,
        EyeSelection::One(eye) => eye,
    };
    eyes_for(camera, EyeSelection::One(eye)).map_err(|_| {
        ServiceError::invalid(
            field,
            format!(
                "camera '{}' is a mono camera; it has only EYE_LEFT",
                camera.id()
            ),
        )
    })?;
    Ok((camera, eye))
}

/// Resolves `source` (field `source` of the request): waits for a camera frame, or decodes the
/// upload on the CPU pool.
pub async fn resolve(
    state: &AppState,
    source: Option<&pb::FrameSource>,
) -> Result<SourceImage, ServiceError> {
    let source = source
        .and_then(|source| source.source.as_ref())
        .ok_or_else(|| {
            ServiceError::invalid(
                "source",
                "is required: a camera {cameraId, eye} or an uploaded image",
            )
        })?;
    match source {
        pb::frame_source::Source::Camera(camera_ref) => {
            let (camera, eye) = camera_eye(state, camera_ref, "source.camera.eye")?;
            let frame = camera.frame_after(0, state.frame_wait(), eye).await?;
            Ok(SourceImage::Camera {
                camera: Arc::from(camera.id()),
                frame,
                eye,
            })
        }
        pb::frame_source::Source::Image(image) => {
            let image = image.clone();
            let uploads = Arc::clone(&state.uploads);
            let decoded = state
                .cpu
                .run(move || uploads.get_or_decode(&image, || decode_image(&image, "source.image")))
                .await??;
            Ok(SourceImage::Uploaded(decoded))
        }
    }
}

/// Most pixels one request's uploaded images may decode to, all together: 200 stereo pairs of
/// two 2.5 MP views. Checked from the headers before anything is decoded; a calibration then
/// decodes and examines its images one at a time and keeps only their corners, so memory holds
/// one image (or pair) at a time.
pub const MAX_REQUEST_PIXELS: u64 = 1_000_000_000;

/// A request's uploads counted against [`MAX_REQUEST_PIXELS`] from their headers.
#[derive(Debug, Default)]
pub struct PixelBudget {
    spent: u64,
}

impl PixelBudget {
    /// Counts `pixels` more of the request's list `list` (its field, "pairs"), up to and
    /// including item `index`; refused once the budget is exceeded.
    pub fn spend(&mut self, pixels: u64, list: &str, index: usize) -> Result<(), ServiceError> {
        self.spent += pixels;
        if self.spent > MAX_REQUEST_PIXELS {
            return Err(ServiceError::invalid(
                list,
                format!(
                    "the images up to {list}[{index}] already hold {} pixels; one request may \
                     hold {MAX_REQUEST_PIXELS} (send fewer or smaller {list})",
                    self.spent
                ),
            ));
        }
        Ok(())
    }
}

/// The size an uploaded image will decode to, from its header or its raw size fields, without
/// decoding it: lets a request's whole pixel budget be checked before any pixel is allocated.
pub fn claimed_size(image: &pb::Image, field: &str) -> Result<(u32, u32), ServiceError> {
    match convert::upload_encoding(image.encoding, field)? {
        UploadEncoding::File => encoding::claimed_size(&image.data)
            .map_err(|error| ServiceError::from_vision(error, field)),
        UploadEncoding::Raw(_) => Ok((image.width, image.height)),
    }
}

/// Decodes an uploaded image; `field` is its path in the request, for error messages.
pub fn decode_image(image: &pb::Image, field: &str) -> Result<Mat, ServiceError> {
    let decoded = match convert::upload_encoding(image.encoding, field)? {
        UploadEncoding::File => encoding::decode(&image.data),
        UploadEncoding::Raw(layout) => {
            encoding::from_raw(&image.data, image.width, image.height, layout)
        }
    };
    let decoded = decoded.map_err(|error| ServiceError::from_vision(error, field))?;
    let (width, height) = (
        opencv::prelude::MatTraitConst::cols(&decoded) as u32,
        opencv::prelude::MatTraitConst::rows(&decoded) as u32,
    );
    let claimed = (image.width, image.height);
    if claimed != (0, 0) && claimed != (width, height) {
        return Err(ServiceError::invalid(
            format!("{field}.width"),
            format!(
                "the file is {width}x{height} but the request says {}x{}",
                claimed.0, claimed.1
            ),
        ));
    }
    Ok(decoded)
}

/// The two views of a stereo job: a camera's frame (shared, not copied) or two decoded uploads.
#[derive(Debug)]
pub enum StereoImages {
    Frame(Arc<Frame>),
    Uploaded { left: Mat, right: Mat },
}

impl StereoImages {
    pub fn left(&self) -> Result<&Mat, ServiceError> {
        match self {
            StereoImages::Frame(frame) => frame.eye(Eye::Left),
            StereoImages::Uploaded { left, .. } => Ok(left),
        }
    }

    pub fn right(&self) -> Result<&Mat, ServiceError> {
        match self {
            StereoImages::Frame(frame) => frame.eye(Eye::Right),
            StereoImages::Uploaded { right, .. } => Ok(right),
        }
    }

    pub fn frame(&self) -> Option<&Frame> {
        match self {
            StereoImages::Frame(frame) => Some(frame),
            StereoImages::Uploaded { .. } => None,
        }
    }
}

/// Decodes an uploaded pair (fields `{prefix}.left` and `{prefix}.right`); the two views must
/// be the same size. CPU work: call it on the pool.
pub fn decode_pair(
    left: Option<&pb::Image>,
    right: Option<&pb::Image>,
    prefix: &str,
) -> Result<StereoImages, ServiceError> {
    let image = |image: Option<&pb::Image>, eye: &str| {
        let field = format!("{prefix}.{eye}");
        let image = image.ok_or_else(|| ServiceError::invalid(&field, "is required"))?;
        decode_image(image, &field)
    };
    let left = image(left, "left")?;
    let right = image(right, "right")?;
    let size = |image: &Mat| {
        (
            opencv::prelude::MatTraitConst::cols(image),
            opencv::prelude::MatTraitConst::rows(image),
        )
    };
    let (left_size, right_size) = (size(&left), size(&right));
    if left_size != right_size {
        return Err(ServiceError::invalid(
            format!("{prefix}.right"),
            format!(
                "is {}x{} but the left image is {}x{}",
                right_size.0, right_size.1, left_size.0, left_size.1
            ),
        ));
    }
    Ok(StereoImages::Uploaded { left, right })
}
