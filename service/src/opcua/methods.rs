//! The methods a PLC calls, over the same domain calls as gRPC (so the same validation and the
//! same results): OPC UA arguments in, the request message built, the response's fields out as
//! flat arrays. A refusal is an OPC UA status (the error's one mapping in `error/`), with
//! the offending argument marked, and changes nothing.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

use opcua::types::{StatusCode, Variant, VariantScalarTypeId, VariantTypeId};
use rovis_proto::rovis::v1 as pb;

use super::nodes;
use crate::error::ServiceError;
use crate::state::AppState;

/// Why a call was refused: its status and, for a bad argument, which one.
#[derive(Debug)]
pub struct Refusal {
    pub status: StatusCode,
    /// The argument's index and its own status (BadTypeMismatch, BadInvalidArgument).
    pub argument: Option<(usize, StatusCode)>,
    /// For the log: what a gRPC client would have read.
    pub message: String,
}

impl From<ServiceError> for Refusal {
    fn from(error: ServiceError) -> Self {
        Self {
            status: error.code().opcua_status(),
            argument: None,
            message: error.public_message(),
        }
    }
}

impl Refusal {
    pub(super) fn argument(index: usize, name: &str, expected: &str) -> Self {
        Self {
            status: StatusCode::BadInvalidArgument,
            argument: Some((index, StatusCode::BadTypeMismatch)),
            message: format!("argument {name} must be {expected}"),
        }
    }
}

/// The recipe Trigger inspects with, and the trigger monitors running it (one per camera
/// triggered since it was activated).
#[derive(Debug, Default)]
pub struct Recipes {
    active: Mutex<Option<Active>>,
}

#[derive(Debug)]
struct Active {
    name: String,
    version: u32,
    monitors: HashMap<String, tokio::task::JoinHandle<()>>,
}

impl Drop for Active {
    fn drop(&mut self) {
        // Dropping a monitor's receiver ends its stream.
        for monitor in self.monitors.values() {
            monitor.abort();
        }
    }
}

