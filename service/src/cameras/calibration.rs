//! The Calibrate RPC: chessboard pairs (uploaded, or captured from a stereo camera) through the
//! vision crate's stereo calibration, with a progress message per pair; the result can become
//! a camera's calibration, kept in the database and applied again at start.

use std::sync::Arc;
use std::time::Duration;

use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::stereo::calibration::{
    ChessboardPattern, MIN_PAIRS, PairCorners, calibrate_stereo, examine_pair,
};
use rovis_vision::stereo::calibration_files;

use crate::cameras::sources::{PixelBudget, StereoImages, claimed_size, decode_pair};
use crate::cameras::{CameraHandle, Eye};
use crate::config::DriverConfig;
use crate::convert;
use crate::error::ServiceError;
use crate::runtime::streams::{self, StreamReceiver, StreamSender};
use crate::state::AppState;
use crate::store::calibrations::{self, StoredCalibration};

/// Most pairs one request may carry or capture.
const MAX_PAIRS: usize = 200;
/// Pause between captured pairs when the request leaves it at 0: time to move the board.
const DEFAULT_CAPTURE_INTERVAL_MS: u32 = 500;

/// Where the pairs come from, once validated.
enum Pairs {
    /// Still encoded, named.
    Uploaded(Vec<(String, pb::StereoImagePair)>),
    Captured {
        camera: CameraHandle,
        count: usize,
        interval: Duration,
    },
}

/// The camera a result is stored for: it must exist and not be synthetic.
fn target_camera(state: &AppState, camera_id: &str) -> Result<Option<CameraHandle>, ServiceError> {
    if camera_id.is_empty() {
        return Ok(None);
    }
    let camera = state.cameras.get(camera_id)?.clone();
    let synthetic = state.config.cameras.iter().any(|config| {
        config.id == camera_id && matches!(config.driver(), Some(DriverConfig::Synthetic(_)))
    });
    if synthetic {
        return Err(ServiceError::ExactCalibration {
            id: camera_id.to_owned(),
        });
    }
    Ok(Some(camera))
}

/// Checks uploaded pairs from their headers alone (both views present, one size for all, the
/// request's pixel budget) and names them; nothing is decoded yet.
fn uploaded(
    pairs: Vec<pb::StereoImagePair>,
) -> Result<Vec<(String, pb::StereoImagePair)>, ServiceError> {
    let mut size: Option<(u32, u32)> = None;
    let mut budget = PixelBudget::default();
    for (index, pair) in pairs.iter().enumerate() {
        let mut pixels = 0u64;
        for (eye, image) in [("left", &pair.left), ("right", &pair.right)] {
            let field = format!("pairs[{index}].{eye}");
            let image = image
                .as_ref()
                .ok_or_else(|| ServiceError::invalid(&field, "is required"))?;
            let claimed = claimed_size(image, &field)?;
            match size {
                Some(first) if first != claimed => {
                    return Err(ServiceError::invalid(
                        field,
                        format!(
                            "is {}x{} but the first pair is {}x{}; all pairs come from one camera",
                            claimed.0, claimed.1, first.0, first.1
                        ),
                    ));
                }
                _ => size = Some(claimed),
            }
            pixels += u64::from(claimed.0) * u64::from(claimed.1);
        }
        budget.spend(pixels, "pairs", index)?;
    }
    Ok(pairs
        .into_iter()
        .enumerate()
        .map(|(index, pair)| {
            let name = if pair.name.is_empty() {
                format!("{:02}", index + 1)
            } else {
                pair.name.clone()
            };
            (name, pair)
        })
        .collect())
}

