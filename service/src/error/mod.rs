//! The service's errors and their one mapping to gRPC, HTTP and OPC UA status codes.
//!
//! Every error is classified once into an [`ErrorCode`]; `grpc_code` and `http_status` are
//! derived from that class, so the two protocols can never disagree. The matches have no
//! catch-all arm on purpose: a new variant is a compile error until it is classified.

use axum::response::{IntoResponse, Response};
use serde::Serialize;
use tonic_types::{ErrorDetails, StatusExt};

use rovis_vision::VisionError;

mod code;
pub use code::ErrorCode;

/// A problem the vision crate found in a task, at its field's path.
impl From<rovis_vision::inspect::Violation> for FieldViolation {
    fn from(violation: rovis_vision::inspect::Violation) -> Self {
        Self {
            field: violation.path,
            description: violation.message,
        }
    }
}

/// A problem with one field of a request, reported as a `google.rpc.BadRequest` field violation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FieldViolation {
    /// The field's path in the request, proto field names joined by dots ("pose.pan_deg").
    pub field: String,
    pub description: String,
}

#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error("unknown camera '{id}'; known cameras: {}", known.join(", "))]
    UnknownCamera { id: String, known: Vec<String> },
    #[error("{}", describe(violations))]
    InvalidArgument { violations: Vec<FieldViolation> },
    #[error("camera '{id}' is unavailable: {reason}")]
    CameraUnavailable { id: String, reason: String },
    #[error("camera '{id}' has no calibration; calibrate it or configure a calibration file")]
    NoCalibration { id: String },
    #[error("camera '{id}' has no pan-tilt head")]
    NoPanTilt { id: String },
    #[error("camera '{id}' is not a synthetic camera; only synthetic cameras have {what}")]
    NotSynthetic { id: String, what: &'static str },
    #[error("camera '{id}' is not a GenICam camera; only [cameras.genicam] cameras have features")]
    NoFeatures { id: String },
    #[error(
        "camera '{id}' is triggered by its input line {line}: each frame the line exposes is a part for the trigger-mode monitors, so there is nothing to fire; Trigger fires cameras with trigger = \"software\" (or none)"
    )]
    LineTriggered { id: String, line: String },
    #[error(
        "nothing object-like at ({u:.1}, {v:.1}): the pixel is grey or dark, or its region runs off the image; click on the object itself"
    )]
    NothingAtClick { u: f64, v: f64 },
    #[error(
        "the container's box is not in view of camera '{camera}'; turn the pan-tilt head towards it or check the box's pose"
    )]
    ContainerOutOfView { camera: String },
    #[error("camera '{id}' is synthetic: its calibration is exact and cannot be replaced")]
    ExactCalibration { id: String },
    #[error(
        "only {usable} of {total} pairs show the whole chessboard in both views; at least 3 are needed (check --pattern: it counts inner corners)"
    )]
    TooFewPairs { usable: usize, total: usize },
    #[error("nothing to teach: {reason}")]
    NothingToTeach { reason: String },
    #[error("no taught object example has id {id}; ListObjectExamples shows them")]
    UnknownExample { id: u64 },
    #[error("unknown container '{name}'; known containers: {}", if known.is_empty() { "none (CreateContainer adds one)".to_owned() } else { known.join(", ") })]
    UnknownContainer { name: String, known: Vec<String> },
    #[error(
        "container '{container}' is not seen by camera '{camera}': {reason}; turn the head towards it (CenterContainer) or check the light"
    )]
    ContainerNotSeen {
        container: String,
        camera: String,
        reason: String,
    },
    #[error("a container named '{name}' exists already; delete it first or choose another name")]
    ContainerExists { name: String },
    #[error("container '{name}' is {origin}; it cannot be deleted through the API")]
    ContainerReadOnly { name: String, origin: &'static str },
    #[error("unknown template '{name}'; known templates: {}", if known.is_empty() { "none (CreateTemplate adds one)".to_owned() } else { known.join(", ") })]
    UnknownTemplate { name: String, known: Vec<String> },
    #[error("a template named '{name}' exists already; delete it first or choose another name")]
    TemplateExists { name: String },
    #[error("rovisd holds {limit} {what}, its limit ({key}); delete one first, or raise the limit")]
    QuotaReached {
        what: &'static str,
        limit: usize,
        key: &'static str,
    },
    #[error(
        "template '{name}' is used by task '{task}' (kept versions {}): each kept version keeps running as it was written, so delete the task, or store versions without the template and activate one until those are pruned (inspection.task_versions_kept)",
        versions.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
    )]
    TemplateInUse {
        name: String,
        task: String,
        versions: Vec<u32>,
    },
    #[error(
        "task '{task}' version {version} was stored against template '{template}' with sha256 {pinned}, but {}: a version runs only with the templates it was checked with; restore that template, or store (and activate) a new version against the one there is",
        now.as_ref().map_or("no template of that name is stored now".to_owned(), |now| format!("the stored one has sha256 {now}"))
    )]
    TemplateChanged {
        task: String,
        version: u32,
        template: String,
        pinned: String,
        now: Option<String>,
    },
    #[error("{}", if *version == 0 { format!("unknown task '{name}'; ListTasks shows the tasks") } else { format!("task '{name}' has no version {version}; GetTask lists the versions it keeps") })]
    UnknownTask { name: String, version: u32 },
    #[error("task '{task}' has no golden image '{name}'; ListGoldenImages lists its golden set")]
    UnknownGoldenImage { task: String, name: String },
    /// The gate judged the version over its golden set and refuses it: each problem image as
    /// a violation (`golden/NAME`), the report with ActivateTask's dry_run.
    #[error(
        "the gate refuses task '{task}' version {version}: {summary}; see each image below (ActivateTask with dry_run gives the whole report), fix the task or its golden set, or force it as admin with a reason"
    )]
    GateRefused {
        task: String,
        version: u32,
        summary: String,
        problems: Vec<FieldViolation>,
    },
    #[error("task '{name}' was deleted, so its monitor ended; monitor another task")]
    TaskDeleted { name: String },
    #[error("no kept inspection result has id {id}; ListInspectionResults shows a task's")]
    UnknownResult { id: u64 },
    #[error(
        "the scene has no object '{id}' (it was removed, or never seen); GetScene lists the objects it has"
    )]
    UnknownSceneObject { id: String },
    #[error(
        "result {id} is not in the replay archive (its task's [archive] policy did not keep it, or the archive's quota evicted it); ListArchivedResults shows what is"
    )]
    UnknownArchivedResult { id: u64 },
    #[error(
        "the archived frame of result {id} is lost: {reason}; the record is listed but cannot be replayed (DeleteArchivedResults removes it)"
    )]
    ArchivedFrameLost { id: u64, reason: String },
    #[error(
        "the monitor of camera '{camera}' fell {missed} triggers behind (inspections take longer than parts come); those parts were not inspected: monitor again, and raise cpu_workers or trigger less often"
    )]
    TriggersMissed { camera: String, missed: u64 },
    #[error(
        "no route {method} {path}; GET /v1/openapi.json lists the HTTP API (docs/reference/http.md)"
    )]
    NoRoute { method: String, path: String },
    #[error("the web HMI has no file '{name}'; open / for the page")]
    UnknownPageFile { name: String },
    #[error("the server is at its limit of {limit} concurrent requests; retry with backoff")]
    Overloaded { limit: u32 },
    #[error(
        "camera '{camera}': its pan-tilt head is held by {holder}; wait until it ends or cancel it"
    )]
    HeadBusy { camera: String, holder: String },
    #[error(
        "the server has {limit} streams open, its limit (server.max_streams); close one or retry later"
    )]
    TooManyStreams { limit: u32 },
    #[error(
        "this client has {limit} streams and live views open, its limit \
         (server.max_streams_per_client); close one or retry later"
    )]
    TooManyClientStreams { limit: u32 },
    #[error(
        "the server is too busy to answer within this request's deadline: the queued work needs \
         about {needed_ms} ms and {left_ms} ms are left; retry with backoff or a longer deadline"
    )]
    DeadlineUnreachable { needed_ms: u64, left_ms: u64 },
    #[error("the request's deadline passed: {0}")]
    DeadlineExceeded(String),
    #[error("missing or wrong bearer token; send 'authorization: Bearer <token>'")]
    Unauthenticated,
    /// The caller is known, but its role may not make this call.
    #[error(
        "{operation} needs the {needed} role and {who} has {role}: call with a token (or a certificate, or an OPC UA user) whose role is {needed} or above"
    )]
    PermissionDenied {
        operation: String,
        needed: &'static str,
        who: String,
        role: &'static str,
    },
    /// A browser request from a page rovisd does not serve (cross-site request forgery, DNS
    /// rebinding): refused whatever it asks.
    #[error(
        "{header} '{value}' is not allowed: rovisd answers browsers on its own address only (add the name to server.allowed_hosts)"
    )]
    ForeignOrigin { header: &'static str, value: String },
    #[error(
        "rovisd's data directory is full, so nothing was stored: free space on the disk that holds storage.data_dir, or delete stored results, templates or containers"
    )]
    StorageFull,
    /// A bug or a broken dependency: clients get a generic message, the log gets this one.
    #[error("internal error: {0}")]
    Internal(String),
}