impl Recipes {
    /// The active recipe's name and version (empty and 0 when none).
    pub fn active(&self) -> (String, u32) {
        self.lock().as_ref().map_or((String::new(), 0), |active| {
            (active.name.clone(), active.version)
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Option<Active>> {
        self.active.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Argument `index`, or BadArgumentsMissing (async-opcua refuses only too many).
fn argument<'a>(
    arguments: &'a [Variant],
    index: usize,
    name: &str,
) -> Result<&'a Variant, Refusal> {
    arguments.get(index).ok_or_else(|| Refusal {
        status: StatusCode::BadArgumentsMissing,
        argument: None,
        message: format!("argument {name} is missing"),
    })
}

pub(super) fn string(arguments: &[Variant], index: usize, name: &str) -> Result<String, Refusal> {
    match argument(arguments, index, name)? {
        Variant::String(text) => Ok(text.as_ref().to_owned()),
        _ => Err(Refusal::argument(index, name, "a String")),
    }
}

/// An unsigned integer argument; any integer type a PLC sends is taken if it fits.
pub(super) fn uint32(arguments: &[Variant], index: usize, name: &str) -> Result<u32, Refusal> {
    let refuse = || Refusal::argument(index, name, "a UInt32");
    let value = argument(arguments, index, name)?;
    if !is_integer(value) {
        return Err(refuse());
    }
    match value.cast(VariantTypeId::Scalar(VariantScalarTypeId::UInt32)) {
        Variant::UInt32(number) => Ok(number),
        _ => Err(refuse()),
    }
}

fn is_integer(value: &Variant) -> bool {
    matches!(
        value,
        Variant::SByte(_)
            | Variant::Byte(_)
            | Variant::Int16(_)
            | Variant::UInt16(_)
            | Variant::Int32(_)
            | Variant::UInt32(_)
            | Variant::Int64(_)
            | Variant::UInt64(_)
    )
}

/// `[x, y, width, height]`: an array of four integers.
fn roi(arguments: &[Variant], index: usize) -> Result<pb::Rect, Refusal> {
    let refuse = || {
        Refusal::argument(
            index,
            "Roi",
            "an array of 4 integers ≥ 0: [x, y, width, height]",
        )
    };
    let Variant::Array(array) = argument(arguments, index, "Roi")? else {
        return Err(refuse());
    };
    let numbers: Vec<u32> = array
        .values
        .iter()
        .map(
            |value| match value.cast(VariantTypeId::Scalar(VariantScalarTypeId::UInt32)) {
                Variant::UInt32(number) if is_integer(value) => Some(number),
                _ => None,
            },
        )
        .collect::<Option<_>>()
        .ok_or_else(refuse)?;
    let [x, y, width, height] = numbers[..] else {
        return Err(refuse());
    };
    Ok(pb::Rect {
        x,
        y,
        width,
        height,
    })
}

fn camera(id: String) -> pb::CameraRef {
    pb::CameraRef {
        camera_id: id,
        eye: pb::Eye::Unspecified as i32,
    }
}

pub(super) fn strings<'a>(items: impl Iterator<Item = &'a str>) -> Variant {
    Variant::from((
        VariantScalarTypeId::String,
        items.map(Variant::from).collect::<Vec<_>>(),
    ))
}

fn doubles(items: impl Iterator<Item = f64>) -> Variant {
    Variant::from((
        VariantScalarTypeId::Double,
        items.map(Variant::from).collect::<Vec<_>>(),
    ))
}

fn int32s(items: impl Iterator<Item = i32>) -> Variant {
    Variant::from((
        VariantScalarTypeId::Int32,
        items.map(Variant::from).collect::<Vec<_>>(),
    ))
}

/// A signed integer argument; any integer type a PLC sends is taken if it fits.
pub(super) fn int32(arguments: &[Variant], index: usize, name: &str) -> Result<i32, Refusal> {
    let refuse = || Refusal::argument(index, name, "an Int32");
    let value = argument(arguments, index, name)?;
    if !is_integer(value) {
        return Err(refuse());
    }
    match value.cast(VariantTypeId::Scalar(VariantScalarTypeId::Int32)) {
        Variant::Int32(number) => Ok(number),
        _ => Err(refuse()),
    }
}

pub(super) fn booleans(items: impl Iterator<Item = bool>) -> Variant {
    Variant::from((
        VariantScalarTypeId::Boolean,
        items.map(Variant::from).collect::<Vec<_>>(),
    ))
}

/// The step arrays of a result: names, verdicts, values (NaN for none), reasons.
pub(super) fn step_arrays(steps: &[pb::InspectionStepResult]) -> [Variant; 4] {
    [
        strings(steps.iter().map(|step| step.name.as_str())),
        booleans(steps.iter().map(|step| step.passed)),
        doubles(steps.iter().map(|step| step.value.unwrap_or(f64::NAN))),
        strings(steps.iter().map(|step| step.reason.as_str())),
    ]
}

/// OPC 40100's Error output of a call that succeeded.
pub(super) const NO_ERROR: i32 = 0;

/// The node ids of the methods served.
const METHODS: [&str; 8] = [
    nodes::PREPARE_RECIPE,
    nodes::ACTIVATE_RECIPE,
    nodes::TRIGGER,
    nodes::INSPECT,
    nodes::SEGMENT_AND_RECOGNIZE,
    nodes::RECONSTRUCT,
    nodes::GET_RESULT_BY_ID,
    nodes::GET_RESULT_LIST_FILTERED,
];

/// The method's name for metrics: its browse name, or "unknown" (the label set stays bounded).
pub fn label(id: &str) -> &'static str {
    METHODS
        .into_iter()
        .find(|known| *known == id)
        .and_then(|known| known.rsplit('.').next())
        .unwrap_or("unknown")
}

/// The browse names of the methods served.
#[cfg(test)]
pub fn names() -> Vec<&'static str> {
    METHODS.into_iter().map(label).collect()
}