/// Validates the request and starts the stream.
pub async fn calibrate(
    state: Arc<AppState>,
    request: pb::CalibrateRequest,
) -> Result<StreamReceiver<pb::CalibrateResponse>, ServiceError> {
    let pattern = convert::chessboard_pattern(request.pattern)?;
    let target = target_camera(&state, &request.camera_id)?;
    let pairs = match (request.pairs.is_empty(), request.capture_pairs) {
        (false, 0) => {
            if request.pairs.len() > MAX_PAIRS {
                return Err(ServiceError::invalid(
                    "pairs",
                    format!("{} pairs is more than {MAX_PAIRS}", request.pairs.len()),
                ));
            }
            Pairs::Uploaded(uploaded(request.pairs)?)
        }
        (true, count) if count > 0 => {
            let camera = target.clone().ok_or_else(|| {
                ServiceError::invalid("camera_id", "is required to capture pairs from a camera")
            })?;
            if camera.description().eyes < 2 {
                return Err(ServiceError::invalid(
                    "camera_id",
                    format!(
                        "camera '{}' is a mono camera; stereo calibration needs two eyes",
                        camera.id()
                    ),
                ));
            }
            if count as usize > MAX_PAIRS {
                return Err(ServiceError::invalid(
                    "capture_pairs",
                    format!("{count} is more than {MAX_PAIRS}"),
                ));
            }
            let interval_ms = match request.capture_interval_ms {
                0 => DEFAULT_CAPTURE_INTERVAL_MS,
                ms if ms <= 60_000 => ms,
                ms => {
                    return Err(ServiceError::invalid(
                        "capture_interval_ms",
                        format!("{ms} is more than a minute"),
                    ));
                }
            };
            Pairs::Captured {
                camera,
                count: count as usize,
                interval: Duration::from_millis(u64::from(interval_ms)),
            }
        }
        (false, _) => {
            return Err(ServiceError::invalid(
                "capture_pairs",
                "give uploaded pairs or capture_pairs, not both",
            ));
        }
        (true, _) => {
            return Err(ServiceError::invalid(
                "pairs",
                "is empty: upload chessboard pairs, or set capture_pairs and camera_id",
            ));
        }
    };
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 4, move |sender| async move {
        if let Err(error) = run(&state, pattern, pairs, target, &sender).await {
            let _ = sender.send(Err(error)).await;
        }
    }))
}

type Sender = StreamSender<pb::CalibrateResponse>;

/// The pairs one at a time: the next upload, or the camera's next frame after a pause.
enum PairFeed {
    Uploaded(std::iter::Enumerate<std::vec::IntoIter<(String, pb::StereoImagePair)>>),
    Captured {
        camera: CameraHandle,
        interval: Duration,
        last_sequence: u64,
    },
}

impl PairFeed {
    fn new(pairs: Pairs) -> Self {
        match pairs {
            Pairs::Uploaded(pairs) => PairFeed::Uploaded(pairs.into_iter().enumerate()),
            Pairs::Captured {
                camera, interval, ..
            } => PairFeed::Captured {
                camera,
                interval,
                last_sequence: 0,
            },
        }
    }

    async fn next(
        &mut self,
        state: &AppState,
        index: usize,
    ) -> Result<Option<(String, StereoImages)>, ServiceError> {
        match self {
            PairFeed::Uploaded(pairs) => {
                let Some((index, (name, pair))) = pairs.next() else {
                    return Ok(None);
                };
                // Decoded only now, on the CPU pool; the previous pair is gone by then.
                let images = state
                    .cpu
                    .run(move || {
                        decode_pair(
                            pair.left.as_ref(),
                            pair.right.as_ref(),
                            &format!("pairs[{index}]"),
                        )
                    })
                    .await??;
                Ok(Some((name, images)))
            }
            PairFeed::Captured {
                camera,
                interval,
                last_sequence,
            } => {
                if index > 0 {
                    tokio::time::sleep(*interval).await;
                }
                let frame = camera
                    .frame_after(*last_sequence, state.frame_wait(), Eye::Right)
                    .await?;
                *last_sequence = frame.sequence;
                Ok(Some((
                    format!("frame {}", frame.sequence),
                    StereoImages::Frame(frame),
                )))
            }
        }
    }
}

