//! The string node ids of our namespace (docs/reference/opcua.md's table), the vision system's states, and
//! the fields every result object carries.

use opcua::types::DataTypeId;

/// Our namespace's URI; its index is the server's to choose (2 in practice), so clients
/// resolve it from the URI.
pub const NAMESPACE: &str = "urn:rovis:opcua";
pub const VISION_SYSTEM: &str = "VisionSystem";
pub const STATE_MACHINE: &str = "VisionSystem.VisionStateMachine";
pub const CURRENT_STATE: &str = "VisionSystem.VisionStateMachine.CurrentState";
pub const STATE_REASON: &str = "VisionSystem.VisionStateMachine.Reason";
pub const RECIPE_MANAGEMENT: &str = "VisionSystem.RecipeManagement";
pub const RECIPES: &str = "VisionSystem.RecipeManagement.Recipes";
pub const RECIPE_VERSIONS: &str = "VisionSystem.RecipeManagement.RecipeVersions";
pub const ACTIVE_RECIPE: &str = "VisionSystem.RecipeManagement.ActiveRecipe";
pub const ACTIVE_RECIPE_VERSION: &str = "VisionSystem.RecipeManagement.ActiveRecipeVersion";
pub const PREPARE_RECIPE: &str = "VisionSystem.RecipeManagement.PrepareRecipe";
pub const ACTIVATE_RECIPE: &str = "VisionSystem.RecipeManagement.ActivateRecipe";
pub const RESULT_MANAGEMENT: &str = "VisionSystem.ResultManagement";
pub const LAST_RESULT: &str = "VisionSystem.ResultManagement.LastResult";
pub const RESULTS: &str = "VisionSystem.ResultManagement.Results";
pub const GET_RESULT_BY_ID: &str = "VisionSystem.ResultManagement.GetResultById";
pub const GET_RESULT_LIST_FILTERED: &str = "VisionSystem.ResultManagement.GetResultListFiltered";
pub const TRIGGER: &str = "VisionSystem.Trigger";
pub const INSPECT: &str = "VisionSystem.Inspect";
pub const SEGMENT_AND_RECOGNIZE: &str = "VisionSystem.SegmentAndRecognize";
pub const RECONSTRUCT: &str = "VisionSystem.Reconstruct";
pub const RESULT_READY_EVENT_TYPE: &str = "ResultReadyEventType";

/// The states of OPC 40100's VisionStateMachine that rovisd takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VisionState {
    /// Starting: not every camera has delivered a frame yet.
    Preoperational,
    /// Shutting down.
    Halted,
    /// A camera is lost and reconnecting.
    Error,
    Operational,
}

impl VisionState {
    pub fn name(self) -> &'static str {
        match self {
            VisionState::Preoperational => "Preoperational",
            VisionState::Halted => "Halted",
            VisionState::Error => "Error",
            VisionState::Operational => "Operational",
        }
    }
}

/// A variable's name, type and description: of a result (LastResult, each task's result
/// object, the ResultReady event's fields) or of the state machine and recipes.
#[derive(Debug, Clone, Copy)]
pub struct ResultField {
    pub name: &'static str,
    pub(super) data_type: DataTypeId,
    pub(super) array: bool,
    pub(super) description: &'static str,
}

pub(super) const fn field(
    name: &'static str,
    data_type: DataTypeId,
    array: bool,
    description: &'static str,
) -> ResultField {
    ResultField {
        name,
        data_type,
        array,
        description,
    }
}

/// The variables of a result, in the order `results::values` gives them. The steps are
/// parallel arrays: step i is `StepNames[i]`, `StepPassed[i]`, ...
pub const RESULT_FIELDS: &[ResultField] = &[
    field(
        "Task",
        DataTypeId::String,
        false,
        "The inspection task (recipe).",
    ),
    field("Version", DataTypeId::UInt32, false, "The task's version."),
    field(
        "Passed",
        DataTypeId::Boolean,
        false,
        "The verdict: true when the part passed.",
    ),
    field(
        "ResultId",
        DataTypeId::UInt64,
        false,
        "The id the result is kept under (gRPC GetInspectionResult); 0 when not kept.",
    ),
    field(
        "ProcessingTimeMs",
        DataTypeId::Double,
        false,
        "How long the inspection took.",
    ),
    field(
        "Label",
        DataTypeId::String,
        false,
        "The trigger's label (a part serial), empty without a trigger.",
    ),
    field(
        "TriggerId",
        DataTypeId::UInt64,
        false,
        "The trigger's id, 0 without a trigger.",
    ),
    field(
        "Origin",
        DataTypeId::String,
        false,
        "What asked for the inspection: inspect, monitor or trigger.",
    ),
    field(
        "Source",
        DataTypeId::String,
        false,
        "The camera (and eye) or upload inspected.",
    ),
    field(
        "FrameSequence",
        DataTypeId::UInt64,
        false,
        "The camera frame inspected.",
    ),
    field(
        "CreationTime",
        DataTypeId::DateTime,
        false,
        "When the result was made.",
    ),
    field("StepNames", DataTypeId::String, true, "Each step's name."),
    field(
        "StepPassed",
        DataTypeId::Boolean,
        true,
        "Each step's verdict.",
    ),
    field(
        "StepValues",
        DataTypeId::Double,
        true,
        "Each step's measured value (NaN where nothing could be measured).",
    ),
    field(
        "StepReasons",
        DataTypeId::String,
        true,
        "Why each step passed or failed.",
    ),
];
