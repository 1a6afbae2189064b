//! ResultManagement's methods: OPC 40100's two mandatory ones, GetResultById and
//! GetResultListFiltered, with the spec's argument names and its ResultDataType flattened
//! into arrays as the other methods' results are (`opcua/result_queries.rs` answers them).

use opcua::server::address_space::AddressSpace;
use opcua::types::{DataTypeId, NodeId};

use super::{
    GET_RESULT_BY_ID, GET_RESULT_LIST_FILTERED, Method, add_method, argument, step_arguments,
};

/// Adds both methods under ResultManagement (`results`).
pub(super) fn add(address_space: &mut AddressSpace, namespace: u16, results: &NodeId) {
    use DataTypeId::{Boolean, DateTime, Double, Int32, String, UInt32};
    let timeout = argument(
        "Timeout",
        Int32,
        false,
        "How long the client needs the result, ms: a hint; nothing is held for it",
    );
    let error = argument("Error", Int32, false, "0: OK");
    let mut by_id_outputs = vec![
        argument("Task", String, false, "The task (recipe) that judged it"),
        argument("Version", UInt32, false, "The task's version"),
        argument("Passed", Boolean, false, "The verdict"),
        argument(
            "PartId",
            String,
            false,
            "The trigger's label, empty when none",
        ),
        argument(
            "ProcessingTimeMs",
            Double,
            false,
            "How long the inspection took",
        ),
        argument(
            "Archived",
            Boolean,
            false,
            "Its frame is in the replay archive (ReplayInspection can run it again)",
        ),
    ];
    by_id_outputs.extend(step_arguments());
    by_id_outputs.push(error.clone());
    let result_methods = [
        Method {
            id: GET_RESULT_BY_ID,
            name: "GetResultById",
            description: "One result by its id (ResultReady's ResultId), from the replay archive or the history",
            inputs: &[
                argument("ResultId", String, false, "The result's id, in decimal"),
                timeout.clone(),
            ],
            outputs: &by_id_outputs,
        },
        Method {
            id: GET_RESULT_LIST_FILTERED,
            name: "GetResultListFiltered",
            description: "The archived results matching a filter, newest first",
            inputs: &[
                argument(
                    "ResultState",
                    Int32,
                    false,
                    "0: any verdict; 1: passed only; 2: failed only",
                ),
                argument(
                    "PartId",
                    String,
                    false,
                    "Only this trigger label; empty: any",
                ),
                argument(
                    "InternalRecipeId",
                    String,
                    false,
                    "Only this task's; empty: every task's",
                ),
                argument(
                    "MaxResults",
                    UInt32,
                    false,
                    "At most this many (0: as many as one call gives, 1000)",
                ),
                argument(
                    "StartIndex",
                    UInt32,
                    false,
                    "Skip this many from the newest",
                ),
                timeout,
            ],
            outputs: &[
                argument(
                    "IsComplete",
                    Boolean,
                    false,
                    "No more results match beyond those returned",
                ),
                argument("ResultCount", UInt32, false, "How many are returned"),
                argument(
                    "ResultHandle",
                    UInt32,
                    false,
                    "Always 0: nothing is held for the client, ReleaseResultHandle is not needed",
                ),
                argument("ResultIds", String, true, "Each result's id"),
                argument("Tasks", String, true, "Each result's task"),
                argument("Versions", UInt32, true, "Each result's task version"),
                argument("Passed", Boolean, true, "Each result's verdict"),
                argument("InspectedAt", DateTime, true, "When each was inspected"),
                error,
            ],
        },
    ];
    for method in result_methods {
        add_method(address_space, namespace, results, method);
    }
}
