//! Every HTTP operation in one table: the router is built from it and the OpenAPI description
//! (`GET /v1/openapi.json`) is written from it, so the two cannot drift apart.

use std::sync::Arc;

use axum::routing::{MethodRouter, delete, get, post, put};

use super::{camera, container, hmi, inspection, probes, simulation, vision};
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

/// One HTTP operation, documented and routed from the same entry.
pub struct Operation {
    pub method: Method,
    pub path: &'static str,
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
    summary: &'static str,
    body: Option<Payload>,
    answer: Payload,
    route: MethodRouter<Arc<AppState>>,
) -> Operation {
    Operation {
        method,
        path,
        summary,
        body,
        answer,
        debug: false,
        route,
    }
}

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
            "The web HMI: live view, click-to-ROI segmentation, stereo reconstruction, inspection (no token needed; the page asks for one)",
            None,
            Media("text/html"),
            get(hmi::page),
        ),
        operation(
            Get,
            "/hmi/{file}",
            "The web HMI's stylesheet and JavaScript modules",
            None,
            Media("text/javascript"),
            get(hmi::asset),
        ),
        operation(
            Get,
            "/healthz",
            "Liveness: 200 while the process answers (no token needed)",
            None,
            JSON_TEXT,
            get(probes::healthz),
        ),
        operation(
            Get,
            "/readyz",
            "Readiness: 200 once every camera delivered a frame, else 503, with camera states (no token needed)",
            None,
            JSON_TEXT,
            get(probes::readyz),
        ),
        operation(
            Get,
            "/metrics",
            "Prometheus metrics",
            None,
            Media("text/plain"),
            get(probes::metrics),
        ),
        operation(
            Get,
            "/v1/openapi.json",
            "This description",
            None,
            JSON_TEXT,
            get(openapi_json),
        ),
        operation(
            Get,
            "/v1/cameras",
            "ListCameras",
            None,
            Message("ListCamerasResponse"),
            get(camera::list),
        ),
        operation(
            Get,
            "/v1/cameras/{id}",
            "One camera",
            None,
            Message("CameraInfo"),
            get(camera::one),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/frame.png",
            "The newest frame as PNG; query eye=left|right, after_sequence=N; headers x-rovis-sequence, x-rovis-capture-time",
            None,
            PNG,
            get(camera::frame_png),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/frame.jpg",
            "The newest frame as JPEG; query eye, quality=1..100, after_sequence",
            None,
            JPEG,
            get(camera::frame_jpg),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/stream.mjpg",
            "Live view: multipart/x-mixed-replace JPEG frames from a shared encoder (at most 10 fps, 1280 px); query eye",
            None,
            Media("multipart/x-mixed-replace"),
            get(camera::stream_mjpg),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/calibration",
            "GetCalibration",
            None,
            Message("GetCalibrationResponse"),
            get(camera::calibration),
        ),
        operation(
            Get,
            "/v1/cameras/{id}/pan-tilt",
            "GetPanTilt",
            None,
            Message("GetPanTiltResponse"),
            get(camera::get_pan_tilt),
        ),
        operation(
            Put,
            "/v1/cameras/{id}/pan-tilt",
            "SetPanTilt",
            Some(Message("PanTiltPose")),
            Message("SetPanTiltResponse"),
            put(camera::set_pan_tilt),
        ),
        operation(
            Post,
            "/v1/cameras/{id}/trigger",
            "Trigger: the camera's monitors in trigger mode inspect its next frame (body optional)",
            Some(Message("TriggerRequest")),
            Message("TriggerResponse"),
            post(inspection::trigger),
        ),
        operation(
            Post,
            "/v1/segment",
            "SegmentAndRecognize",
            Some(Message("SegmentAndRecognizeRequest")),
            Message("SegmentAndRecognizeResponse"),
            post(vision::segment),
        ),
        operation(
            Post,
            "/v1/roi",
            "DefineRoi: from a click, a container of the World Model or a 3D box",
            Some(Message("DefineRoiRequest")),
            Message("DefineRoiResponse"),
            post(vision::define_roi),
        ),
        operation(
            Post,
            "/v1/reconstruct",
            "Reconstruct: 3D positions from a stereo camera or an uploaded pair",
            Some(Message("ReconstructRequest")),
            Message("ReconstructResponse"),
            post(vision::reconstruct),
        ),
        operation(
            Post,
            "/v1/track",
            "TrackSegmentation as Server-Sent Events: a `frame` event per processed frame (TrackSegmentationResponse), an `error` event on failure",
            Some(Message("TrackSegmentationRequest")),
            Media("text/event-stream"),
            post(vision::track),
        ),
        operation(
            Post,
            "/v1/calibrate",
            "Calibrate as Server-Sent Events: a `progress` event per pair and one with the result (CalibrateResponse), an `error` event on failure",
            Some(Message("CalibrateRequest")),
            Media("text/event-stream"),
            post(camera::calibrate),
        ),
        operation(
            Get,
            "/v1/object-examples",
            "ListObjectExamples",
            None,
            Message("ListObjectExamplesResponse"),
            get(vision::list_examples),
        ),
        operation(
            Post,
            "/v1/object-examples",
            "TeachObjectClass",
            Some(Message("TeachObjectClassRequest")),
            Message("TeachObjectClassResponse"),
            post(vision::teach),
        ),
        operation(
            Delete,
            "/v1/object-examples/{id}",
            "ForgetObjectExample",
            None,
            Message("ForgetObjectExampleResponse"),
            delete(vision::forget_example),
        ),
        operation(
            Get,
            "/v1/containers",
            "ListContainers",
            None,
            Message("ListContainersResponse"),
            get(container::list),
        ),
        operation(
            Post,
            "/v1/containers",
            "CreateContainer",
            Some(Message("CreateContainerRequest")),
            Message("CreateContainerResponse"),
            post(container::create),
        ),
        operation(
            Get,
            "/v1/containers/{name}",
            "One container",
            None,
            Message("Container"),
            get(container::one),
        ),
        operation(
            Delete,
            "/v1/containers/{name}",
            "DeleteContainer (created ones only)",
            None,
            Message("DeleteContainerResponse"),
            delete(container::delete),
        ),
        operation(
            Get,
            "/v1/containers/{name}/model.png",
            "The container's model image",
            None,
            PNG,
            get(container::model_png),
        ),
        operation(
            Post,
            "/v1/containers/{name}/detect",
            "DetectContainer",
            Some(Message("DetectContainerRequest")),
            Message("DetectContainerResponse"),
            post(container::detect),
        ),
        operation(
            Post,
            "/v1/containers/{name}/center",
            "CenterContainer as Server-Sent Events: a `step` event per frame looked at (CenterContainerStep), the last with `done`; an `error` event on failure",
            Some(Message("CenterContainerRequest")),
            Media("text/event-stream"),
            post(container::center),
        ),
        operation(
            Get,
            "/v1/templates",
            "ListTemplates",
            None,
            Message("ListTemplatesResponse"),
            get(inspection::list_templates),
        ),
        operation(
            Post,
            "/v1/templates",
            "CreateTemplate",
            Some(Message("CreateTemplateRequest")),
            Message("CreateTemplateResponse"),
            post(inspection::create_template),
        ),
        operation(
            Get,
            "/v1/templates/{name}",
            "One template",
            None,
            Message("InspectionTemplate"),
            get(inspection::template),
        ),
        operation(
            Delete,
            "/v1/templates/{name}",
            "DeleteTemplate (refused while a task uses it)",
            None,
            Message("DeleteTemplateResponse"),
            delete(inspection::delete_template),
        ),
        operation(
            Get,
            "/v1/templates/{name}/image.png",
            "The template's image",
            None,
            PNG,
            get(inspection::template_png),
        ),
        operation(
            Get,
            "/v1/tasks",
            "ListTasks",
            None,
            Message("ListTasksResponse"),
            get(inspection::list_tasks),
        ),
        operation(
            Get,
            "/v1/tasks/{name}",
            "GetTask; query version=N",
            None,
            Message("GetTaskResponse"),
            get(inspection::task),
        ),
        operation(
            Put,
            "/v1/tasks/{name}",
            "PutTask: the body is the task document, TOML or JSON (content-type application/json)",
            Some(Media("application/toml")),
            Message("PutTaskResponse"),
            put(inspection::put_task),
        ),
        operation(
            Post,
            "/v1/tasks/{name}/activate",
            "ActivateTask: the body is an ActivateTaskRequest without `name`, e.g. {\"version\": 3}",
            Some(Message("ActivateTaskRequest")),
            Message("ActivateTaskResponse"),
            post(inspection::activate_task),
        ),
        operation(
            Delete,
            "/v1/tasks/{name}",
            "DeleteTask with all its versions and results",
            None,
            Message("DeleteTaskResponse"),
            delete(inspection::delete_task),
        ),
        operation(
            Get,
            "/v1/tasks/{name}/results",
            "ListInspectionResults; query limit, failed_only, before_id",
            None,
            Message("ListInspectionResultsResponse"),
            get(inspection::results),
        ),
        operation(
            Get,
            "/v1/tasks/{name}/monitor",
            "MonitorInspections as Server-Sent Events (a `result` event per inspection, an `error` event on failure); query camera, eye, max_rate_hz, max_results, on_trigger",
            None,
            Media("text/event-stream"),
            get(inspection::monitor),
        ),
        operation(
            Get,
            "/v1/results/{id}",
            "One kept inspection result",
            None,
            Message("InspectionRecord"),
            get(inspection::result),
        ),
        operation(
            Get,
            "/v1/results/{id}/thumbnail.jpg",
            "A kept result's picture",
            None,
            JPEG,
            get(inspection::result_thumbnail),
        ),
        operation(
            Post,
            "/v1/inspect/{task}",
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
            "The uncertainty curve I(i) with its minima; query camera, roi=X,Y,W,H, eye, width",
            None,
            Media("image/svg+xml"),
            get(vision::segment_svg),
        ),
        operation(
            Get,
            "/v1/debug/segment.png",
            "The ROI with boxes, classes and feature points; query as segment.svg",
            None,
            PNG,
            get(vision::segment_png),
        ),
        operation(
            Get,
            "/v1/debug/cameras/{id}/ground-truth",
            "GetGroundTruth of a synthetic camera",
            None,
            Message("GetGroundTruthResponse"),
            get(simulation::ground_truth),
        ),
        operation(
            Put,
            "/v1/debug/cameras/{id}/illumination",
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
