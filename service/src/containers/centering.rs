//! CenterContainer: the feedback from container detection to the pan-tilt head (the ROVIS
//! paper's Fig. 3). Each step takes a frame captured at the head's current pose, looks for the
//! container, and either ends (centred, at the head's limit, not found) or turns the head
//! (towards the container, or to the next pose of the search pattern in
//! [`rovis_vision::container::centering`]) and waits for the first frame taken at the new pose.

use std::sync::Arc;
use std::time::Instant;

use rovis_proto::rovis::v1 as pb;
use rovis_vision::container::centering::{Centering, Step, pixel_error};

use crate::cameras::{CameraHandle, Eye, HeadLease};
use crate::containers::detect::locate;
use crate::convert;
use crate::error::ServiceError;
use crate::model::container::ContainerEntry;
use crate::runtime::streams::{self, StreamReceiver, StreamSender};
use crate::state::AppState;

const DEFAULT_TOLERANCE_PX: f64 = 10.0;
const DEFAULT_MAX_STEPS: u32 = 20;
const MAX_STEPS: u32 = 100;

/// Validates the request and starts the loop; bad requests are refused before any message.
pub fn center_container(
    state: Arc<AppState>,
    request: &pb::CenterContainerRequest,
) -> Result<StreamReceiver<pb::CenterContainerStep>, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?.clone();
    let start_pose = camera.pan_tilt()?;
    let calibration = crate::cameras::describe::calibration_of(&camera)?;
    let entry = state.containers.get(&request.container)?;
    let tolerance_px = match request.tolerance_px {
        0.0 => DEFAULT_TOLERANCE_PX,
        value if value.is_finite() && value > 0.0 && value <= 1000.0 => value,
        value => {
            return Err(ServiceError::invalid(
                "tolerance_px",
                format!("{value} is not in (0, 1000] pixels"),
            ));
        }
    };
    let max_steps = match request.max_steps {
        0 => DEFAULT_MAX_STEPS,
        steps if steps <= MAX_STEPS => steps,
        steps => {
            return Err(ServiceError::invalid(
                "max_steps",
                format!("{steps} is not in 1..{MAX_STEPS}"),
            ));
        }
    };
    let limits = camera
        .description()
        .pan_tilt
        .ok_or_else(|| ServiceError::NoPanTilt {
            id: camera.id().to_owned(),
        })?;
    let intrinsics = calibration.left.clone();
    let controller = Centering::new(limits, &intrinsics, start_pose, tolerance_px);
    // The head is this run's until it ends: a SetPanTilt or a second run meanwhile is refused
    // with the holder's name instead of fighting over it.
    let head = camera.lease_head(format!("a CenterContainer of '{}'", entry.name))?;
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 4, move |sender| async move {
        let run = Run {
            state: &state,
            camera: &camera,
            head: &head,
            entry: &entry,
            intrinsics: &intrinsics,
        };
        if let Err(error) = run.steps(controller, max_steps, &sender).await {
            let _ = sender.send(Err(error)).await;
        }
    }))
}

struct Run<'a> {
    state: &'a AppState,
    camera: &'a CameraHandle,
    head: &'a HeadLease,
    entry: &'a Arc<ContainerEntry>,
    intrinsics: &'a rovis_vision::stereo::camera_model::PinholeIntrinsics,
}

impl Run<'_> {
    async fn steps(
        &self,
        mut controller: Centering,
        max_steps: u32,
        sender: &StreamSender<pb::CenterContainerStep>,
    ) -> Result<(), ServiceError> {
        let wait = self.state.frame_wait();
        // The first frame must be newer than the request, so it shows the head where it is.
        let mut after = self.camera.newest_sequence();
        for step in 1..=max_steps {
            if *self.state.shutting_down.borrow() {
                return Err(ServiceError::CameraUnavailable {
                    id: self.camera.id().to_owned(),
                    reason: "the server is shutting down".into(),
                });
            }
            let frame = self.camera.frame_after(after, wait, Eye::Left).await?;
            let pose = frame
                .metadata
                .pan_tilt
                .map_or_else(|| self.camera.pan_tilt(), Ok)?;
            let (entry, intrinsics) = (self.entry.clone(), self.intrinsics.clone());
            let job_frame = frame.clone();
            let started = Instant::now();
            let located = self
                .state
                .cpu
                .run_cancellable(move |cancel| {
                    let image = job_frame.eye(Eye::Left)?;
                    locate(&entry, image, None, Some(&intrinsics), cancel)
                })
                .await??;
            let mut message = convert::centering_step(step, pose, frame.sequence);
            let decision = match located {
                Ok(located) => {
                    let target = located
                        .posed
                        .as_ref()
                        .map(|posed| posed.box_pose.center_m)
                        .ok_or_else(|| {
                            ServiceError::Internal("a calibrated detection has no pose".into())
                        })?;
                    message.found = true;
                    if let (Some(pixel), Some(error)) = (
                        self.intrinsics.project(&target),
                        pixel_error(self.intrinsics, &target),
                    ) {
                        message.target_px = Some(convert::point2(&pixel));
                        message.error_px = Some(convert::point2(&error.into()));
                        message.error_norm_px = error.norm();
                    }
                    controller.seen(pose, &target, self.intrinsics)
                }
                Err(rejection) => {
                    message.reason = rejection.to_string();
                    controller.missed()
                }
            };
            message.processing_ms = started.elapsed().as_secs_f64() * 1e3;
            let next = match decision {
                Step::Turn(next) | Step::Search(next) if step < max_steps => Some(next),
                _ => None,
            };
            message.action = convert::centering_action(decision, step == max_steps) as i32;
            message.done = next.is_none();
            message.next = next.map(convert::pan_tilt);
            if sender.send(Ok(message)).await.is_err() {
                return Ok(());
            }
            let Some(next) = next else {
                return Ok(());
            };
            after = self.head.set_pan_tilt(next).await?.saturating_sub(1);
        }
        Ok(())
    }
}
