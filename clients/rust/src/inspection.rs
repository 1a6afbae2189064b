//! InspectionService: templates, tasks, inspections, monitoring, triggers, history.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::inspection_service_client::InspectionServiceClient;

rpcs! {
    inspections: InspectionServiceClient;

    /// Template selection: stores a rectangle of a frame as an inspection template.
    unary create_template(request: pb::CreateTemplateRequest) -> pb::CreateTemplateResponse;
    unary list_templates() -> pb::ListTemplatesResponse = pb::ListTemplatesRequest {};
    unary get_template(name: &str) -> pb::GetTemplateResponse
        = pb::GetTemplateRequest { name: name.into() };
    unary delete_template(name: &str) -> pb::DeleteTemplateResponse
        = pb::DeleteTemplateRequest { name: name.into() };
    /// Stores a task document (TOML or JSON) as the task's next version.
    unary put_task(request: pb::PutTaskRequest) -> pb::PutTaskResponse;
    unary get_task(name: &str, version: u32) -> pb::GetTaskResponse
        = pb::GetTaskRequest { name: name.into(), version, ..Default::default() };
    unary list_tasks() -> pb::ListTasksResponse = pb::ListTasksRequest {};
    /// The step kinds and their parameters (type, range, default, unit, help).
    unary list_step_kinds() -> pb::ListStepKindsResponse = pb::ListStepKindsRequest {};
    /// Makes a stored version the task's active one (what version 0 runs), past the gate;
    /// `dry_run` only judges it, `force` (admin, with a reason) overrules a refusal.
    unary activate_task(request: pb::ActivateTaskRequest) -> pb::ActivateTaskResponse;
    /// Stores a golden image of a task (replacing one of that name).
    unary put_golden_image(request: pb::PutGoldenImageRequest) -> pb::PutGoldenImageResponse;
    unary list_golden_images(task: &str) -> pb::ListGoldenImagesResponse
        = pb::ListGoldenImagesRequest { task: task.into() };
    unary delete_golden_image(task: &str, name: &str) -> pb::DeleteGoldenImageResponse
        = pb::DeleteGoldenImageRequest { task: task.into(), name: name.into() };
    unary delete_task(name: &str) -> pb::DeleteTaskResponse
        = pb::DeleteTaskRequest { name: name.into() };
    /// Online monitoring: an inspection result per inspected camera frame.
    stream monitor_inspections(request: pb::MonitorInspectionsRequest) -> pb::InspectResponse;
    /// A software trigger: the camera's monitors in trigger mode inspect its next frame.
    unary trigger(request: pb::TriggerRequest) -> pb::TriggerResponse;
    /// A task's kept results, newest first.
    unary list_inspection_results(request: pb::ListInspectionResultsRequest)
        -> pb::ListInspectionResultsResponse;
    /// One kept result with its thumbnail.
    unary get_inspection_result(id: u64) -> pb::GetInspectionResultResponse
        = pb::GetInspectionResultRequest { id };
    /// Runs an inspection task on a frame or an uploaded image.
    unary inspect(request: pb::InspectRequest) -> pb::InspectResponse;
    /// The replay archive, newest first.
    unary list_archived_results(request: pb::ListArchivedResultsRequest)
        -> pb::ListArchivedResultsResponse;
    /// Runs an archived result again and compares it step by step.
    unary replay_inspection(request: pb::ReplayInspectionRequest)
        -> pb::ReplayInspectionResponse;
    /// Deletes archived results (admin).
    unary delete_archived_results(request: pb::DeleteArchivedResultsRequest)
        -> pb::DeleteArchivedResultsResponse;
}
