//! The address space, in the shape of OPC 40100 (Machine Vision, part 1) as far as it fits: a
//! `VisionSystem` object with its state machine, `RecipeManagement` (the inspection tasks),
//! `ResultManagement` (the last result, overall and per task) and the methods a PLC calls.
//!
//! Every node of ours has a string id in [`NAMESPACE`], so that a PLC program can name it
//! without browsing (`nsu=urn:rovis:opcua;s=VisionSystem.Inspect`); docs/reference/opcua.md's table lists
//! them. Results are flat arrays of primitives rather than structures: every PLC reads those,
//! while custom structures need a type dictionary that many PLC clients cannot decode.

use opcua::nodes::{
    EventNotifier, MethodBuilder, ObjectBuilder, ObjectTypeBuilder, VariableBuilder,
};
use opcua::server::address_space::AddressSpace;
use opcua::types::{
    Argument, DataTypeId, LocalizedText, NodeId, ObjectId, ObjectTypeId, QualifiedName,
    VariableTypeId, Variant, VariantScalarTypeId,
};

mod ids;

mod result_methods;

use ids::field;
pub use ids::*;

/// A node id of ours.
pub fn node(namespace: u16, id: &str) -> NodeId {
    NodeId::new(namespace, id.to_owned())
}

/// A browse name in our namespace (event fields are selected by it).
fn qualified(namespace: u16, name: &str) -> QualifiedName {
    QualifiedName::new(namespace, name)
}

/// The id of a variable of a result object: `{object}.{field}`.
pub fn result_variable(namespace: u16, object: &str, field: &str) -> NodeId {
    node(namespace, &format!("{object}.{field}"))
}

/// The id of a task's result object.
pub fn task_results(task: &str) -> String {
    format!("{RESULTS}.{task}")
}

fn argument(name: &str, data_type: DataTypeId, array: bool, description: &str) -> Argument {
    Argument {
        name: name.into(),
        data_type: data_type.into(),
        value_rank: if array { 1 } else { -1 },
        array_dimensions: None,
        description: LocalizedText::new("en", description),
    }
}

fn variable(
    address_space: &mut AddressSpace,
    namespace: u16,
    parent: &NodeId,
    id: &str,
    field: ResultField,
    value: Variant,
) {
    let name = field.name;
    let mut builder = VariableBuilder::new(&node(namespace, id), qualified(namespace, name), name)
        .description(LocalizedText::new("en", field.description))
        .data_type(field.data_type)
        .value(value)
        .component_of(parent.clone())
        .has_type_definition(VariableTypeId::BaseDataVariableType);
    if field.array {
        builder = builder.value_rank(1);
    }
    builder.insert(address_space);
}

fn empty_array(scalar: VariantScalarTypeId) -> Variant {
    Variant::from((scalar, Vec::<Variant>::new()))
}

fn empty_value(field: &ResultField) -> Variant {
    if field.array {
        empty_array(match field.data_type {
            DataTypeId::Boolean => VariantScalarTypeId::Boolean,
            DataTypeId::Double => VariantScalarTypeId::Double,
            _ => VariantScalarTypeId::String,
        })
    } else {
        Variant::Empty
    }
}

/// Adds an object of `kind` (BaseObjectType, FolderType) as a component of `parent`.
fn object(
    address_space: &mut AddressSpace,
    namespace: u16,
    parent: &NodeId,
    (id, name): (&str, &str),
    kind: ObjectTypeId,
    description: &str,
) -> NodeId {
    let object = node(namespace, id);
    ObjectBuilder::new(&object, qualified(namespace, name), name)
        .description(LocalizedText::new("en", description))
        .component_of(parent.clone())
        .has_type_definition(kind)
        .insert(address_space);
    object
}

/// Adds an object holding one result's variables (empty until a result comes).
pub fn add_result_object(
    address_space: &mut AddressSpace,
    namespace: u16,
    id: &str,
    name: &str,
    parent: &NodeId,
    description: &str,
) {
    let object = object(
        address_space,
        namespace,
        parent,
        (id, name),
        ObjectTypeId::BaseObjectType,
        description,
    );
    for field in RESULT_FIELDS {
        variable(
            address_space,
            namespace,
            &object,
            &format!("{id}.{}", field.name),
            *field,
            empty_value(field),
        );
    }
}

/// A method of ours with its arguments.
/// A result's steps as the methods answer them: parallel arrays.
fn step_arguments() -> [Argument; 4] {
    use DataTypeId::{Boolean, Double, String};
    [
        argument("StepNames", String, true, "Each step's name"),
        argument("StepPassed", Boolean, true, "Each step's verdict"),
        argument("StepValues", Double, true, "Each step's value (NaN: none)"),
        argument(
            "StepReasons",
            String,
            true,
            "Why each step passed or failed",
        ),
    ]
}

struct Method<'a> {
    id: &'a str,
    name: &'a str,
    description: &'a str,
    inputs: &'a [Argument],
    outputs: &'a [Argument],
}

