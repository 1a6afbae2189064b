//! The CalibrateHandEye RPC: chessboard views uploaded with the robot's pose at each, the board
//! found in each (a progress message per sample), then the vision crate's hand-eye solver. The
//! camera's own calibration gives the intrinsics; the result can become the camera's mount,
//! kept in the database as a ROS static transform and read back at start.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::hand_eye::{self, HandEyeSample, HandEyeSetup};
use rovis_vision::stereo::calibration::ChessboardPattern;

use crate::cameras::CameraHandle;
use crate::cameras::board_views::{self, BoardView};
use crate::cameras::describe::calibration_of;
use crate::convert;
use crate::error::ServiceError;
use crate::model::camera::CameraMount;
use crate::runtime::streams::{self, StreamReceiver, StreamSender};
use crate::state::AppState;
use crate::store::mounts::{self, StoredMount};
use crate::store::numbers;

/// Most samples one request may carry: as many as the solver takes.
const MAX_SAMPLES: usize = hand_eye::MAX_VIEWS;
/// A chessboard corner refined to subpixel in a sharp view.
pub(crate) const DEFAULT_CORNER_SIGMA_PX: f64 = 0.3;

/// Validates the request and starts the stream.
pub async fn calibrate_hand_eye(
    state: Arc<AppState>,
    request: pb::CalibrateHandEyeRequest,
) -> Result<StreamReceiver<pb::CalibrateHandEyeResponse>, ServiceError> {
    if request.camera_id.is_empty() {
        return Err(ServiceError::invalid(
            "camera_id",
            "is required: the camera whose calibration gives the intrinsics",
        ));
    }
    let camera = state.cameras.get(&request.camera_id)?.clone();
    let intrinsics = calibration_of(&camera)?.left;
    let store = request.store;
    let mount = convert::hand_eye_mount(request.mount)?;
    let on_head = camera.description().pan_tilt.is_some();
    let head_pose = match (mount, on_head, request.head_pose.as_ref()) {
        (hand_eye::Mount::EyeToHand, true, pose) => Some(
            convert::pan_tilt_at(pose, "head_pose").map_err(|error| match pose {
                None => ServiceError::invalid(
                    "head_pose",
                    format!(
                        "is required: camera '{}' is on a pan-tilt head, so its base_T_camera holds only at the head's pose while the views were taken; give that pose",
                        request.camera_id
                    ),
                ),
                Some(_) => error,
            })?,
        ),
        (_, _, None) => None,
        (_, _, Some(_)) => {
            return Err(ServiceError::invalid(
                "head_pose",
                "is only for a camera on a pan-tilt head standing beside the robot (eye to hand); leave it out",
            ));
        }
    };
    let pattern = convert::chessboard_pattern(request.pattern)?;
    let (robot_sigma_m, robot_sigma_rad) =
        convert::robot_accuracy(request.robot_sigma_mm, request.robot_sigma_deg, "robot_")?;
    let setup = HandEyeSetup {
        mount,
        board_points: pattern.corner_positions(),
        corner_sigma_px: convert::stated_sigma(
            request.corner_sigma_px,
            DEFAULT_CORNER_SIGMA_PX,
            "corner_sigma_px",
            0.01..=10.0,
        )?,
        robot_sigma_m,
        robot_sigma_rad,
        intrinsics,
    };
    let uploads = uploads(
        request.samples,
        (setup.intrinsics.width, setup.intrinsics.height),
    )?;
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 4, move |sender| async move {
        let target = Target {
            camera,
            store,
            head_pose,
        };
        if let Err(error) = run(&state, &target, setup, pattern, uploads, &sender).await {
            let _ = sender.send(Err(error)).await;
        }
    }))
}

/// Checks every sample from its pose and its image's header alone; nothing is decoded yet.
fn uploads(
    samples: Vec<pb::HandEyeSample>,
    size: (u32, u32),
) -> Result<Vec<BoardView<nalgebra::Isometry3<f64>>>, ServiceError> {
    board_views::checked(
        samples,
        size,
        MAX_SAMPLES,
        "the robot's base_t_flange when it was taken",
        |index, sample| {
            let base_t_flange = convert::transform(
                sample.base_t_flange.as_ref(),
                &format!("samples[{index}].base_t_flange"),
            )?;
            Ok((sample.name, base_t_flange, sample.image))
        },
    )
}