fn describe(violations: &[FieldViolation]) -> String {
    violations
        .iter()
        .map(|violation| format!("{}: {}", violation.field, violation.description))
        .collect::<Vec<_>>()
        .join("; ")
}

/// The generic text clients see for internal errors; the real one is only logged.
const INTERNAL_MESSAGE: &str = "internal error; the server log has the details";

impl ServiceError {
    pub fn invalid(field: impl Into<String>, description: impl Into<String>) -> Self {
        Self::InvalidArgument {
            violations: vec![FieldViolation {
                field: field.into(),
                description: description.into(),
            }],
        }
    }

    pub fn code(&self) -> ErrorCode {
        match self {
            ServiceError::UnknownCamera { .. } => ErrorCode::NotFound,
            ServiceError::InvalidArgument { .. } => ErrorCode::InvalidArgument,
            ServiceError::CameraUnavailable { .. } => ErrorCode::Unavailable,
            ServiceError::NoCalibration { .. } => ErrorCode::FailedPrecondition,
            ServiceError::NoPanTilt { .. } => ErrorCode::FailedPrecondition,
            ServiceError::NotSynthetic { .. } => ErrorCode::FailedPrecondition,
            ServiceError::NoFeatures { .. } => ErrorCode::FailedPrecondition,
            ServiceError::LineTriggered { .. } => ErrorCode::FailedPrecondition,
            ServiceError::NoRoute { .. } => ErrorCode::NotFound,
            ServiceError::UnknownPageFile { .. } => ErrorCode::NotFound,
            ServiceError::NothingAtClick { .. } => ErrorCode::NotFound,
            ServiceError::NothingToTeach { .. } => ErrorCode::NotFound,
            ServiceError::ExactCalibration { .. } => ErrorCode::FailedPrecondition,
            ServiceError::TooFewPairs { .. } => ErrorCode::FailedPrecondition,
            ServiceError::ContainerOutOfView { .. } => ErrorCode::NotFound,
            ServiceError::UnknownExample { .. } => ErrorCode::NotFound,
            ServiceError::UnknownContainer { .. } => ErrorCode::NotFound,
            ServiceError::UnknownTemplate { .. } => ErrorCode::NotFound,
            ServiceError::UnknownTask { .. } => ErrorCode::NotFound,
            ServiceError::UnknownGoldenImage { .. } => ErrorCode::NotFound,
            ServiceError::GateRefused { .. } => ErrorCode::FailedPrecondition,
            ServiceError::UnknownResult { .. } => ErrorCode::NotFound,
            ServiceError::UnknownSceneObject { .. } => ErrorCode::NotFound,
            ServiceError::UnknownArchivedResult { .. } => ErrorCode::NotFound,
            ServiceError::ArchivedFrameLost { .. } => ErrorCode::DataLoss,
            ServiceError::TaskDeleted { .. } => ErrorCode::NotFound,
            ServiceError::TriggersMissed { .. } => ErrorCode::ResourceExhausted,
            ServiceError::TemplateExists { .. } => ErrorCode::AlreadyExists,
            ServiceError::TemplateInUse { .. } => ErrorCode::FailedPrecondition,
            ServiceError::TemplateChanged { .. } => ErrorCode::FailedPrecondition,
            // Not RESOURCE_EXHAUSTED: that tells HTTP clients to retry (503), and waiting does
            // not free a quota; deleting does.
            ServiceError::QuotaReached { .. } => ErrorCode::FailedPrecondition,
            ServiceError::ContainerNotSeen { .. } => ErrorCode::NotFound,
            ServiceError::ContainerExists { .. } => ErrorCode::AlreadyExists,
            ServiceError::ContainerReadOnly { .. } => ErrorCode::FailedPrecondition,
            ServiceError::Overloaded { .. } => ErrorCode::ResourceExhausted,
            ServiceError::TooManyStreams { .. } => ErrorCode::ResourceExhausted,
            ServiceError::TooManyClientStreams { .. } => ErrorCode::ResourceExhausted,
            ServiceError::DeadlineUnreachable { .. } => ErrorCode::ResourceExhausted,
            ServiceError::HeadBusy { .. } => ErrorCode::FailedPrecondition,
            ServiceError::DeadlineExceeded(_) => ErrorCode::DeadlineExceeded,
            ServiceError::Unauthenticated => ErrorCode::Unauthenticated,
            ServiceError::PermissionDenied { .. } => ErrorCode::PermissionDenied,
            ServiceError::ForeignOrigin { .. } => ErrorCode::PermissionDenied,
            ServiceError::StorageFull => ErrorCode::StorageFull,
            ServiceError::Internal(_) => ErrorCode::Internal,
        }
    }

