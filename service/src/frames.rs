//! Frames for clients: pick the eyes, wait for the frame, encode it on the CPU pool. Shared by
//! the gRPC and HTTP handlers so both answer the same way.

use std::sync::Arc;
use std::time::Duration;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::{self, ImageFormat};

use crate::camera::{CameraHandle, Eye, Frame};
use crate::convert::{self, EyeSelection};
use crate::error::ServiceError;
use crate::state::AppState;

/// A validated request for one frame.
#[derive(Debug, Clone)]
pub struct FrameRequest {
    pub camera_id: String,
    pub eyes: EyeSelection,
    pub format: ImageFormat,
    pub after_sequence: u64,
}

/// The eyes to send, checked against what the camera has.
pub fn eyes_for(camera: &CameraHandle, selection: EyeSelection) -> Result<Vec<Eye>, ServiceError> {
    let available = camera.description().eyes;
    match selection {
        EyeSelection::All if available >= 2 => Ok(vec![Eye::Left, Eye::Right]),
        EyeSelection::All => Ok(vec![Eye::Left]),
        EyeSelection::One(Eye::Right) if available < 2 => Err(ServiceError::invalid(
            "eye",
            format!(
                "camera '{}' is a mono camera; it has only EYE_LEFT",
                camera.id()
            ),
        )),
        EyeSelection::One(eye) => Ok(vec![eye]),
    }
}

/// The newest frame after `request.after_sequence`, encoded.
pub async fn encoded_frame(
    state: &AppState,
    request: &FrameRequest,
    wait: Duration,
) -> Result<pb::Frame, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    let eyes = eyes_for(camera, request.eyes)?;
    let frame = camera.frame_after(request.after_sequence, wait).await?;
    encode(state, camera.id(), frame, eyes, request.format).await
}

/// Encodes the chosen eyes of a frame on the CPU pool.
pub async fn encode(
    state: &AppState,
    camera_id: &str,
    frame: Arc<Frame>,
    eyes: Vec<Eye>,
    format: ImageFormat,
) -> Result<pb::Frame, ServiceError> {
    let job_frame = frame.clone();
    let images = state
        .cpu
        .run(move || {
            eyes.iter()
                .map(|eye| {
                    let mat = job_frame.eye(*eye).ok_or_else(|| {
                        ServiceError::Internal(format!(
                            "frame {} lacks eye {eye:?}",
                            job_frame.sequence
                        ))
                    })?;
                    let data = encoding::encode(mat, format)
                        .map_err(|error| ServiceError::from_vision(error, "encoding"))?;
                    Ok(pb::EyeImage {
                        eye: convert::eye(*eye) as i32,
                        image: Some(pb::Image {
                            encoding: convert::image_encoding(format) as i32,
                            width: opencv::prelude::MatTraitConst::cols(mat) as u32,
                            height: opencv::prelude::MatTraitConst::rows(mat) as u32,
                            data,
                        }),
                    })
                })
                .collect::<Result<Vec<_>, ServiceError>>()
        })
        .await??;
    Ok(pb::Frame {
        camera_id: camera_id.to_owned(),
        sequence: frame.sequence,
        capture_time: Some(convert::timestamp(frame.captured_at)),
        images,
        metadata: Some(convert::capture_metadata(&frame.metadata)),
    })
}
