//! DetectContainer, and the one detection path (`locate`) that DetectContainer, DefineRoi and
//! CenterContainer all use.

use std::sync::Arc;
use std::time::Instant;

use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::Cancel;
use rovis_vision::container::Rejection;
use rovis_vision::container::box_roi::{ProjectedBox, project_box};
use rovis_vision::encoding::ImageFormat;
use rovis_vision::overlay::{ContainerOverlay, draw_container};
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

use crate::cameras::Eye;
use crate::cameras::sources::{self, SourceImage};
use crate::convert;
use crate::error::ServiceError;
use crate::model::container::{ContainerEntry, Located, Posed};
use crate::state::AppState;

/// Detects `entry` in `image` (inside `region` when given) and, with the eye's calibration,
/// measures its pose and projects its box. CPU work: call it on the pool, with the job's
/// `cancel`.
pub fn locate(
    entry: &ContainerEntry,
    image: &Mat,
    region: Option<Rect>,
    intrinsics: Option<&PinholeIntrinsics>,
    cancel: &Cancel,
) -> Result<Result<Located, Rejection>, ServiceError> {
    let vision_error = |error| ServiceError::from_vision(error, "search_region");
    let model = crate::containers::entry::marker(entry)?;
    let detection = match model.detect(image, region, cancel).map_err(vision_error)? {
        Ok(detection) => detection,
        Err(rejection) => return Ok(Err(rejection)),
    };
    let posed = match intrinsics {
        None => None,
        Some(intrinsics) => {
            let marker = entry
                .geometry
                .marker_pose(model, &detection, intrinsics)
                .map_err(vision_error)?;
            let box_pose = entry.geometry.box_in_eye(&marker);
            let projected = project_box(intrinsics, &box_pose).map_err(vision_error)?;
            Some(Posed {
                marker,
                box_pose,
                projected,
            })
        }
    };
    Ok(Ok(Located { detection, posed }))
}

/// The eye's model from a camera's calibration (the right eye's needs a stereo calibration).
pub fn eye_intrinsics(
    calibration: &rovis_vision::stereo::camera_model::CameraCalibration,
    eye: Eye,
) -> &PinholeIntrinsics {
    match (eye, &calibration.stereo) {
        (Eye::Right, Some(stereo)) => &stereo.right,
        _ => &calibration.left,
    }
}

/// The calibration of a camera source's eye, or why there is none: uploads have no camera and
/// a camera may be uncalibrated.
fn source_intrinsics(
    state: &AppState,
    request_source: Option<&pb::FrameSource>,
    source: &SourceImage,
) -> Result<PinholeIntrinsics, String> {
    let (Some(pb::frame_source::Source::Camera(camera_ref)), SourceImage::Camera { eye, .. }) = (
        request_source.and_then(|source| source.source.as_ref()),
        source,
    ) else {
        return Err("an uploaded image has no calibration: marker outline only".into());
    };
    let camera = state
        .cameras
        .get(&camera_ref.camera_id)
        .map_err(|error| error.to_string())?;
    match camera.description().calibration {
        Some(calibration) => Ok(eye_intrinsics(&calibration, *eye).clone()),
        None => Err(format!(
            "camera '{}' has no calibration: marker outline only (calibrate it for pose and box)",
            camera.id()
        )),
    }
}

