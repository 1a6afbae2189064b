//! Reconstruct, shared by gRPC and HTTP: a stereo pair (a camera's newest, or uploaded with
//! its calibration files) through the vision crate's reconstruction on the CPU pool.

use std::sync::Arc;

use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::stereo::calibration_files::from_named_texts;
use rovis_vision::stereo::camera_model::CameraCalibration;
use rovis_vision::stereo::reconstruct::reconstruct as reconstruct_pair;

use crate::cameras::Eye;
use crate::cameras::placement;
use crate::cameras::sources::{StereoImages, decode_pair};
use crate::convert;
use crate::error::ServiceError;
use crate::model::camera::Frames;
use crate::segmentation::segment::mode_params;
use crate::state::AppState;

/// A pair ready for reconstruction, and the frames its answer is in.
struct Pair {
    images: StereoImages,
    calibration: CameraCalibration,
    frames: Frames,
}

async fn pair(state: &AppState, request: &pb::ReconstructRequest) -> Result<Pair, ServiceError> {
    let robot = request
        .robot_pose
        .as_ref()
        .map(|pose| convert::robot_pose(pose, "robot_pose"))
        .transpose()?;
    match &request.source {
        Some(pb::reconstruct_request::Source::CameraId(camera_id)) => {
            let camera = state.cameras.get(camera_id)?;
            if camera.description().eyes < 2 {
                return Err(ServiceError::invalid(
                    "camera_id",
                    format!(
                        "camera '{camera_id}' is a mono camera; reconstruction needs a stereo pair"
                    ),
                ));
            }
            let calibration = crate::cameras::describe::calibration_of(camera)?;
            // Refusals of the robot pose come before any wait for a frame.
            placement::of_camera(camera, robot.as_ref(), None)?;
            let frame = camera
                .frame_after(0, state.frame_wait(), Eye::Right)
                .await?;
            let frames = placement::of_camera(camera, robot.as_ref(), frame.metadata.pan_tilt)?;
            Ok(Pair {
                images: StereoImages::Frame(frame),
                calibration,
                frames,
            })
        }
        Some(pb::reconstruct_request::Source::Uploaded(uploaded)) => {
            let uploaded = uploaded.clone();
            let frames = placement::uploaded(robot.as_ref())?;
            state
                .cpu
                .run(move || {
                    let images = decode_pair(
                        uploaded.left.as_ref(),
                        uploaded.right.as_ref(),
                        "uploaded",
                    )?;
                    let left = images.left()?;
                    if uploaded.calibration.is_empty() {
                        return Err(ServiceError::invalid(
                            "uploaded.calibration",
                            "is required: intrinsics.yml and extrinsics.yml (or ROS left.yaml and right.yaml)",
                        ));
                    }
                    let files: Vec<(String, String)> = uploaded
                        .calibration
                        .iter()
                        .map(|file| (file.name.clone(), file.text.clone()))
                        .collect();
                    let size = (left.cols() as u32, left.rows() as u32);
                    let calibration = from_named_texts(&files, Some(size), "uploaded").map_err(|error| {
                        ServiceError::invalid(format!("uploaded.calibration.{}", error.key), error.reason)
                    })?;
                    if (calibration.left.width, calibration.left.height) != size {
                        return Err(ServiceError::invalid(
                            "uploaded.calibration.image_width",
                            format!(
                                "the calibration is for {}x{} images but these are {}x{}",
                                calibration.left.width, calibration.left.height, size.0, size.1
                            ),
                        ));
                    }
                    if calibration.stereo.is_none() {
                        return Err(ServiceError::invalid(
                            "uploaded.calibration",
                            "is of a mono camera; give the stereo extrinsics (extrinsics.yml or right.yaml)",
                        ));
                    }
                    Ok(Pair {
                        images,
                        calibration,
                        frames,
                    })
                })
                .await?
        }
        None => Err(ServiceError::invalid(
            "source",
            "is required: a stereo camera (cameraId) or an uploaded pair with its calibration",
        )),
    }
}