type Sender = StreamSender<pb::CalibrateHandEyeResponse>;

/// The camera calibrated, and whether its result is kept as the camera's mount.
struct Target {
    camera: CameraHandle,
    store: bool,
    head_pose: Option<rovis_vision::pan_tilt::PanTilt>,
}

/// Finds the board in every sample (a verdict each), then solves.
async fn run(
    state: &Arc<AppState>,
    target: &Target,
    setup: HandEyeSetup,
    pattern: ChessboardPattern,
    uploads: Vec<BoardView<nalgebra::Isometry3<f64>>>,
    sender: &Sender,
) -> Result<(), ServiceError> {
    let fit = move |found: Vec<(nalgebra::Isometry3<f64>, _)>| {
        let samples: Vec<HandEyeSample> = found
            .into_iter()
            .map(|(base_t_flange, corners)| HandEyeSample {
                base_t_flange,
                corners: Some(corners),
            })
            .collect();
        hand_eye::calibrate(&setup, &samples)
    };
    let found = board_views::find_and_fit(
        state,
        pattern,
        uploads,
        sender,
        convert::hand_eye_sample,
        fit,
    );
    let Some(result) = found.await? else {
        return Ok(());
    };
    let camera = &target.camera;
    let mount = CameraMount::of(&result, camera.id(), target.head_pose);
    if target.store {
        let row = StoredMount {
            camera_id: camera.id().to_owned(),
            mount: mount_name(mount.mount).to_owned(),
            ros_yaml: mount.yaml(),
            covariance: numbers::format(&convert::row_major(&mount.covariance)),
            rms_px: mount.rms_px,
            head_pose: mount.head_pose.map(|pose| (pose.pan_deg, pose.tilt_deg)),
        };
        let actor = crate::runtime::gate::Caller::current().actor();
        state
            .store
            .run(move |connection| mounts::put(connection, &row, &actor))
            .await
            .map_err(ServiceError::from_store)?;
        camera.set_mount(mount.clone());
    }
    tracing::info!(
        camera = camera.id(),
        rms_px = result.rms_px,
        stored = target.store,
        "hand-eye calibrated"
    );
    let message = convert::hand_eye_result(&result, &mount, target.store);
    let _ = sender.send(Ok(message)).await;
    Ok(())
}

fn mount_name(mount: hand_eye::Mount) -> &'static str {
    match mount {
        hand_eye::Mount::EyeInHand => "eye_in_hand",
        hand_eye::Mount::EyeToHand => "eye_to_hand",
    }
}

/// A stored mount as the camera keeps it, or why it cannot be read back.
fn read_back(row: &StoredMount) -> Result<CameraMount, String> {
    let mount = match row.mount.as_str() {
        "eye_in_hand" => hand_eye::Mount::EyeInHand,
        "eye_to_hand" => hand_eye::Mount::EyeToHand,
        other => return Err(format!("unknown mount '{other}'")),
    };
    let values = numbers::parse(&row.covariance, 36, "covariance")?;
    Ok(CameraMount {
        mount,
        transform: hand_eye::ros::StaticTransform::from_yaml(&row.ros_yaml)?,
        covariance: nalgebra::Matrix6::from_row_slice(&values),
        rms_px: row.rms_px,
        head_pose: row
            .head_pose
            .map(|(pan_deg, tilt_deg)| rovis_vision::pan_tilt::PanTilt { pan_deg, tilt_deg }),
    })
}

/// Gives the mounts kept in the database back to their cameras (at start). One that does not
/// read back, or whose camera is gone, is skipped with a warning.
pub fn apply_stored(state: &AppState) -> Result<(), crate::store::StoreError> {
    let stored = state.store.with(|connection| mounts::all(connection))?;
    for row in stored {
        let Ok(camera) = state.cameras.get(&row.camera_id) else {
            tracing::warn!(camera = %row.camera_id, "stored mount of an unknown camera ignored");
            continue;
        };
        match read_back(&row) {
            Ok(mount) => {
                camera.set_mount(mount);
                tracing::info!(camera = %row.camera_id, "stored mount applied");
            }
            Err(error) => {
                tracing::warn!(camera = %row.camera_id, %error, "stored mount unreadable, ignored");
            }
        }
    }
    Ok(())
}