pub async fn detect_container(
    state: &AppState,
    request: &pb::DetectContainerRequest,
) -> Result<pb::DetectContainerResponse, ServiceError> {
    let entry = state.containers.get(&request.container)?;
    let region = request.search_region.map(convert::rect_from);
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let intrinsics = source_intrinsics(state, request.source.as_ref(), &source);
    let return_overlay = request.return_overlay;
    let job_source = source.clone();
    let mut response = state
        .cpu
        .run_cancellable(move |cancel| {
            let started = Instant::now();
            let image = job_source.mat()?;
            let located = locate(&entry, image, region, intrinsics.as_ref().ok(), cancel)?;
            let found = match &located {
                Ok(located) => Ok(located),
                Err(rejection) => Err(rejection.to_string()),
            };
            let overlay = match &located {
                Ok(located) if return_overlay => Some(overlay(image, &entry.name, located)?),
                _ => None,
            };
            let mut response = convert::container_detected(
                &entry.name,
                (image.cols() as u32, image.rows() as u32),
                found,
                intrinsics.as_ref().err().cloned(),
                overlay,
            );
            response.processing_ms = started.elapsed().as_secs_f64() * 1e3;
            Ok::<_, ServiceError>(response)
        })
        .await??;
    response.frame_sequence = source.frame().map_or(0, |frame| frame.sequence);
    Ok(response)
}

/// DefineRoi from a container of the World Model: detected in the source camera eye's newest
/// frame, posed with its calibration, its box projected and bounded.
pub async fn roi_from_container_name(
    state: &AppState,
    request: &pb::DefineRoiRequest,
    name: &str,
    margin: i32,
) -> Result<pb::DefineRoiResponse, ServiceError> {
    let entry = state.containers.get(name)?;
    let (camera, eye, calibration) = sources::calibrated_camera(
        state,
        request.source.as_ref(),
        "the pose uses its calibration",
    )?;
    let intrinsics = eye_intrinsics(&calibration, eye).clone();
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let job_source = source.clone();
    let job_entry = entry.clone();
    let job_intrinsics = intrinsics.clone();
    let located = state
        .cpu
        .run_cancellable(move |cancel| {
            locate(
                &job_entry,
                job_source.mat()?,
                None,
                Some(&job_intrinsics),
                cancel,
            )
        })
        .await??
        .map_err(|rejection| ServiceError::ContainerNotSeen {
            container: entry.name.clone(),
            camera: camera.id().to_owned(),
            reason: rejection.to_string(),
        })?;
    let posed = located
        .posed
        .as_ref()
        .ok_or_else(|| ServiceError::Internal("a calibrated detection has no pose".into()))?;
    let mut response = box_roi(camera.id(), &posed.projected, &intrinsics, margin)?;
    response.frame_sequence = source.frame().map_or(0, |frame| frame.sequence);
    response.container_detection = Some(convert::container_detection(
        &entry.name,
        &located.detection,
        Some((&posed.marker, &posed.box_pose)),
    ));
    Ok(response)
}

/// DefineRoi's answer for a projected box: its bound with `margin` within the image, its
/// corners and whether it was cut; NOT_FOUND when no part of it is in view.
pub fn box_roi(
    camera_id: &str,
    projected: &ProjectedBox,
    intrinsics: &PinholeIntrinsics,
    margin: i32,
) -> Result<pb::DefineRoiResponse, ServiceError> {
    let roi = projected
        .roi
        .ok_or_else(|| ServiceError::ContainerOutOfView {
            camera: camera_id.to_owned(),
        })?;
    let roi = rovis_vision::segment::expand_within(
        roi,
        margin,
        intrinsics.width as i32,
        intrinsics.height as i32,
    );
    Ok(convert::box_roi(roi, intrinsics, projected))
}

fn overlay(image: &Mat, container: &str, located: &Located) -> Result<pb::Image, ServiceError> {
    let inliers: Vec<_> = located
        .detection
        .inliers
        .iter()
        .map(|(_, frame)| *frame)
        .collect();
    let label = match &located.posed {
        Some(posed) => format!(
            "{container}: {} inliers, {:.2} m away",
            inliers.len(),
            posed.marker.translation.norm()
        ),
        None => format!("{container}: {} inliers", inliers.len()),
    };
    let picture = draw_container(
        image,
        &ContainerOverlay {
            marker: located.detection.corners,
            inliers: &inliers,
            box_corners: located.posed.as_ref().map(|posed| &posed.projected.corners),
            label,
        },
    )
    .map_err(|error| ServiceError::vision_failure(error, "drawing the detection"))?;
    convert::image(&picture, ImageFormat::Png)
}