/// The role table's name of a call: its browse name, but an ActivateRecipe that makes
/// another version the active one is an ActivateTask, and needs what ActivateTask needs.
pub fn operation(id: &str, arguments: &[Variant]) -> &'static str {
    if id == nodes::ACTIVATE_RECIPE && uint32(arguments, 1, "Version").is_ok_and(|v| v != 0) {
        "ActivateTask"
    } else {
        label(id)
    }
}

/// Runs the method `id` (one of ours) with `arguments`: its output arguments.
pub async fn call(
    state: &Arc<AppState>,
    recipes: &Recipes,
    id: &str,
    arguments: &[Variant],
) -> Result<Vec<Variant>, Refusal> {
    match id {
        nodes::PREPARE_RECIPE => {
            let (name, version) = (
                string(arguments, 0, "Name")?,
                uint32(arguments, 1, "Version")?,
            );
            crate::inspection::prepare_task(state, &name, version).await?;
            Ok(Vec::new())
        }
        nodes::ACTIVATE_RECIPE => {
            let (name, version) = (
                string(arguments, 0, "Name")?,
                uint32(arguments, 1, "Version")?,
            );
            // A version names what the line is to run from now on: it becomes the task's
            // active one, as ActivateTask makes it; 0 selects the active one as it stands.
            if version != 0 {
                let request = pb::ActivateTaskRequest {
                    name: name.clone(),
                    version,
                    ..Default::default()
                };
                crate::inspection::activate_task(state, &request).await?;
            }
            let version = crate::inspection::prepare_task(state, &name, version).await?;
            // The old recipe's monitors stop with it; the next Trigger starts the new one's.
            *recipes.lock() = Some(Active {
                name,
                version,
                monitors: HashMap::new(),
            });
            Ok(Vec::new())
        }
        nodes::TRIGGER => {
            let (camera_id, label) = (
                string(arguments, 0, "Camera")?,
                string(arguments, 1, "Label")?,
            );
            trigger(state, recipes, camera_id, label).await
        }
        nodes::INSPECT => {
            let (task, camera_id) = (
                string(arguments, 0, "Task")?,
                string(arguments, 1, "Camera")?,
            );
            let request = pb::InspectRequest {
                task,
                source: Some(pb::FrameSource {
                    source: Some(pb::frame_source::Source::Camera(camera(camera_id))),
                }),
                ..Default::default()
            };
            let result = crate::inspection::inspect(state, &request).await?;
            let mut outputs = vec![
                result.passed.into(),
                result.result_id.into(),
                result.millis.into(),
            ];
            outputs.extend(step_arrays(&result.steps));
            Ok(outputs)
        }
        nodes::GET_RESULT_BY_ID => super::result_queries::get_result_by_id(state, arguments).await,
        nodes::GET_RESULT_LIST_FILTERED => {
            super::result_queries::get_result_list_filtered(state, arguments).await
        }
        nodes::SEGMENT_AND_RECOGNIZE => {
            let (camera_id, roi) = (string(arguments, 0, "Camera")?, roi(arguments, 1)?);
            let request = pb::SegmentAndRecognizeRequest {
                source: Some(pb::FrameSource {
                    source: Some(pb::frame_source::Source::Camera(camera(camera_id))),
                }),
                roi: Some(roi),
                ..Default::default()
            };
            let response =
                crate::segmentation::segment::segment_and_recognize(state, &request).await?;
            let objects = &response.objects;
            Ok(vec![
                strings(objects.iter().map(|object| object.class_name.as_str())),
                doubles(objects.iter().map(|object| object.confidence)),
                int32s(objects.iter().flat_map(|object| {
                    let rect = object.bbox.unwrap_or_default();
                    [rect.x, rect.y, rect.width, rect.height]
                        .map(|number| i32::try_from(number).unwrap_or(i32::MAX))
                })),
            ])
        }
        nodes::RECONSTRUCT => {
            let (camera_id, roi) = (string(arguments, 0, "Camera")?, roi(arguments, 1)?);
            let request = pb::ReconstructRequest {
                source: Some(pb::reconstruct_request::Source::CameraId(camera_id)),
                roi: Some(roi),
                ..Default::default()
            };
            let response = crate::stereo::reconstruct::reconstruct(state, &request).await?;
            let objects = &response.objects;
            Ok(vec![
                strings(objects.iter().map(|object| object.class_name.as_str())),
                doubles(objects.iter().flat_map(|object| {
                    let p = object.position_m.unwrap_or_default();
                    [p.x, p.y, p.z]
                })),
                doubles(objects.iter().map(|object| object.height_m)),
                doubles(objects.iter().map(|object| object.width_m)),
                doubles(objects.iter().map(|object| object.depth_sigma_m)),
                doubles(objects.iter().flat_map(|object| object.covariance.clone())),
                Variant::from(response.camera_frame.as_str()),
                // Empty when the base frame is not known (BaseFrameUnavailable says why).
                doubles(
                    objects
                        .iter()
                        .filter(|_| response.base_t_camera.is_some())
                        .flat_map(|object| {
                            let p = object.base_position_m.unwrap_or_default();
                            [p.x, p.y, p.z]
                        }),
                ),
                doubles(
                    objects
                        .iter()
                        .flat_map(|object| object.base_covariance.clone()),
                ),
                Variant::from(response.base_frame_unavailable.as_str()),
            ])
        }
        _ => Err(Refusal {
            status: StatusCode::BadMethodInvalid,
            argument: None,
            message: format!("no method {id}"),
        }),
    }
}

