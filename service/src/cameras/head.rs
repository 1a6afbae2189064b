//! The CalibratePanTilt RPC: chessboard views uploaded with the head's pan and tilt at each,
//! the board found in each (a progress message per sample), then the vision crate's chain fit.
//! The camera's own calibration gives the intrinsics; the chain can become the camera's head,
//! kept in the database and read back at start, which its base frame then follows.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::pan_tilt::calibrate::{self, PanTiltSample, PanTiltSetup};
use rovis_vision::pan_tilt::chain::{Axis, PanTiltChain};
use rovis_vision::stereo::calibration::ChessboardPattern;

use crate::cameras::CameraHandle;
use crate::cameras::board_views::{self, BoardView};
use crate::cameras::describe::calibration_of;
use crate::cameras::hand_eye::DEFAULT_CORNER_SIGMA_PX;
use crate::convert;
use crate::error::ServiceError;
use crate::model::camera::HeadChain;
use crate::runtime::streams::{self, StreamReceiver, StreamSender};
use crate::state::AppState;
use crate::store::heads::{self, StoredHead};
use crate::store::numbers;

/// Most samples one request may carry: as many as the solver takes.
const MAX_SAMPLES: usize = rovis_vision::hand_eye::MAX_VIEWS;

/// Validates the request and starts the stream.
pub async fn calibrate_pan_tilt(
    state: Arc<AppState>,
    request: pb::CalibratePanTiltRequest,
) -> Result<StreamReceiver<pb::CalibratePanTiltResponse>, ServiceError> {
    if request.camera_id.is_empty() {
        return Err(ServiceError::invalid(
            "camera_id",
            "is required: the camera whose head turns",
        ));
    }
    let camera = state.cameras.get(&request.camera_id)?.clone();
    if camera.description().pan_tilt.is_none() {
        return Err(ServiceError::NoPanTilt {
            id: request.camera_id.clone(),
        });
    }
    let intrinsics = calibration_of(&camera)?.left;
    let pattern = convert::chessboard_pattern(request.pattern)?;
    let setup = PanTiltSetup {
        board_points: pattern.corner_positions(),
        corner_sigma_px: convert::stated_sigma(
            request.corner_sigma_px,
            DEFAULT_CORNER_SIGMA_PX,
            "corner_sigma_px",
            0.01..=10.0,
        )?,
        intrinsics,
    };
    let views = board_views::checked(
        request.samples,
        (setup.intrinsics.width, setup.intrinsics.height),
        MAX_SAMPLES,
        "the head's pan and tilt when it was taken",
        |index, sample| {
            let pose =
                convert::pan_tilt_at(sample.pose.as_ref(), &format!("samples[{index}].pose"))?;
            Ok((sample.name, pose, sample.image))
        },
    )?;
    let store = request.store;
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 4, move |sender| async move {
        if let Err(error) = run(&state, &camera, store, setup, pattern, views, &sender).await {
            let _ = sender.send(Err(error)).await;
        }
    }))
}

/// Finds the board in every sample (a verdict each), then fits the chain.
async fn run(
    state: &Arc<AppState>,
    camera: &CameraHandle,
    store: bool,
    setup: PanTiltSetup,
    pattern: ChessboardPattern,
    views: Vec<BoardView<PanTilt>>,
    sender: &StreamSender<pb::CalibratePanTiltResponse>,
) -> Result<(), ServiceError> {
    let fit = move |found: Vec<(PanTilt, _)>| {
        let samples: Vec<PanTiltSample> = found
            .into_iter()
            .map(|(pose, corners)| PanTiltSample {
                pose,
                corners: Some(corners),
            })
            .collect();
        calibrate::calibrate(&setup, &samples)
    };
    let found =
        board_views::find_and_fit(state, pattern, views, sender, convert::pan_tilt_sample, fit);
    let Some(result) = found.await? else {
        return Ok(());
    };
    let head = HeadChain {
        chain: result.chain,
        covariance: result.covariance,
        rms_px: result.rms_px,
    };
    if store {
        let row = StoredHead {
            camera_id: camera.id().to_owned(),
            axes: numbers::format(&axes(&head.chain)),
            covariance: numbers::format(&convert::row_major(&head.covariance)),
            rms_px: head.rms_px,
        };
        let actor = crate::runtime::gate::Caller::current().actor();
        state
            .store
            .run(move |connection| heads::put(connection, &row, &actor))
            .await
            .map_err(ServiceError::from_store)?;
        camera.set_head(head.clone());
    }
    let (pan_offset, tilt_offset) = head.chain.offsets_m();
    tracing::info!(
        camera = camera.id(),
        rms_px = result.rms_px,
        pan_offset_mm = pan_offset * 1e3,
        tilt_offset_mm = tilt_offset * 1e3,
        stored = store,
        "pan-tilt head calibrated"
    );
    let message = convert::head_result(
        &head,
        camera.description().pan_tilt,
        &result.sample_rms_px,
        store,
    );
    let _ = sender.send(Ok(convert::pan_tilt_calibrated(message))).await;
    Ok(())
}

/// The chain's twelve numbers: the pan axis's direction and point, then the tilt axis's.
fn axes(chain: &PanTiltChain) -> Vec<f64> {
    [chain.pan, chain.tilt]
        .iter()
        .flat_map(|axis| {
            axis.direction
                .iter()
                .chain(axis.point.iter())
                .copied()
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A stored head as the camera keeps it, or why it cannot be read back.
fn read_back(row: &StoredHead) -> Result<HeadChain, String> {
    let axes = numbers::parse(&row.axes, 12, "axes")?;
    let covariance = numbers::parse(&row.covariance, 64, "covariance")?;
    let axis = |at: usize| {
        Axis::new(
            nalgebra::Vector3::new(axes[at], axes[at + 1], axes[at + 2]),
            nalgebra::Vector3::new(axes[at + 3], axes[at + 4], axes[at + 5]),
        )
    };
    Ok(HeadChain {
        chain: PanTiltChain {
            pan: axis(0),
            tilt: axis(6),
        },
        covariance: nalgebra::SMatrix::<f64, 8, 8>::from_row_slice(&covariance),
        rms_px: row.rms_px,
    })
}

/// Gives the heads kept in the database back to their cameras (at start). One that does not
/// read back, or whose camera is gone, is skipped with a warning.
pub fn apply_stored(state: &AppState) -> Result<(), crate::store::StoreError> {
    let stored = state.store.with(|connection| heads::all(connection))?;
    for row in stored {
        let Ok(camera) = state.cameras.get(&row.camera_id) else {
            tracing::warn!(camera = %row.camera_id, "stored head of an unknown camera ignored");
            continue;
        };
        match read_back(&row) {
            Ok(head) => {
                camera.set_head(head);
                tracing::info!(camera = %row.camera_id, "stored pan-tilt head applied");
            }
            Err(error) => {
                tracing::warn!(camera = %row.camera_id, %error, "stored head unreadable, ignored");
            }
        }
    }
    Ok(())
}