/// Examines every pair (sending a verdict each), calibrates, stores.
async fn run(
    state: &Arc<AppState>,
    pattern: ChessboardPattern,
    pairs: Pairs,
    target: Option<CameraHandle>,
    sender: &Sender,
) -> Result<(), ServiceError> {
    let total = match &pairs {
        Pairs::Uploaded(pairs) => pairs.len(),
        Pairs::Captured { count, .. } => *count,
    };
    let mut accepted: Vec<(String, PairCorners)> = Vec::new();
    let mut size = (0u32, 0u32);
    let mut feed = PairFeed::new(pairs);
    for index in 0..total {
        let Some((name, images)) = feed.next(state, index).await? else {
            break;
        };
        let left = images.left()?;
        size = (left.cols() as u32, left.rows() as u32);
        let verdict = state
            .cpu
            .run(move || {
                examine_pair(images.left()?, images.right()?, &pattern)
                    .map_err(|error| ServiceError::from_vision(error, "pattern"))
            })
            .await??;
        let refused = match verdict {
            Ok(corners) => {
                accepted.push((name.clone(), corners));
                None
            }
            Err(reason) => Some(reason),
        };
        let message = convert::calibration_pair(index, total, name, refused);
        if sender.send(Ok(message)).await.is_err() {
            return Ok(());
        }
    }
    if accepted.len() < MIN_PAIRS {
        return Err(ServiceError::TooFewPairs {
            usable: accepted.len(),
            total,
        });
    }
    let source = match &target {
        Some(camera) => format!(
            "Calibrate RPC for '{}', {} pairs",
            camera.id(),
            accepted.len()
        ),
        None => format!("Calibrate RPC, {} pairs", accepted.len()),
    };
    let names: Vec<String> = accepted.iter().map(|(name, _)| name.clone()).collect();
    let corners: Vec<PairCorners> = accepted.into_iter().map(|(_, corners)| corners).collect();
    let result = state
        .cpu
        .run(move || {
            calibrate_stereo(&corners, size.0, size.1, &pattern, &source)
                .map_err(|error| ServiceError::from_vision_params(error, "pairs"))
        })
        .await??;
    let (intrinsics_yml, extrinsics_yml) =
        calibration_files::to_opencv_yaml(&result.calibration)
            .map_err(|error| ServiceError::Internal(format!("writing the calibration: {error}")))?;
    let extrinsics_yml = extrinsics_yml.unwrap_or_default();
    let stored = match &target {
        Some(camera) => {
            let row = StoredCalibration {
                camera_id: camera.id().to_owned(),
                intrinsics_yml: intrinsics_yml.clone(),
                extrinsics_yml: extrinsics_yml.clone(),
                rms_px: result.rms_px,
            };
            let actor = crate::runtime::gate::Caller::current().actor();
            state
                .store
                .run(move |connection| calibrations::put(connection, &row, &actor))
                .await
                .map_err(ServiceError::from_store)?;
            camera.set_calibration(result.calibration.clone());
            tracing::info!(
                camera = camera.id(),
                rms_px = result.rms_px,
                "camera calibrated"
            );
            true
        }
        None => false,
    };
    let message =
        convert::calibration_result(&result, &names, (intrinsics_yml, extrinsics_yml), stored);
    let _ = sender.send(Ok(message)).await;
    Ok(())
}

/// Applies the calibrations kept in the database to their cameras (at start). A stored
/// calibration that no longer parses, or whose camera is gone or synthetic, is skipped with a
/// warning: the camera keeps its configured one.
pub fn apply_stored(state: &AppState) -> Result<(), crate::store::StoreError> {
    let stored = state
        .store
        .with(|connection| calibrations::all(connection))?;
    for row in stored {
        let camera = match target_camera(state, &row.camera_id) {
            Ok(Some(camera)) => camera,
            _ => {
                tracing::warn!(camera = %row.camera_id, "stored calibration for an unknown or synthetic camera ignored");
                continue;
            }
        };
        let mut texts = vec![row.intrinsics_yml.as_str()];
        if !row.extrinsics_yml.is_empty() {
            texts.push(row.extrinsics_yml.as_str());
        }
        match calibration_files::from_opencv_yaml(
            &texts,
            None,
            &format!("Calibrate RPC (stored), RMS {:.3} px", row.rms_px),
        ) {
            Ok(mut calibration) => {
                calibration.rms_reprojection_error_px = row.rms_px;
                camera.set_calibration(calibration);
                tracing::info!(camera = %row.camera_id, "stored calibration applied");
            }
            Err(error) => {
                tracing::warn!(camera = %row.camera_id, %error, "stored calibration unreadable, ignored");
            }
        }
    }
    Ok(())
}
