//! The CalibrateHandEye RPC: chessboard views uploaded with the robot's pose at each, the board
//! found in each (a progress message per sample), then the vision crate's hand-eye solver. The
//! camera's own calibration gives the intrinsics; the result can become the camera's mount,
//! kept in the database as a ROS static transform and read back at start.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::hand_eye::{self, HandEyeSample, HandEyeSetup};
use rovis_vision::stereo::calibration::ChessboardPattern;

use crate::cameras::CameraHandle;
use crate::cameras::describe::calibration_of;
use crate::cameras::sources::{PixelBudget, claimed_size, decode_image};
use crate::convert;
use crate::error::ServiceError;
use crate::model::camera::CameraMount;
use crate::runtime::streams::{self, StreamReceiver, StreamSender};
use crate::state::AppState;
use crate::store::mounts::{self, StoredMount};

/// Most samples one request may carry: as many as the solver takes.
const MAX_SAMPLES: usize = hand_eye::MAX_VIEWS;
/// Defaults of the stated accuracies: a chessboard corner refined to subpixel, a good arm.
const DEFAULT_CORNER_SIGMA_PX: f64 = 0.3;

/// A checked sample, its image still encoded.
struct Upload {
    name: String,
    base_t_flange: nalgebra::Isometry3<f64>,
    image: pb::Image,
}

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
        let target = Target { camera, store };
        if let Err(error) = run(&state, &target, setup, pattern, uploads, &sender).await {
            let _ = sender.send(Err(error)).await;
        }
    }))
}

/// Checks every sample from its pose and its image's header alone (the camera's size, the
/// request's pixel budget); nothing is decoded yet.
fn uploads(samples: Vec<pb::HandEyeSample>, size: (u32, u32)) -> Result<Vec<Upload>, ServiceError> {
    if samples.is_empty() {
        return Err(ServiceError::invalid(
            "samples",
            "is empty: upload the board's views, each with the robot's base_t_flange when it was taken",
        ));
    }
    if samples.len() > MAX_SAMPLES {
        return Err(ServiceError::invalid(
            "samples",
            format!("{} samples is more than {MAX_SAMPLES}", samples.len()),
        ));
    }
    let mut budget = PixelBudget::default();
    samples
        .into_iter()
        .enumerate()
        .map(|(index, sample)| {
            let field = format!("samples[{index}]");
            let base_t_flange =
                convert::transform(sample.base_t_flange.as_ref(), &format!("{field}.base_t_flange"))?;
            let image = sample
                .image
                .ok_or_else(|| ServiceError::invalid(format!("{field}.image"), "is required"))?;
            let claimed = claimed_size(&image, &format!("{field}.image"))?;
            if claimed != size {
                return Err(ServiceError::invalid(
                    format!("{field}.image"),
                    format!(
                        "is {}x{} but the camera's calibration is for {}x{}: the views must be the camera's own",
                        claimed.0, claimed.1, size.0, size.1
                    ),
                ));
            }
            budget.spend(u64::from(claimed.0) * u64::from(claimed.1), "samples", index)?;
            let name = if sample.name.is_empty() {
                format!("{:02}", index + 1)
            } else {
                sample.name
            };
            Ok(Upload {
                name,
                base_t_flange,
                image,
            })
        })
        .collect()
}

type Sender = StreamSender<pb::CalibrateHandEyeResponse>;

/// The camera calibrated, and whether its result is kept as the camera's mount.
struct Target {
    camera: CameraHandle,
    store: bool,
}

/// Finds the board in every sample (a verdict each), then solves.
async fn run(
    state: &Arc<AppState>,
    target: &Target,
    setup: HandEyeSetup,
    pattern: ChessboardPattern,
    uploads: Vec<Upload>,
    sender: &Sender,
) -> Result<(), ServiceError> {
    let total = uploads.len();
    let mut samples = Vec::with_capacity(total);
    for (index, upload) in uploads.into_iter().enumerate() {
        let Upload {
            name,
            base_t_flange,
            image,
        } = upload;
        // Decoded only now, on the CPU pool; only the corners are kept.
        let corners = state
            .cpu
            .run(move || {
                let decoded = decode_image(&image, &format!("samples[{index}].image"))?;
                hand_eye::board_corners(&decoded, &pattern)
                    .map_err(|error| ServiceError::from_vision(error, "pattern"))
            })
            .await??;
        let missing = corners.is_none().then(|| {
            format!(
                "no {}x{} chessboard found (the whole board must be in view, sharp and lit)",
                pattern.columns, pattern.rows
            )
        });
        let message = convert::hand_eye_sample(index, total, name, missing.clone());
        if sender.send(Ok(message)).await.is_err() {
            return Ok(());
        }
        if let Some(reason) = missing {
            return Err(ServiceError::invalid(
                format!("samples[{index}].image"),
                reason,
            ));
        }
        samples.push(HandEyeSample {
            base_t_flange,
            corners,
        });
    }
    let result = state
        .cpu
        .run(move || {
            hand_eye::calibrate(&setup, &samples)
                .map_err(|error| ServiceError::from_vision(error, ""))
        })
        .await??;
    let camera = &target.camera;
    let mount = CameraMount::of(&result, camera.id());
    if target.store {
        let row = StoredMount {
            camera_id: camera.id().to_owned(),
            mount: mount_name(mount.mount).to_owned(),
            ros_yaml: mount.yaml(),
            covariance: convert::row_major(&mount.covariance)
                .iter()
                .map(|value| format!("{value:e}"))
                .collect::<Vec<_>>()
                .join(" "),
            rms_px: mount.rms_px,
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
    let values: Vec<f64> = row
        .covariance
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|error| format!("the covariance: {error}"))?;
    if values.len() != 36 {
        return Err(format!(
            "the covariance has {} numbers, not 36",
            values.len()
        ));
    }
    Ok(CameraMount {
        mount,
        transform: hand_eye::ros::StaticTransform::from_yaml(&row.ros_yaml)?,
        covariance: nalgebra::Matrix6::from_row_slice(&values),
        rms_px: row.rms_px,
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
