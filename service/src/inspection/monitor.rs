//! Online monitoring: a camera's frames inspected as they come, at a bounded rate, or once per
//! trigger (the PLC's "part in place": a Trigger call, or a camera's input line). Rate mode
//! skips frames that arrive while one is being inspected; trigger mode never skips a trigger
//! (each is a part), it queues them up to a bound and ends the stream loudly when a monitor
//! falls further behind.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, Weak};

use rovis_proto::rovis::v1 as pb;
use tokio::sync::broadcast;

use super::inspect::{RunOptions, prepare, run_inspection};
use super::tasks::check_size;
use crate::cameras::CameraHandle;
use crate::cameras::frames::FrameFeed;
use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::runtime::cpu::JobContext;
use crate::runtime::streams::{self, StreamReceiver};
use crate::state::AppState;

/// Triggers a monitor may have waiting before it is considered lost.
const TRIGGER_QUEUE: usize = 64;
/// Longest trigger label, characters.
const MAX_LABEL_CHARS: usize = 128;

/// One software trigger of a camera.
#[derive(Debug, Clone)]
pub struct TriggerEvent {
    pub id: u64,
    pub label: String,
    /// The frame the camera's software trigger exposed, for a camera that has one: the one
    /// frame inspected for this trigger, handed over itself (a later frame published before
    /// a monitor looks cannot take its place). None: the first frame captured after it.
    pub frame: Option<Arc<crate::cameras::Frame>>,
}

#[derive(Debug)]
struct Channel {
    sender: broadcast::Sender<TriggerEvent>,
    last_id: u64,
    /// The camera's line-triggered frames are sent as triggers (see [`follow_lines`]).
    follows_lines: bool,
}

/// The trigger channels, one per camera that has been triggered or monitored on trigger.
#[derive(Debug, Default)]
pub struct Triggers {
    channels: Mutex<HashMap<String, Channel>>,
}

impl Triggers {
    fn with_channel<T>(&self, camera: &str, work: impl FnOnce(&mut Channel) -> T) -> T {
        let mut channels = self
            .channels
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let channel = channels
            .entry(camera.to_owned())
            .or_insert_with(|| Channel {
                sender: broadcast::channel(TRIGGER_QUEUE).0,
                last_id: 0,
                follows_lines: false,
            });
        work(channel)
    }

    fn subscribe(&self, camera: &str) -> broadcast::Receiver<TriggerEvent> {
        self.with_channel(camera, |channel| channel.sender.subscribe())
    }

    /// Sends the next trigger; returns it and how many monitors took it.
    fn fire(
        &self,
        camera: &str,
        label: String,
        frame: Option<Arc<crate::cameras::Frame>>,
    ) -> (TriggerEvent, usize) {
        self.with_channel(camera, |channel| {
            channel.last_id += 1;
            let event = TriggerEvent {
                id: channel.last_id,
                label,
                frame,
            };
            let monitors = channel.sender.send(event.clone()).unwrap_or(0);
            (event, monitors)
        })
    }
}

/// Makes each frame `camera`'s input line triggers a trigger of its own, labelled with the
/// line's name and carrying that frame, so a hardware-triggered part reaches the trigger-mode
/// monitors as a Trigger call's does. Started by the camera's first trigger-mode monitor, it
/// runs until the service shuts down; a line frame with no monitor running is not inspected,
/// as a Trigger with none is not.
fn follow_lines(state: &Arc<AppState>, camera: &CameraHandle) {
    let first = state
        .inspection
        .triggers
        .with_channel(camera.id(), |channel| {
            !std::mem::replace(&mut channel.follows_lines, true)
        });
    if !first {
        return;
    }
    let mut frames = camera.line_triggered_frames();
    let camera_id = camera.id().to_owned();
    // Weak: the service's state is not kept alive by a camera that never triggers again.
    let weak: Weak<AppState> = Arc::downgrade(state);
    let mut shutting_down = state.shutting_down.clone();
    tokio::spawn(async move {
        loop {
            let next = tokio::select! {
                next = frames.recv() => next,
                _ = shutting_down.wait_for(|stopping| *stopping) => return,
            };
            let Some(state) = weak.upgrade() else {
                return;
            };
            match next {
                Ok(frame) => {
                    let line = (frame.metadata.device.as_ref())
                        .and_then(|device| device.trigger_line.clone())
                        .unwrap_or_default();
                    let sequence = frame.sequence;
                    let (event, monitors) =
                        state
                            .inspection
                            .triggers
                            .fire(&camera_id, line, Some(frame));
                    tracing::debug!(
                        camera = camera_id,
                        trigger = event.id,
                        monitors,
                        sequence,
                        "line trigger"
                    );
                }
                Err(broadcast::error::RecvError::Lagged(missed)) => {
                    // Each monitor's own queue is the bound that ends its stream; this one
                    // only forwards, and falling behind here means the runtime is starved.
                    tracing::error!(camera = camera_id, missed, "line triggers lost");
                }
                Err(broadcast::error::RecvError::Closed) => return,
            }
        }
    });
}