pub async fn reconstruct(
    state: &AppState,
    request: &pb::ReconstructRequest,
) -> Result<pb::ReconstructResponse, ServiceError> {
    let params = mode_params(
        request.width,
        request.s_min,
        request.v_min,
        request.open_loop.as_ref(),
    )?;
    if request.roi.is_none() && request.click.is_none() {
        return Err(ServiceError::invalid(
            "roi",
            "is required: {x, y, width, height} in the left image (or a click)",
        ));
    }
    let (roi, click) = (request.roi, request.click);
    let return_right_view = request.return_right_view;
    let feeds_scene = !request.leave_scene;
    // The field that carried the pair, for a refusal of its images.
    let image_field = match request.source {
        Some(pb::reconstruct_request::Source::Uploaded(_)) => "uploaded",
        _ => "camera_id",
    };
    let pair = Arc::new(pair(state, request).await?);
    let classifier = state.classes.classifier();
    let job_pair = pair.clone();
    let response = state
        .cpu
        .run_cancellable(move |cancel| {
            let vision = |error| ServiceError::from_vision_params(error, image_field);
            let roi = match (roi, click) {
                (Some(roi), _) => convert::rect_from(roi),
                (None, Some(click)) => {
                    rovis_vision::segment::roi_from_click(
                        job_pair.images.left()?,
                        click.x,
                        click.y,
                        &params,
                        rovis_vision::segment::DEFAULT_ROI_MARGIN_PX,
                        cancel,
                    )
                    .map_err(vision)?
                    .ok_or(ServiceError::NothingAtClick {
                        u: click.x,
                        v: click.y,
                    })?
                    .roi
                }
                (None, None) => {
                    return Err(ServiceError::invalid("roi", "is required"));
                }
            };
            let result = reconstruct_pair(
                job_pair.images.left()?,
                job_pair.images.right()?,
                &job_pair.calibration,
                roi,
                &params,
                &classifier,
                cancel,
            )
            .map_err(vision)?;
            let right_view = if return_right_view {
                Some(convert::image(
                    &result.rectified_right,
                    rovis_vision::encoding::ImageFormat::Jpeg { quality: 85 },
                )?)
            } else {
                None
            };
            let response = convert::reconstruction(&result, roi, right_view, &job_pair.frames);
            let seen = match (&job_pair.frames.base_t_camera, feeds_scene) {
                (Ok(base_t_camera), true) => Some(Seen {
                    roi,
                    observations: rovis_vision::scene::observations(
                        &result,
                        &job_pair.calibration.left,
                        base_t_camera,
                    ),
                }),
                _ => None,
            };
            Ok::<_, ServiceError>((response, seen))
        })
        .await??;
    let (mut response, seen) = response;
    if let Some(frame) = pair.images.frame() {
        response.frame_sequence = frame.sequence;
        response.capture_time = Some(convert::timestamp(frame.captured_at));
        response.head_pose = frame.metadata.pan_tilt.map(convert::pan_tilt);
        if let (Some(seen), Ok(base_t_camera)) = (seen, &pair.frames.base_t_camera) {
            let view = rovis_vision::scene::View {
                camera_id: camera_id(request).to_owned(),
                base_t_camera: base_t_camera.transform,
                intrinsics: pair.calibration.left.clone(),
                searched: seen.roi,
                time_ms: convert::unix_ms(frame.captured_at),
            };
            let (indices, observations): (Vec<usize>, Vec<_>) =
                seen.observations.into_iter().unzip();
            // The answer stands without the scene: a store that cannot take the change (a
            // full disk) leaves the scene as it was and is logged, not the caller's failure.
            match state.scene.observe(view, observations).await {
                Ok(ids) => {
                    for (index, id) in indices.into_iter().zip(ids) {
                        response.objects[index].scene_object_id = id;
                    }
                }
                Err(error) => tracing::warn!(%error, "the scene was not updated"),
            }
        }
    }
    Ok(response)
}

/// What a camera's reconstruction saw, for the scene: the ROI searched and the observations.
struct Seen {
    roi: opencv::core::Rect,
    observations: Vec<(usize, rovis_vision::scene::Observation)>,
}

fn camera_id(request: &pb::ReconstructRequest) -> &str {
    match &request.source {
        Some(pb::reconstruct_request::Source::CameraId(id)) => id,
        _ => "uploaded",
    }
}