    /// The message a client may see.
    pub fn public_message(&self) -> String {
        match self.code() {
            ErrorCode::Internal => {
                tracing::error!(error = %self, "internal error");
                INTERNAL_MESSAGE.to_owned()
            }
            _ => self.to_string(),
        }
    }

    fn violations(&self) -> &[FieldViolation] {
        match self {
            ServiceError::InvalidArgument { violations }
            | ServiceError::GateRefused {
                problems: violations,
                ..
            } => violations,
            _ => &[],
        }
    }

    /// The gRPC status, with `google.rpc.BadRequest` details for invalid arguments and
    /// `google.rpc.PreconditionFailure` details for a gate's refusal.
    pub fn to_status(&self) -> tonic::Status {
        let code = self.code().grpc_code();
        let message = self.public_message();
        let violations = self.violations();
        if violations.is_empty() {
            return tonic::Status::new(code, message);
        }
        let mut details = ErrorDetails::new();
        let gate = matches!(self, ServiceError::GateRefused { .. });
        for violation in violations {
            if gate {
                details.add_precondition_failure_violation(
                    "GOLDEN_SET",
                    violation.field.clone(),
                    violation.description.clone(),
                );
            } else {
                details.add_bad_request_violation(
                    violation.field.clone(),
                    violation.description.clone(),
                );
            }
        }
        tonic::Status::with_error_details(code, message, details)
    }

