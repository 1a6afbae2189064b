//! Inspection results into the address space: LastResult, the task's own result object
//! (added the first time the task has one), and a ResultReady event on the VisionSystem and
//! the Server object, whichever path made the result (gRPC, HTTP, a monitor, a PLC trigger).

use opcua::nodes::{BaseEventType, Event, EventField};
use opcua::server::address_space::AddressSpace;
use opcua::types::{
    AttributeId, ByteString, DataValue, DateTime, NodeId, NumericRange, ObjectId, QualifiedName,
    Variant, VariantScalarTypeId,
};
use rovis_proto::rovis::v1 as pb;

use super::nodes::{self, RESULT_FIELDS};

/// A result's variables, in the order of [`RESULT_FIELDS`].
pub fn values(result: &pb::InspectResponse, time: DateTime) -> Vec<Variant> {
    let origin =
        pb::InspectionOrigin::try_from(result.origin).map_or(
            "unspecified",
            |origin| match origin {
                pb::InspectionOrigin::Inspect => "inspect",
                pb::InspectionOrigin::Monitor => "monitor",
                pb::InspectionOrigin::Trigger => "trigger",
                pb::InspectionOrigin::Unspecified => "unspecified",
            },
        );
    let array = |scalar, items: Vec<Variant>| Variant::from((scalar, items));
    let steps = &result.steps;
    let values = vec![
        Variant::from(result.task.as_str()),
        Variant::from(result.version),
        Variant::from(result.passed),
        Variant::from(result.result_id),
        Variant::from(result.millis),
        Variant::from(result.trigger_label.as_str()),
        Variant::from(result.trigger_id),
        Variant::from(origin),
        Variant::from(result.source.as_str()),
        Variant::from(result.frame_sequence),
        Variant::from(time),
        array(
            VariantScalarTypeId::String,
            steps.iter().map(|step| step.name.as_str().into()).collect(),
        ),
        array(
            VariantScalarTypeId::Boolean,
            steps.iter().map(|step| step.passed.into()).collect(),
        ),
        array(
            VariantScalarTypeId::Double,
            steps
                .iter()
                .map(|step| step.value.unwrap_or(f64::NAN).into())
                .collect(),
        ),
        array(
            VariantScalarTypeId::String,
            steps
                .iter()
                .map(|step| step.reason.as_str().into())
                .collect(),
        ),
    ];
    debug_assert_eq!(values.len(), RESULT_FIELDS.len());
    values
}

/// Removes a deleted task's result object and its variables (a PLC browsing Results sees
/// only the tasks there are).
pub fn remove_task_object(address_space: &mut AddressSpace, namespace: u16, task: &str) {
    let task_object = nodes::task_results(task);
    for field in RESULT_FIELDS {
        address_space.delete(
            &nodes::result_variable(namespace, &task_object, field.name),
            true,
        );
    }
    address_space.delete(&nodes::node(namespace, &task_object), true);
}

/// The variable writes that publish `result`: LastResult's and the task's object's. Adds the
/// task's object when it has none yet.
pub fn writes(
    address_space: &mut AddressSpace,
    namespace: u16,
    result: &pb::InspectResponse,
    values: &[Variant],
) -> Vec<(NodeId, DataValue)> {
    let task_object = nodes::task_results(&result.task);
    if !address_space.node_exists(&nodes::node(namespace, &task_object)) {
        nodes::add_result_object(
            address_space,
            namespace,
            &task_object,
            &result.task,
            &nodes::node(namespace, nodes::RESULTS),
            "The newest result of this task",
        );
    }
    let now = DateTime::now();
    [nodes::LAST_RESULT, task_object.as_str()]
        .into_iter()
        .flat_map(|object| {
            RESULT_FIELDS.iter().zip(values).map(move |(field, value)| {
                (
                    nodes::result_variable(namespace, object, field.name),
                    DataValue::new_at(value.clone(), now),
                )
            })
        })
        .collect()
}

/// The ResultReady event: BaseEventType's fields, and the result's under their names in our
/// namespace (as the event type's properties declare them).
#[derive(Debug)]
pub struct ResultReady {
    base: BaseEventType,
    namespace: u16,
    values: Vec<Variant>,
}

impl ResultReady {
    pub fn new(namespace: u16, result: &pb::InspectResponse, values: Vec<Variant>) -> Self {
        let verdict = if result.passed { "passed" } else { "failed" };
        let message = if result.trigger_label.is_empty() {
            format!("{} {verdict}", result.task)
        } else {
            format!("{} {verdict} ({})", result.task, result.trigger_label)
        };
        let id = uuid::Uuid::new_v4();
        let base = BaseEventType::new_now(
            nodes::node(namespace, nodes::RESULT_READY_EVENT_TYPE),
            ByteString::from(id.as_bytes().to_vec()),
            message,
        )
        .set_source_node(nodes::node(namespace, nodes::VISION_SYSTEM))
        .set_source_name(nodes::VISION_SYSTEM.into())
        // A failed part is worth a look; neither is an alarm.
        .set_severity(if result.passed { 100 } else { 500 });
        Self {
            base,
            namespace,
            values,
        }
    }

    /// The nodes clients subscribe to events on.
    pub fn emitters(namespace: u16) -> [NodeId; 2] {
        [
            nodes::node(namespace, nodes::VISION_SYSTEM),
            ObjectId::Server.into(),
        ]
    }

    fn own_field(&self, browse_path: &[QualifiedName]) -> Option<&Variant> {
        let [name] = browse_path else {
            return None;
        };
        if name.namespace_index != self.namespace {
            return None;
        }
        RESULT_FIELDS
            .iter()
            .position(|field| field.name == name.name.as_ref())
            .and_then(|index| self.values.get(index))
    }
}

impl EventField for ResultReady {
    fn get_value(
        &self,
        attribute_id: AttributeId,
        index_range: &NumericRange,
        remaining_path: &[QualifiedName],
    ) -> Variant {
        match self.own_field(remaining_path) {
            Some(value) if attribute_id == AttributeId::Value => value
                .clone()
                .range_of_owned(index_range)
                .unwrap_or(Variant::Empty),
            Some(_) => Variant::Empty,
            None => self
                .base
                .get_value(attribute_id, index_range, remaining_path),
        }
    }
}

impl Event for ResultReady {
    fn get_field(
        &self,
        type_definition_id: &NodeId,
        attribute_id: AttributeId,
        index_range: &NumericRange,
        browse_path: &[QualifiedName],
    ) -> Variant {
        let ours = nodes::node(self.namespace, nodes::RESULT_READY_EVENT_TYPE);
        if type_definition_id == &ours
            || type_definition_id == &NodeId::from(opcua::types::ObjectTypeId::BaseEventType)
        {
            self.get_value(attribute_id, index_range, browse_path)
        } else {
            self.base
                .get_field(type_definition_id, attribute_id, index_range, browse_path)
        }
    }

    fn time(&self) -> &DateTime {
        self.base.time()
    }

    fn event_type_id(&self) -> &NodeId {
        self.base.event_type_id()
    }
}