/// A trigger's label fits in a result.
pub fn check_label(label: &str) -> Result<(), ServiceError> {
    if label.chars().count() > MAX_LABEL_CHARS {
        return Err(ServiceError::invalid(
            "label",
            format!("is longer than {MAX_LABEL_CHARS} characters"),
        ));
    }
    Ok(())
}

fn task_deleted(prepared: &super::inspect::Prepared) -> ServiceError {
    ServiceError::TaskDeleted {
        name: prepared.stored.name.clone(),
    }
}

/// Trigger: checks the camera and label, fires the camera's software trigger when it has one
/// (a GenICam camera with `trigger = "software"`: the call answers once that exposure is
/// received), then wakes the camera's monitors in trigger mode, each to inspect that frame.
/// A camera triggered by an input line refuses (FAILED_PRECONDITION): its line's frames are
/// the triggers.
pub async fn trigger(
    state: &AppState,
    request: &pb::TriggerRequest,
) -> Result<pb::TriggerResponse, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    check_label(&request.label)?;
    let frame = camera.software_trigger().await?;
    let sequence = frame.as_ref().map(|frame| frame.sequence);
    let (event, monitors) =
        state
            .inspection
            .triggers
            .fire(camera.id(), request.label.clone(), frame);
    tracing::debug!(
        camera = camera.id(),
        trigger = event.id,
        monitors,
        ?sequence,
        "trigger"
    );
    Ok(convert::trigger_fired(event.id, monitors, sequence))
}

/// Tells a task's running monitors of its changes: each holds a receiver of its task's
/// sender, which carries the task's active version; activating another version sends it, and
/// deleting the task drops the sender, which every receiver sees at once.
#[derive(Debug, Default)]
pub struct TaskChanges {
    senders: Mutex<HashMap<String, tokio::sync::watch::Sender<u32>>>,
}

impl TaskChanges {
    fn senders(
        &self,
    ) -> std::sync::MutexGuard<'_, HashMap<String, tokio::sync::watch::Sender<u32>>> {
        self.senders
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// What a monitor of `task` waits on: a change when another version is activated, and
    /// `changed()` fails once the task is deleted.
    fn watch(&self, task: &str, active: u32) -> tokio::sync::watch::Receiver<u32> {
        let mut senders = self.senders();
        // Tasks whose monitors have all ended need no sender.
        senders.retain(|_, sender| sender.receiver_count() > 0);
        senders
            .entry(task.to_owned())
            .or_insert_with(|| tokio::sync::watch::channel(active).0)
            .subscribe()
    }

    /// Moves the monitors of `task` that run its active version to `version`.
    pub fn activated(&self, task: &str, version: u32) {
        if let Some(sender) = self.senders().get(task) {
            sender.send_if_modified(|active| std::mem::replace(active, version) != version);
        }
    }

    /// Ends the monitors of a deleted task.
    pub fn deleted(&self, task: &str) {
        self.senders().remove(task);
    }
}

/// Waits until `task` is deleted (never returns while it is not).
async fn deleted(gone: &mut tokio::sync::watch::Receiver<u32>) {
    while gone.changed().await.is_ok() {}
}

/// What a monitor waits for before each inspection.
enum Pace {
    Rate,
    Trigger(broadcast::Receiver<TriggerEvent>),
}