    /// A database failure: a full disk is said as such (the operator can act on it); of any
    /// other the client learns only that it happened, and the log has the cause.
    pub fn from_store(error: crate::store::StoreError) -> Self {
        if error.is_full() {
            tracing::warn!(%error, "the data directory is full");
            return Self::StorageFull;
        }
        Self::Internal(error.to_string())
    }

    /// A vision-layer refusal of one request field's value (`field`, never empty): the
    /// parameter names the vision layer reports are nested under it (`field.name`).
    pub fn from_vision(error: VisionError, field: &str) -> Self {
        Self::attribute_vision(error, field, field)
    }

    /// A vision-layer refusal of a pipeline call whose parameters are the request's top-level
    /// fields (`width`, `s_min`, `roi`, `click`, ...): each parameter is named as it is, and a
    /// refused image is attributed to `image_field`, the field that carried it.
    pub fn from_vision_params(error: VisionError, image_field: &str) -> Self {
        Self::attribute_vision(error, "", image_field)
    }

    /// A vision-layer failure on the server's own data (a camera frame, an overlay, a render):
    /// not the client's doing, so INTERNAL with what was being done.
    pub fn vision_failure(error: VisionError, doing: &str) -> Self {
        Self::Internal(format!("{doing}: {error}"))
    }

