//! Every HTTP operation in one table: the router is built from it and the OpenAPI description
//! (`GET /v1/openapi.json`) is written from it, so the two cannot drift apart.

use std::sync::Arc;

use axum::routing::{MethodRouter, delete, get, post, put};

use super::{audit, camera, container, hmi, inspection, probes, simulation, vision};
use crate::state::AppState;

mod openapi;
use openapi::openapi_json;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Get,
    Post,
    Put,
    Delete,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Get => "get",
            Method::Post => "post",
            Method::Put => "put",
            Method::Delete => "delete",
        }
    }
}

/// What travels in a body: a proto message in the proto3 JSON mapping, or a media type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Payload {
    Message(&'static str),
    Media(&'static str),
}

/// Who may call an operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Anyone, without credentials: probes, and the HMI's page (which then asks for a token).
    Open,
    /// Callers whose role may call this entry of the role table (`runtime::gate::roles`):
    /// the gRPC method the route mirrors.
    As(&'static str),
}

/// One HTTP operation, documented and routed from the same entry.
pub struct Operation {
    pub method: Method,
    pub path: &'static str,
    pub access: Access,
    pub summary: &'static str,
    pub body: Option<Payload>,
    pub answer: Payload,
    /// Served only with `server.debug_endpoints`.
    pub debug: bool,
    pub route: MethodRouter<Arc<AppState>>,
}

fn operation(
    method: Method,
    path: &'static str,
    access: Access,
    summary: &'static str,
    body: Option<Payload>,
    answer: Payload,
    route: MethodRouter<Arc<AppState>>,
) -> Operation {
    Operation {
        method,
        path,
        access,
        summary,
        body,
        answer,
        debug: false,
        route,
    }
}

use Access::{As, Open};
use Method::{Delete, Get, Post, Put};
use Payload::{Media, Message};

const JSON_TEXT: Payload = Media("application/json");
const PNG: Payload = Media("image/png");
const JPEG: Payload = Media("image/jpeg");

/// Every operation rovisd serves over HTTP.
pub fn operations() -> Vec<Operation> {
    let mut all = vec![
        operation(
            Get,
            "/",
            Open,
            "The web HMI: live view, click-to-ROI segmentation, stereo reconstruction, inspection (no token needed; the page asks for one)",
            None,
            Media("text/html"),
            get(hmi::page),
        ),
        operation(
            Get,
            "/hmi/{file}",
            Open,
            "The web HMI's stylesheet and JavaScript modules",
            None,
            Media("text/javascript"),
            get(hmi::asset),
        ),
        operation(
            Get,
            "/healthz",
            Open,
            "Liveness: 200 while the process answers (no token needed)",
            None,
            JSON_TEXT,
            get(probes::healthz),
        ),
        operation(
            Get,
            "/readyz",
            Open,
            "Readiness: 200 once every camera delivered a frame, else 503, with camera states (no token needed)",
            None,
            JSON_TEXT,
            get(probes::readyz),
        ),
        operation(
            Get,
            "/metrics",
            As("Metrics"),
            "Prometheus metrics",
            None,
            Media("text/plain"),
            get(probes::metrics),
        ),
        operation(
            Get,
            "/v1/openapi.json",
            As("OpenApi"),
            "This description",
            None,
            JSON_TEXT,
            get(openapi_json),
        ),
        operation(
            Get,
            "/v1/cameras",
            As("ListCameras"),
            "ListCameras",
            None,
            Message("ListCamerasResponse"),
            get(camera::list),
        ),
        operation(
            Get,
            "/v1/cameras/{id}",
            As("ListCameras"),
            "One camera",
            None,
            Message("CameraInfo"),
            get(camera::one),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/frame.png",
            As("GetFrame"),
            "The newest frame as PNG; query eye=left|right, after_sequence=N; headers x-rovis-sequence, x-rovis-capture-time",
            None,
            PNG,
            get(camera::frame_png),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/frame.jpg",
            As("GetFrame"),
            "The newest frame as JPEG; query eye, quality=1..100, after_sequence",
            None,
            JPEG,
            get(camera::frame_jpg),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/stream.mjpg",
            As("StreamFrames"),
            "Live view: multipart/x-mixed-replace JPEG frames from a shared encoder (at most 10 fps, 1280 px); query eye",
            None,
            Media("multipart/x-mixed-replace"),
            get(camera::stream_mjpg),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/calibration",
            As("GetCalibration"),
            "GetCalibration",
            None,
            Message("GetCalibrationResponse"),
            get(camera::calibration),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/pan-tilt",
            As("GetPanTilt"),
            "GetPanTilt",
            None,
            Message("GetPanTiltResponse"),
            get(camera::get_pan_tilt),
        ),
        operation(
            Put,
            "/v1/cameras/{id}/pan-tilt",
            As("SetPanTilt"),
            "SetPanTilt",
            Some(Message("PanTiltPose")),
            Message("SetPanTiltResponse"),
            put(camera::set_pan_tilt),
        ),
        operation(
            Post,
            "/v1/cameras/{id}/trigger",
            As("Trigger"),
            "Trigger: the camera's monitors in trigger mode inspect its next frame (body optional)",
            Some(Message("TriggerRequest")),
            Message("TriggerResponse"),
            post(inspection::trigger),
        ),
        operation(
            Post,
            "/v1/segment",
            As("SegmentAndRecognize"),
            "SegmentAndRecognize",
            Some(Message("SegmentAndRecognizeRequest")),
            Message("SegmentAndRecognizeResponse"),
            post(vision::segment),
        ),
        operation(
            Post,
            "/v1/roi",
            As("DefineRoi"),
            "DefineRoi: from a click, a container of the World Model or a 3D box",
            Some(Message("DefineRoiRequest")),
            Message("DefineRoiResponse"),
            post(vision::define_roi),
        ),
        operation(
            Post,
            "/v1/reconstruct",
            As("Reconstruct"),
            "Reconstruct: 3D positions from a stereo camera or an uploaded pair",
            Some(Message("ReconstructRequest")),
            Message("ReconstructResponse"),
            post(vision::reconstruct),
        ),
        operation(
            Post,
            "/v1/track",
            As("TrackSegmentation"),
            "TrackSegmentation as Server-Sent Events: a `frame` event per processed frame (TrackSegmentationResponse), an `error` event on failure",
            Some(Message("TrackSegmentationRequest")),
            Media("text/event-stream"),
            post(vision::track),
        ),
        operation(
            Post,
            "/v1/calibrate",
            As("Calibrate"),
            "Calibrate as Server-Sent Events: a `progress` event per pair and one with the result (CalibrateResponse), an `error` event on failure",
            Some(Message("CalibrateRequest")),
            Media("text/event-stream"),
            post(camera::calibrate),
        ),
        operation(
            Get,
            "/v1/object-examples",
            As("ListObjectExamples"),
            "ListObjectExamples",
            None,
            Message("ListObjectExamplesResponse"),
            get(vision::list_examples),
        ),
        operation(
            Post,
            "/v1/object-examples",
            As("TeachObjectClass"),
            "TeachObjectClass",
            Some(Message("TeachObjectClassRequest")),
            Message("TeachObjectClassResponse"),
            post(vision::teach),
        ),
        operation(
            Delete,
            "/v1/object-examples/{id}",
            As("ForgetObjectExample"),
            "ForgetObjectExample",
            None,
            Message("ForgetObjectExampleResponse"),
            delete(vision::forget_example),
        ),
        operation(
            Get,
            "/v1/containers",
            As("ListContainers"),
            "ListContainers",
            None,
            Message("ListContainersResponse"),
            get(container::list),
        ),
        operation(
            Post,
            "/v1/containers",
            As("CreateContainer"),
            "CreateContainer",
            Some(Message("CreateContainerRequest")),
            Message("CreateContainerResponse"),
            post(container::create),
        ),
        operation(
            Get,
            "/v1/containers/{name}",
            As("GetContainer"),
            "One container",
            None,
            Message("Container"),
            get(container::one),
        ),
        operation(
            Delete,
            "/v1/containers/{name}",
            As("DeleteContainer"),
            "DeleteContainer (created ones only)",
            None,
            Message("DeleteContainerResponse"),
            delete(container::delete),
        ),
        operation(
            Get,
            "/v1/containers/{name}/model.png",
            As("GetContainer"),
            "The container's model image",
            None,
            PNG,
            get(container::model_png),
        ),
        operation(
            Post,
            "/v1/containers/{name}/detect",
            As("DetectContainer"),
            "DetectContainer",
            Some(Message("DetectContainerRequest")),
            Message("DetectContainerResponse"),
            post(container::detect),
        ),
        operation(
            Post,
            "/v1/containers/{name}/center",
            As("CenterContainer"),
            "CenterContainer as Server-Sent Events: a `step` event per frame looked at (CenterContainerStep), the last with `done`; an `error` event on failure",
            Some(Message("CenterContainerRequest")),
            Media("text/event-stream"),
            post(container::center),
        ),
        operation(
            Get,
            "/v1/templates",
            As("ListTemplates"),
            "ListTemplates",
            None,
            Message("ListTemplatesResponse"),
            get(inspection::list_templates),
        ),
        operation(
            Post,
            "/v1/templates",
            As("CreateTemplate"),
            "CreateTemplate",
            Some(Message("CreateTemplateRequest")),
            Message("CreateTemplateResponse"),
            post(inspection::create_template),
        ),
        operation(
            Get,
            "/v1/templates/{name}",
            As("GetTemplate"),
            "One template",
            None,
            Message("InspectionTemplate"),
            get(inspection::template),
        ),
        operation(
            Delete,
            "/v1/templates/{name}",
            As("DeleteTemplate"),
            "DeleteTemplate (refused while a task uses it)",
            None,
            Message("DeleteTemplateResponse"),
            delete(inspection::delete_template),
        ),
        operation(
            Get,
            "/v1/templates/{name}/image.png",
            As("GetTemplate"),
            "The template's image",
            None,
            PNG,
            get(inspection::template_png),
        ),
        operation(
            Get,
            "/v1/tasks",
            As("ListTasks"),
            "ListTasks",
            None,
            Message("ListTasksResponse"),
            get(inspection::list_tasks),
        ),
        operation(
            Get,
            "/v1/tasks/{name}",
            As("GetTask"),
            "GetTask; query version=N",
            None,
            Message("GetTaskResponse"),
            get(inspection::task),
        ),
        operation(
            Put,
            "/v1/tasks/{name}",
            As("PutTask"),
            "PutTask: the body is the task document, TOML or JSON (content-type application/json)",
            Some(Media("application/toml")),
            Message("PutTaskResponse"),
            put(inspection::put_task),
        ),
        operation(
            Post,
            "/v1/tasks/{name}/activate",
            As("ActivateTask"),
            "ActivateTask: the body is an ActivateTaskRequest without `name`, e.g. {\"version\": 3}",
            Some(Message("ActivateTaskRequest")),
            Message("ActivateTaskResponse"),
            post(inspection::activate_task),
        ),
        operation(
            Get,
            "/v1/tasks/{name}/golden",
            As("ListGoldenImages"),
            "ListGoldenImages: the task's golden set (names, expected verdicts, sizes, hashes)",
            None,
            Message("ListGoldenImagesResponse"),
            get(inspection::golden_images),
        ),
        operation(
            Put,
            "/v1/tasks/{name}/golden/{image}",
            As("PutGoldenImage"),
            "PutGoldenImage: the body is a PutGoldenImageRequest without `task` and `name`, e.g. {\"image\": {...}, \"expectedPassed\": false}",
            Some(Message("PutGoldenImageRequest")),
            Message("PutGoldenImageResponse"),
            put(inspection::put_golden_image),
        ),
        operation(
            Delete,
            "/v1/tasks/{name}/golden/{image}",
            As("DeleteGoldenImage"),
            "DeleteGoldenImage",
            None,
            Message("DeleteGoldenImageResponse"),
            delete(inspection::delete_golden_image),
        ),
        operation(
            Delete,
            "/v1/tasks/{name}",
            As("DeleteTask"),
            "DeleteTask with all its versions and results",
            None,
            Message("DeleteTaskResponse"),
            delete(inspection::delete_task),
        ),
        operation(
            Get,
            "/v1/tasks/{name}/results",
            As("ListInspectionResults"),
            "ListInspectionResults; query limit, failed_only, before_id",
            None,
            Message("ListInspectionResultsResponse"),
            get(inspection::results),
        ),
        operation(
            Get,
            "/v1/tasks/{name}/monitor",
            As("MonitorInspections"),
            "MonitorInspections as Server-Sent Events (a `result` event per inspection, an `error` event on failure); query camera, eye, max_rate_hz, max_results, on_trigger",
            None,
            Media("text/event-stream"),
            get(inspection::monitor),
        ),
        operation(
            Get,
            "/v1/results/{id}",
            As("GetInspectionResult"),
            "One kept inspection result",
            None,
            Message("InspectionRecord"),
            get(inspection::result),
        ),
        operation(
            Get,
            "/v1/results/{id}/thumbnail.jpg",
            As("GetInspectionResult"),
            "A kept result's picture",
            None,
            JPEG,
            get(inspection::result_thumbnail),
        ),
        operation(
            Get,
            "/v1/archive",
            As("ListArchivedResults"),
            "ListArchivedResults: the replay archive, newest first; query task, limit (default 50, at most 1000), before_id, failed_only",
            None,
            Message("ListArchivedResultsResponse"),
            get(inspection::archived_results),
        ),
        operation(
            Get,
            "/v1/archive/{id}/frame.png",
            As("ListArchivedResults"),
            "An archived result's frame, lossless, as it was inspected",
            None,
            PNG,
            get(inspection::archived_frame),
        ),
        operation(
            Post,
            "/v1/archive/{id}/replay",
            As("ReplayInspection"),
            "ReplayInspection: the body is a ReplayInspectionRequest without `result_id`, e.g. {} (as archived) or {\"version\": 4}",
            Some(Message("ReplayInspectionRequest")),
            Message("ReplayInspectionResponse"),
            post(inspection::replay),
        ),
        operation(
            Delete,
            "/v1/archive",
            As("DeleteArchivedResults"),
            "DeleteArchivedResults; query task (absent: every task's), up_to_id (absent: all)",
            None,
            Message("DeleteArchivedResultsResponse"),
            delete(inspection::delete_archived),
        ),
        operation(
            Get,
            "/v1/audit",
            As("ListAuditRecords"),
            "ListAuditRecords: the audit trail, oldest first; query after_id, limit (default 100, at most 1000)",
            None,
            Message("ListAuditRecordsResponse"),
            get(audit::records),
        ),
        operation(
            Get,
            "/v1/audit/verify",
            As("VerifyAudit"),
            "VerifyAudit: whether the audit trail's hash chain holds, or its first broken record",
            None,
            Message("VerifyAuditResponse"),
            get(audit::verify),
        ),
        operation(
            Post,
            "/v1/inspect/{task}",
            As("Inspect"),
            "Inspect: the task on a camera's frame or an uploaded image",
            Some(Message("InspectRequest")),
            Message("InspectResponse"),
            post(inspection::inspect),
        ),
    ];
    let debug = vec![
        operation(
            Get,
            "/v1/debug/segment.svg",
            As("SegmentAndRecognize"),
            "The uncertainty curve I(i) with its minima; query camera, roi=X,Y,W,H, eye, width",
            None,
            Media("image/svg+xml"),
            get(vision::segment_svg),
        ),
        operation(
            Get,
            "/v1/debug/segment.png",
            As("SegmentAndRecognize"),
            "The ROI with boxes, classes and feature points; query as segment.svg",
            None,
            PNG,
            get(vision::segment_png),
        ),
        operation(
            Get,
            "/v1/debug/cameras/{id}/ground-truth",
            As("GetGroundTruth"),
            "GetGroundTruth of a synthetic camera",
            None,
            Message("GetGroundTruthResponse"),
            get(simulation::ground_truth),
        ),
        operation(
            Put,
            "/v1/debug/cameras/{id}/illumination",
            As("SetIllumination"),
            "SetIllumination of a synthetic camera",
            Some(Message("Illumination")),
            Message("SetIlluminationResponse"),
            put(simulation::set_illumination),
        ),
    ];
    all.extend(debug.into_iter().map(|operation| Operation {
        debug: true,
        ..operation
    }));
    all
}

#[cfg(test)]
mod tests;