fn add_method(address_space: &mut AddressSpace, namespace: u16, parent: &NodeId, method: Method) {
    let id = node(namespace, method.id);
    MethodBuilder::new(&id, qualified(namespace, method.name), method.name)
        .description(LocalizedText::new("en", method.description))
        .component_of(parent.clone())
        .executable(true)
        .user_executable(true)
        .input_args(
            address_space,
            &node(namespace, &format!("{}.InputArguments", method.id)),
            method.inputs,
        )
        .output_args(
            address_space,
            &node(namespace, &format!("{}.OutputArguments", method.id)),
            method.outputs,
        )
        .insert(address_space);
}

/// Builds the whole address space of ours (at server start, before any client).
pub fn build(address_space: &mut AddressSpace, namespace: u16) {
    use DataTypeId::{Boolean, Double, Int32, String, UInt32, UInt64};
    let ns = namespace;
    let vision_system = node(ns, VISION_SYSTEM);
    ObjectBuilder::new(&vision_system, qualified(ns, VISION_SYSTEM), VISION_SYSTEM)
        .description(LocalizedText::new(
            "en",
            "rovisd: ROVIS object recognition and headlamp assembly inspection (OPC 40100 shape)",
        ))
        .organized_by(ObjectId::ObjectsFolder)
        .has_type_definition(ObjectTypeId::BaseObjectType)
        .event_notifier(EventNotifier::SUBSCRIBE_TO_EVENTS)
        .insert(address_space);

    let state_machine = object(
        address_space,
        ns,
        &vision_system,
        (STATE_MACHINE, "VisionStateMachine"),
        ObjectTypeId::BaseObjectType,
        "The vision system's state (OPC 40100's VisionStateMachine, its states only)",
    );
    variable(
        address_space,
        ns,
        &state_machine,
        CURRENT_STATE,
        field(
            "CurrentState",
            DataTypeId::LocalizedText,
            false,
            "Preoperational, Halted, Error or Operational",
        ),
        LocalizedText::new("en", VisionState::Preoperational.name()).into(),
    );
    variable(
        address_space,
        ns,
        &state_machine,
        STATE_REASON,
        field(
            "Reason",
            String,
            false,
            "Why the state is not Operational (the camera and its state), empty when it is",
        ),
        Variant::from("starting"),
    );

    let recipes = object(
        address_space,
        ns,
        &vision_system,
        (RECIPE_MANAGEMENT, "RecipeManagement"),
        ObjectTypeId::BaseObjectType,
        "The inspection tasks as recipes",
    );
    for (id, info, value) in [
        (
            RECIPES,
            field("Recipes", String, true, "The inspection tasks, by name"),
            empty_array(VariantScalarTypeId::String),
        ),
        (
            RECIPE_VERSIONS,
            field(
                "RecipeVersions",
                UInt32,
                true,
                "Each task's latest version, in the order of Recipes",
            ),
            empty_array(VariantScalarTypeId::UInt32),
        ),
        (
            ACTIVE_RECIPE,
            field(
                "ActiveRecipe",
                String,
                false,
                "The task Trigger inspects with; empty until ActivateRecipe",
            ),
            Variant::from(""),
        ),
        (
            ACTIVE_RECIPE_VERSION,
            field(
                "ActiveRecipeVersion",
                UInt32,
                false,
                "The active task's version",
            ),
            Variant::from(0u32),
        ),
    ] {
        variable(address_space, ns, &recipes, id, info, value);
    }
    let recipe_arguments = [
        argument("Name", String, false, "The task's name"),
        argument("Version", UInt32, false, "Its version; 0 for the latest"),
    ];
    add_method(
        address_space,
        ns,
        &recipes,
        Method {
            id: PREPARE_RECIPE,
            name: "PrepareRecipe",
            description: "Checks that a task version exists and loads it, without activating it",
            inputs: &recipe_arguments,
            outputs: &[],
        },
    );
    add_method(
        address_space,
        ns,
        &recipes,
        Method {
            id: ACTIVATE_RECIPE,
            name: "ActivateRecipe",
            description: "Makes a task version the one Trigger inspects with",
            inputs: &recipe_arguments,
            outputs: &[],
        },
    );

    let results = object(
        address_space,
        ns,
        &vision_system,
        (RESULT_MANAGEMENT, "ResultManagement"),
        ObjectTypeId::BaseObjectType,
        "The inspection results",
    );
    add_result_object(
        address_space,
        ns,
        LAST_RESULT,
        "LastResult",
        &results,
        "The newest inspection result of any task",
    );
    object(
        address_space,
        ns,
        &results,
        (RESULTS, "Results"),
        ObjectTypeId::FolderType,
        "The newest result of each task",
    );

    result_methods::add(address_space, ns, &results);

    let camera = |description| argument("Camera", String, false, description);
    let roi = argument(
        "Roi",
        Int32,
        true,
        "The region of interest: [x, y, width, height] in pixels of the left image",
    );
    let steps = step_arguments();
    let mut inspect_outputs = vec![
        argument("Passed", Boolean, false, "The verdict"),
        argument(
            "ResultId",
            UInt64,
            false,
            "The id the result is kept under; 0: not kept",
        ),
        argument(
            "ProcessingTimeMs",
            Double,
            false,
            "How long the inspection took",
        ),
    ];
    inspect_outputs.extend(steps);
    let methods = [
        Method {
            id: TRIGGER,
            name: "Trigger",
            description: "A part is in place: the active recipe inspects the camera's next frame; \
                          the result comes as a ResultReady event and in ResultManagement",
            inputs: &[
                camera("The camera to inspect"),
                argument(
                    "Label",
                    String,
                    false,
                    "The part's serial or any label, ≤128 characters",
                ),
            ],
            outputs: &[
                argument(
                    "TriggerId",
                    UInt64,
                    false,
                    "The trigger's id, in the result",
                ),
                argument("Monitors", UInt32, false, "How many monitors took it"),
            ],
        },
        Method {
            id: INSPECT,
            name: "Inspect",
            description: "Inspects the camera's newest frame with a task and returns the verdict",
            inputs: &[
                argument(
                    "Task",
                    String,
                    false,
                    "The task's name (its latest version)",
                ),
                camera("The camera to inspect"),
            ],
            outputs: &inspect_outputs,
        },
        Method {
            id: SEGMENT_AND_RECOGNIZE,
            name: "SegmentAndRecognize",
            description: "Finds the uniformly coloured objects in the ROI (closed-loop hue \
                          segmentation) and names their shapes",
            inputs: &[
                camera("The camera whose newest frame is segmented"),
                roi.clone(),
            ],
            outputs: &[
                argument(
                    "ClassNames",
                    String,
                    true,
                    "bottle, glass, handle or noise, most confident first",
                ),
                argument("Confidences", Double, true, "0..1 per object"),
                argument(
                    "BoundingBoxes",
                    Int32,
                    true,
                    "[x, y, width, height] per object, flattened",
                ),
            ],
        },
        Method {
            id: RECONSTRUCT,
            name: "Reconstruct",
            description: "Segments the ROI of a stereo camera's left image and places the objects \
                          in 3D (the left camera's frame: x right, y down, z forward)",
            inputs: &[camera("The stereo camera"), roi],
            outputs: &[
                argument(
                    "ClassNames",
                    String,
                    true,
                    "bottle, glass or handle per object",
                ),
                argument(
                    "PositionsM",
                    Double,
                    true,
                    "[x, y, z] in metres per object, flattened: a bottle's top neck, a handle's middle",
                ),
                argument(
                    "HeightsM",
                    Double,
                    true,
                    "Bottles: top neck to bottom; 0 otherwise",
                ),
                argument("WidthsM", Double, true, "Handles: end to end; 0 otherwise"),
                argument(
                    "DepthSigmasM",
                    Double,
                    true,
                    "Standard error of each position's z",
                ),
                argument(
                    "CovariancesM2",
                    Double,
                    true,
                    "Each position's 3x3 covariance (m², row-major), flattened",
                ),
                argument(
                    "CameraFrame",
                    String,
                    false,
                    "The frame of PositionsM: the left eye's optical frame, CAMERA_optical",
                ),
                argument(
                    "BasePositionsM",
                    Double,
                    true,
                    "[x, y, z] in the robot's base frame per object, flattened; empty when the camera's base_T_camera is not known",
                ),
                argument(
                    "BaseCovariancesM2",
                    Double,
                    true,
                    "Each base position's 3x3 covariance with the hand-eye calibration's uncertainty, flattened",
                ),
                argument(
                    "BaseFrameUnavailable",
                    String,
                    false,
                    "Why BasePositionsM is empty (no hand-eye mount, an arm camera, ...); empty when it is given",
                ),
            ],
        },
    ];
    for method in methods {
        add_method(address_space, ns, &vision_system, method);
    }

    let event_type = node(ns, RESULT_READY_EVENT_TYPE);
    ObjectTypeBuilder::new(
        &event_type,
        qualified(ns, RESULT_READY_EVENT_TYPE),
        RESULT_READY_EVENT_TYPE,
    )
    .description(LocalizedText::new(
        "en",
        "An inspection result is ready; its fields are those of LastResult",
    ))
    .subtype_of(ObjectTypeId::BaseEventType)
    .insert(address_space);
    for field in RESULT_FIELDS {
        let mut builder = VariableBuilder::new(
            &node(ns, &format!("{RESULT_READY_EVENT_TYPE}.{}", field.name)),
            qualified(ns, field.name),
            field.name,
        )
        .description(LocalizedText::new("en", field.description))
        .data_type(field.data_type)
        .property_of(event_type.clone())
        .has_type_definition(VariableTypeId::PropertyType)
        .has_modelling_rule(ObjectId::ModellingRule_Mandatory);
        if field.array {
            builder = builder.value_rank(1);
        }
        builder.insert(address_space);
    }
}