    fn attribute_vision(error: VisionError, prefix: &str, image_field: &str) -> Self {
        let nested = |name: &str| {
            if prefix.is_empty() {
                name.to_owned()
            } else {
                format!("{prefix}.{name}")
            }
        };
        match error {
            VisionError::ParameterOutOfRange {
                name,
                value,
                allowed,
            } => Self::invalid(nested(name), format!("{value} is out of range: {allowed}")),
            error @ VisionError::ClickOutside { .. } => Self::invalid("click", error.to_string()),
            error @ VisionError::RoiOutOfBounds { .. } => {
                Self::invalid(nested("roi"), error.to_string())
            }
            VisionError::UnsupportedImage { reason } => Self::invalid(image_field, reason),
            error @ (VisionError::TooFewModelFeatures { .. }
            | VisionError::TemplateTooLarge { .. }
            | VisionError::SearchOutsideImage { .. }) => {
                Self::invalid(image_field, error.to_string())
            }
            VisionError::InvalidSample { index, reason } => {
                Self::invalid(nested(&format!("samples[{index}]")), reason)
            }
            error @ VisionError::DegenerateSamples { .. } => {
                Self::invalid(nested("samples"), error.to_string())
            }
            // The caller is gone (or its deadline passed): the work was stopped for it.
            VisionError::Cancelled => {
                Self::DeadlineExceeded("the work was stopped: its caller no longer waits".into())
            }
            VisionError::OpenCv(error) => Self::Internal(format!("opencv: {error}")),
        }
    }
}

impl From<ServiceError> for tonic::Status {
    fn from(error: ServiceError) -> Self {
        error.to_status()
    }
}

/// The JSON error body of the HTTP API: the same code names as gRPC, and the field violations.
#[derive(Debug, Serialize)]
struct ErrorBody<'a> {
    code: String,
    message: String,
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    violations: &'a [FieldViolation],
}

impl ServiceError {
    fn body(&self) -> ErrorBody<'_> {
        ErrorBody {
            code: self.code().name().to_owned(),
            message: self.public_message(),
            violations: self.violations(),
        }
    }

    /// The HTTP error body as JSON text, for errors inside a stream (an SSE `error` event).
    pub fn body_json(&self) -> String {
        serde_json::to_string(&self.body())
            .unwrap_or_else(|_| format!(r#"{{"code": "{}"}}"#, self.code().name()))
    }
}

impl IntoResponse for ServiceError {
    /// The status and the JSON body; an answer of a server at a limit (503 RESOURCE_EXHAUSTED)
    /// says when to come back, as HTTP clients and proxies expect.
    fn into_response(self) -> Response {
        let code = self.code();
        let mut response = (code.http_status(), axum::Json(self.body())).into_response();
        if code == ErrorCode::ResourceExhausted {
            response.headers_mut().insert(
                http::header::RETRY_AFTER,
                http::HeaderValue::from_static("1"),
            );
        }
        response
    }
}

#[cfg(test)]
mod tests;