/// MonitorInspections: validates the request, then inspects the camera's frames in a task of
/// its own until the client goes, `max_results` are sent or the camera fails.
pub async fn monitor(
    state: Arc<AppState>,
    request: &pb::MonitorInspectionsRequest,
) -> Result<StreamReceiver<pb::InspectResponse>, ServiceError> {
    let camera_ref = request
        .camera
        .as_ref()
        .ok_or_else(|| ServiceError::invalid("camera", "is required: {cameraId, eye}"))?;
    let (camera, eye) = sources::camera_eye(&state, camera_ref, "camera.eye")?;
    let camera = camera.clone();
    let min_interval = crate::cameras::frames::min_interval(request.max_rate_hz)?;
    if request.on_trigger && request.max_rate_hz > 0.0 {
        return Err(ServiceError::invalid(
            "max_rate_hz",
            "must be 0 with on_trigger: triggers set the pace",
        ));
    }
    let mut prepared =
        Arc::new(prepare(&state, &request.task, request.version, &request.overrides).await?);
    let size = camera.description();
    if size.width > 0 {
        check_size(&prepared, (size.width as i32, size.height as i32), "camera")?;
    }
    // Subscribed before the stream is answered, so no trigger sent after that is missed.
    let mut pace = if request.on_trigger {
        let triggers = state.inspection.triggers.subscribe(camera.id());
        follow_lines(&state, &camera);
        Pace::Trigger(triggers)
    } else {
        Pace::Rate
    };
    let max_results = request.max_results;
    // A trigger is a part the PLC waits for: its inspection is served as the request that
    // opened the monitor was (the robot's class for a priority client), not after every
    // request as a dashboard's rate-mode frames are.
    let run_context = match pace {
        Pace::Trigger(_) => JobContext {
            class: JobContext::current().class,
            ..JobContext::STREAM
        },
        Pace::Rate => JobContext::STREAM,
    };
    let mut gone = state
        .inspection
        .changes
        .watch(&prepared.stored.name, prepared.stored.active_version);
    // A monitor of version 0 runs the active version, whichever that is at each part.
    let mut activations = (request.version == 0).then(|| gone.clone());
    let overrides = request.overrides.clone();
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 1, move |sender| async move {
        let camera_id: Arc<str> = Arc::from(camera.id());
        let mut feed = FrameFeed::new(&state, camera, eye, min_interval);
        let mut shutting_down = state.shutting_down.clone();
        let mut sent = 0u32;
        loop {
            let trigger = match &mut pace {
                Pace::Rate => None,
                Pace::Trigger(triggers) => {
                    // Err(Some(error)): the monitor ends saying why; Err(None): it just ends.
                    let next = tokio::select! {
                        next = triggers.recv() => next.map_err(|error| match error {
                            broadcast::error::RecvError::Lagged(missed) => {
                                Some(ServiceError::TriggersMissed {
                                    camera: camera_id.to_string(),
                                    missed,
                                })
                            }
                            broadcast::error::RecvError::Closed => None,
                        }),
                        () = sender.closed() => return,
                        _ = shutting_down.wait_for(|stopping| *stopping) => return,
                        () = deleted(&mut gone) => Err(Some(task_deleted(&prepared))),
                    };
                    match next {
                        Ok(event) => {
                            // The first frame captured after the trigger, not one from before
                            // (unless the trigger brings its own exposure, taken below).
                            if event.frame.is_none() {
                                feed.skip_to_now();
                            }
                            Some(event)
                        }
                        Err(Some(error)) => {
                            tracing::warn!(%error, "trigger monitor ended");
                            let _ = sender.send(Err(error)).await;
                            return;
                        }
                        Err(None) => return,
                    }
                }
            };
            // A deleted task ends the stream as a failed frame would, with its reason.
            let exposed = trigger.as_ref().and_then(|trigger| trigger.frame.clone());
            let next = match exposed {
                // Exactly the exposure the camera's software trigger made.
                Some(frame) => Some(Ok(frame)),
                None => tokio::select! {
                    next = feed.next(&sender) => next,
                    () = deleted(&mut gone) => Some(Err(task_deleted(&prepared))),
                },
            };
            let Some(next) = next else {
                return;
            };
            let origin = if trigger.is_some() {
                pb::InspectionOrigin::Trigger
            } else {
                pb::InspectionOrigin::Monitor
            };
            if let Some(activations) = activations.as_mut()
                && activations.has_changed().unwrap_or(false)
            {
                activations.mark_unchanged();
                match prepare(&state, &prepared.stored.name, 0, &overrides).await {
                    Ok(next) => {
                        tracing::info!(
                            task = %next.stored.name,
                            version = next.stored.version,
                            "monitor follows the activated version"
                        );
                        prepared = Arc::new(next);
                    }
                    Err(error) => {
                        let _ = sender.send(Err(error)).await;
                        return;
                    }
                }
            }
            let item = match next {
                Ok(frame) => {
                    let source = Arc::new(sources::SourceImage::Camera {
                        camera: camera_id.clone(),
                        frame,
                        eye,
                    });
                    let options = RunOptions {
                        origin,
                        overlay: None,
                        trigger,
                        production_upload: false,
                        replay_of: None,
                    };
                    run_context
                        .scope(run_inspection(&state, prepared.clone(), source, options))
                        .await
                }
                Err(error) => Err(error),
            };
            let failed = item.is_err();
            if sender.send(item).await.is_err() || failed {
                return;
            }
            sent += 1;
            if max_results > 0 && sent >= max_results {
                return;
            }
        }
    }))
}