/// Trigger: the active recipe's monitor on the camera takes it (started on the camera's first
/// trigger, subscribed before the trigger fires, so none is missed), through the same trigger
/// path as gRPC's, whose queue and loud end on falling behind hold.
async fn trigger(
    state: &Arc<AppState>,
    recipes: &Recipes,
    camera_id: String,
    label: String,
) -> Result<Vec<Variant>, Refusal> {
    // Checked before anything starts, so a bad label changes nothing.
    state.cameras.get(&camera_id)?;
    crate::inspection::check_label(&label)?;
    let Some((name, version, running)) = recipes.lock().as_mut().map(|active| {
        let running = active
            .monitors
            .get(&camera_id)
            .is_some_and(|monitor| !monitor.is_finished());
        (active.name.clone(), active.version, running)
    }) else {
        return Err(Refusal {
            status: StatusCode::BadInvalidState,
            argument: None,
            message: "no recipe is active: call ActivateRecipe(name, version) first".into(),
        });
    };
    if !running {
        let request = pb::MonitorInspectionsRequest {
            task: name.clone(),
            version,
            camera: Some(camera(camera_id.clone())),
            on_trigger: true,
            ..Default::default()
        };
        let mut results = crate::inspection::monitor(state.clone(), &request).await?;
        let camera_name = camera_id.clone();
        // The results reach ResultManagement through the result feed; here only the end.
        let monitor = tokio::spawn(async move {
            while let Some(result) = results.recv().await {
                if let Err(error) = result {
                    tracing::warn!(camera = %camera_name, %error, "OPC UA trigger monitor ended; the next Trigger starts it again");
                    return;
                }
            }
        });
        let mut active = recipes.lock();
        match active.as_mut() {
            // Still the recipe the monitor runs (ActivateRecipe may have come in between).
            Some(active) if active.name == name && active.version == version => {
                if let Some(old) = active.monitors.insert(camera_id.clone(), monitor) {
                    old.abort();
                }
            }
            _ => {
                monitor.abort();
                return Err(Refusal {
                    status: StatusCode::BadInvalidState,
                    argument: None,
                    message: "the active recipe changed during the trigger; trigger again".into(),
                });
            }
        }
    }
    let response =
        crate::inspection::trigger(state, &pb::TriggerRequest { camera_id, label }).await?;
    Ok(vec![response.trigger_id.into(), response.monitors.into()])
}
