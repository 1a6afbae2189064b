//! A typed async client for rovisd.
//!
//! ```no_run
//! # async fn example() -> Result<(), rovis_client::ClientError> {
//! let client = rovis_client::RovisClient::connect(rovis_client::ClientOptions::new("http://127.0.0.1:50051")).await?;
//! for camera in client.list_cameras().await?.cameras {
//!     println!("{} ({}x{})", camera.id, camera.width, camera.height);
//! }
//! # Ok(()) }
//! ```
//!
//! Every call carries the bearer token (when given) and the deadline as `grpc-timeout`;
//! server errors come back as [`ClientError::Status`] with any field violations decoded.

use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::camera_service_client::CameraServiceClient;
use rovis_proto::rovis::v1::container_service_client::ContainerServiceClient;
use rovis_proto::rovis::v1::inspection_service_client::InspectionServiceClient;
use rovis_proto::rovis::v1::simulation_service_client::SimulationServiceClient;
use rovis_proto::rovis::v1::vision_service_client::VisionServiceClient;
use tonic::Request;
use tonic::metadata::MetadataValue;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};
use tonic_types::StatusExt;

pub use rovis_proto::rovis::v1 as proto;

/// Default server, as documented for `--server` and ROVIS_SERVER.
pub const DEFAULT_SERVER: &str = "http://127.0.0.1:50051";
/// Matches the server's default message limit: a raw 14 MP frame fits.
const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;

/// How to reach a server.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    /// `http://host:port` or `https://host:port`.
    pub server: String,
    pub token: Option<String>,
    /// PEM CA certificate to trust for `https` (the system's web roots are trusted too).
    pub ca_certificate: Option<PathBuf>,
    /// This client's PEM certificate and key, for a server that requires client certificates
    /// (rovisd's `tls.client_ca_path`).
    pub client_certificate: Option<(PathBuf, PathBuf)>,
    /// Deadline of each call.
    pub timeout: Duration,
    /// The local address to connect from; `None` lets the system choose. A server that gives
    /// some clients priority (rovisd's `server.priority_clients`) knows them by this address.
    pub local_address: Option<std::net::IpAddr>,
}

impl ClientOptions {
    pub fn new(server: impl Into<String>) -> Self {
        Self {
            server: server.into(),
            token: None,
            ca_certificate: None,
            client_certificate: None,
            timeout: Duration::from_secs(30),
            local_address: None,
        }
    }
}

/// One field a server refused, from `google.rpc.BadRequest`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldViolation {
    pub field: String,
    pub description: String,
}

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("invalid server address '{server}': {reason}")]
    InvalidServer { server: String, reason: String },
    #[error(
        "cannot connect to {server}: {reason}. Is rovisd running there? (set --server or ROVIS_SERVER)"
    )]
    Connect { server: String, reason: String },
    #[error("{}", describe_status(*code, message, violations))]
    Status {
        code: tonic::Code,
        message: String,
        violations: Vec<FieldViolation>,
    },
    #[error("{0}")]
    Local(String),
}

fn describe_status(code: tonic::Code, message: &str, violations: &[FieldViolation]) -> String {
    let name = format!("{code:?}");
    let mut text = format!("{}: {message}", screaming_snake(&name));
    if code == tonic::Code::Unavailable && message.contains("transport") {
        text.push_str(" (is rovisd running?)");
    }
    if !violations.is_empty()
        && !violations
            .iter()
            .all(|violation| message.contains(&violation.description))
    {
        let details: Vec<String> = violations
            .iter()
            .map(|violation| format!("{}: {}", violation.field, violation.description))
            .collect();
        text.push_str(&format!(" [{}]", details.join("; ")));
    }
    text
}

/// "InvalidArgument" -> "INVALID_ARGUMENT", the names gRPC tools print.
fn screaming_snake(camel: &str) -> String {
    let mut out = String::new();
    for (index, character) in camel.chars().enumerate() {
        if character.is_uppercase() && index > 0 {
            out.push('_');
        }
        out.push(character.to_ascii_uppercase());
    }
    out
}

impl From<tonic::Status> for ClientError {
    fn from(status: tonic::Status) -> Self {
        let violations = status
            .get_details_bad_request()
            .map(|bad_request| {
                bad_request
                    .field_violations
                    .into_iter()
                    .map(|violation| FieldViolation {
                        field: violation.field,
                        description: violation.description,
                    })
                    .collect()
            })
            .unwrap_or_default();
        Self::Status {
            code: status.code(),
            message: status.message().to_owned(),
            violations,
        }
    }
}

impl ClientError {
    /// The gRPC code of a server error.
    pub fn code(&self) -> Option<tonic::Code> {
        match self {
            ClientError::Status { code, .. } => Some(*code),
            _ => None,
        }
    }
}

/// A connection to one rovisd. Cheap to clone; calls may run concurrently.
#[derive(Clone)]
pub struct RovisClient {
    channel: Channel,
    token: Option<MetadataValue<tonic::metadata::Ascii>>,
    timeout: Duration,
}

impl fmt::Debug for RovisClient {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        formatter
            .debug_struct("RovisClient")
            .field("timeout", &self.timeout)
            .field("token", &self.token.is_some())
            .finish()
    }
}

impl RovisClient {
    /// Connects (and fails fast if the server cannot be reached).
    pub async fn connect(options: ClientOptions) -> Result<Self, ClientError> {
        let invalid = |reason: String| ClientError::InvalidServer {
            server: options.server.clone(),
            reason,
        };
        let mut endpoint = Endpoint::from_shared(options.server.clone())
            .map_err(|error| invalid(error.to_string()))?
            .connect_timeout(Duration::from_secs(5))
            .timeout(options.timeout)
            .local_address(options.local_address);
        if options.server.starts_with("https://") {
            let mut tls = ClientTlsConfig::new().with_webpki_roots();
            if let Some(path) = &options.ca_certificate {
                let pem = std::fs::read(path).map_err(|error| {
                    ClientError::Local(format!(
                        "cannot read CA certificate {}: {error}",
                        path.display()
                    ))
                })?;
                tls = tls.ca_certificate(Certificate::from_pem(pem));
            }
            if let Some((cert, key)) = &options.client_certificate {
                let read = |path: &PathBuf, what: &str| {
                    std::fs::read(path).map_err(|error| {
                        ClientError::Local(format!(
                            "cannot read the client {what} {}: {error}",
                            path.display()
                        ))
                    })
                };
                tls = tls.identity(Identity::from_pem(
                    read(cert, "certificate")?,
                    read(key, "key")?,
                ));
            }
            endpoint = endpoint
                .tls_config(tls)
                .map_err(|error| invalid(error.to_string()))?;
        }
        let channel = endpoint
            .connect()
            .await
            .map_err(|error| ClientError::Connect {
                server: options.server.clone(),
                reason: source_chain(&error),
            })?;
        let token = options
            .token
            .as_deref()
            .map(|token| format!("Bearer {token}").parse())
            .transpose()
            .map_err(|_| {
                ClientError::Local("the token has characters that cannot go in a header".into())
            })?;
        Ok(Self {
            channel,
            token,
            timeout: options.timeout,
        })
    }

    fn request<T>(&self, message: T) -> Request<T> {
        let mut request = Request::new(message);
        request.set_timeout(self.timeout);
        if let Some(token) = &self.token {
            request
                .metadata_mut()
                .insert("authorization", token.clone());
        }
        request
    }

    fn cameras(&self) -> CameraServiceClient<Channel> {
        CameraServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    fn simulation(&self) -> SimulationServiceClient<Channel> {
        SimulationServiceClient::new(self.channel.clone())
    }

    fn vision(&self) -> VisionServiceClient<Channel> {
        VisionServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    fn containers(&self) -> ContainerServiceClient<Channel> {
        ContainerServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    /// Registers a container of the World Model from a model image.
    pub async fn create_container(
        &self,
        request: pb::CreateContainerRequest,
    ) -> Result<pb::CreateContainerResponse, ClientError> {
        Ok(self
            .containers()
            .create_container(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn list_containers(&self) -> Result<pb::ListContainersResponse, ClientError> {
        Ok(self
            .containers()
            .list_containers(self.request(pb::ListContainersRequest {}))
            .await?
            .into_inner())
    }

    /// One container with its model image.
    pub async fn get_container(&self, name: &str) -> Result<pb::GetContainerResponse, ClientError> {
        Ok(self
            .containers()
            .get_container(self.request(pb::GetContainerRequest { name: name.into() }))
            .await?
            .into_inner())
    }

    pub async fn delete_container(
        &self,
        name: &str,
    ) -> Result<pb::DeleteContainerResponse, ClientError> {
        Ok(self
            .containers()
            .delete_container(self.request(pb::DeleteContainerRequest { name: name.into() }))
            .await?
            .into_inner())
    }

    /// Looks for a container's marker in a frame (with pose and box on a calibrated camera).
    pub async fn detect_container(
        &self,
        request: pb::DetectContainerRequest,
    ) -> Result<pb::DetectContainerResponse, ClientError> {
        Ok(self
            .containers()
            .detect_container(self.request(request))
            .await?
            .into_inner())
    }

    /// Turns the head until the container is centred: one message per step; no overall
    /// deadline (the request bounds the steps).
    pub async fn center_container(
        &self,
        request: pb::CenterContainerRequest,
    ) -> Result<tonic::Streaming<pb::CenterContainerStep>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self
            .containers()
            .center_container(request)
            .await?
            .into_inner())
    }

    fn inspections(&self) -> InspectionServiceClient<Channel> {
        InspectionServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    /// Template selection: stores a rectangle of a frame as an inspection template.
    pub async fn create_template(
        &self,
        request: pb::CreateTemplateRequest,
    ) -> Result<pb::CreateTemplateResponse, ClientError> {
        Ok(self
            .inspections()
            .create_template(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn list_templates(&self) -> Result<pb::ListTemplatesResponse, ClientError> {
        Ok(self
            .inspections()
            .list_templates(self.request(pb::ListTemplatesRequest {}))
            .await?
            .into_inner())
    }

    pub async fn get_template(&self, name: &str) -> Result<pb::GetTemplateResponse, ClientError> {
        Ok(self
            .inspections()
            .get_template(self.request(pb::GetTemplateRequest { name: name.into() }))
            .await?
            .into_inner())
    }

    pub async fn delete_template(
        &self,
        name: &str,
    ) -> Result<pb::DeleteTemplateResponse, ClientError> {
        Ok(self
            .inspections()
            .delete_template(self.request(pb::DeleteTemplateRequest { name: name.into() }))
            .await?
            .into_inner())
    }

    /// Stores a task document (TOML or JSON) as the task's next version.
    pub async fn put_task(
        &self,
        request: pb::PutTaskRequest,
    ) -> Result<pb::PutTaskResponse, ClientError> {
        Ok(self
            .inspections()
            .put_task(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn get_task(
        &self,
        name: &str,
        version: u32,
    ) -> Result<pb::GetTaskResponse, ClientError> {
        Ok(self
            .inspections()
            .get_task(self.request(pb::GetTaskRequest {
                name: name.into(),
                version,
            }))
            .await?
            .into_inner())
    }

    pub async fn list_tasks(&self) -> Result<pb::ListTasksResponse, ClientError> {
        Ok(self
            .inspections()
            .list_tasks(self.request(pb::ListTasksRequest {}))
            .await?
            .into_inner())
    }

    pub async fn delete_task(&self, name: &str) -> Result<pb::DeleteTaskResponse, ClientError> {
        Ok(self
            .inspections()
            .delete_task(self.request(pb::DeleteTaskRequest { name: name.into() }))
            .await?
            .into_inner())
    }

    /// Online monitoring: an inspection result per inspected camera frame; no overall deadline.
    pub async fn monitor_inspections(
        &self,
        request: pb::MonitorInspectionsRequest,
    ) -> Result<tonic::Streaming<pb::InspectResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self
            .inspections()
            .monitor_inspections(request)
            .await?
            .into_inner())
    }

    /// A software trigger: the camera's monitors in trigger mode inspect its next frame.
    pub async fn trigger(
        &self,
        request: pb::TriggerRequest,
    ) -> Result<pb::TriggerResponse, ClientError> {
        Ok(self
            .inspections()
            .trigger(self.request(request))
            .await?
            .into_inner())
    }

    /// A task's kept results, newest first.
    pub async fn list_inspection_results(
        &self,
        request: pb::ListInspectionResultsRequest,
    ) -> Result<pb::ListInspectionResultsResponse, ClientError> {
        Ok(self
            .inspections()
            .list_inspection_results(self.request(request))
            .await?
            .into_inner())
    }

    /// One kept result with its thumbnail.
    pub async fn get_inspection_result(
        &self,
        id: u64,
    ) -> Result<pb::GetInspectionResultResponse, ClientError> {
        Ok(self
            .inspections()
            .get_inspection_result(self.request(pb::GetInspectionResultRequest { id }))
            .await?
            .into_inner())
    }

    /// Runs an inspection task on a frame or an uploaded image.
    pub async fn inspect(
        &self,
        request: pb::InspectRequest,
    ) -> Result<pb::InspectResponse, ClientError> {
        Ok(self
            .inspections()
            .inspect(self.request(request))
            .await?
            .into_inner())
    }

    /// ROVIS segmentation and recognition in a region of interest.
    pub async fn segment_and_recognize(
        &self,
        request: pb::SegmentAndRecognizeRequest,
    ) -> Result<pb::SegmentAndRecognizeResponse, ClientError> {
        Ok(self
            .vision()
            .segment_and_recognize(self.request(request))
            .await?
            .into_inner())
    }

    /// 3D objects from a stereo pair.
    pub async fn reconstruct(
        &self,
        request: pb::ReconstructRequest,
    ) -> Result<pb::ReconstructResponse, ClientError> {
        Ok(self
            .vision()
            .reconstruct(self.request(request))
            .await?
            .into_inner())
    }

    /// A region of interest from a click on the image.
    pub async fn define_roi(
        &self,
        request: pb::DefineRoiRequest,
    ) -> Result<pb::DefineRoiResponse, ClientError> {
        Ok(self
            .vision()
            .define_roi(self.request(request))
            .await?
            .into_inner())
    }

    /// The closed loop over a camera stream: one message per processed frame; no overall
    /// deadline.
    pub async fn track_segmentation(
        &self,
        request: pb::TrackSegmentationRequest,
    ) -> Result<tonic::Streaming<pb::TrackSegmentationResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self
            .vision()
            .track_segmentation(request)
            .await?
            .into_inner())
    }

    /// Adds (and persists) a reference example of an object class.
    pub async fn teach_object_class(
        &self,
        request: pb::TeachObjectClassRequest,
    ) -> Result<pb::TeachObjectClassResponse, ClientError> {
        Ok(self
            .vision()
            .teach_object_class(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn list_object_examples(
        &self,
    ) -> Result<pb::ListObjectExamplesResponse, ClientError> {
        Ok(self
            .vision()
            .list_object_examples(self.request(pb::ListObjectExamplesRequest {}))
            .await?
            .into_inner())
    }

    pub async fn forget_object_example(
        &self,
        id: u64,
    ) -> Result<pb::ForgetObjectExampleResponse, ClientError> {
        Ok(self
            .vision()
            .forget_object_example(self.request(pb::ForgetObjectExampleRequest { id }))
            .await?
            .into_inner())
    }

    /// grpc.health.v1 status of the whole server ("" service).
    pub async fn health(
        &self,
    ) -> Result<tonic_health::pb::health_check_response::ServingStatus, ClientError> {
        let mut client = tonic_health::pb::health_client::HealthClient::new(self.channel.clone());
        let response = client
            .check(self.request(tonic_health::pb::HealthCheckRequest {
                service: String::new(),
            }))
            .await?;
        Ok(response.into_inner().status())
    }

    pub async fn list_cameras(&self) -> Result<pb::ListCamerasResponse, ClientError> {
        Ok(self
            .cameras()
            .list_cameras(self.request(pb::ListCamerasRequest {}))
            .await?
            .into_inner())
    }

    pub async fn get_frame(&self, request: pb::GetFrameRequest) -> Result<pb::Frame, ClientError> {
        let response = self
            .cameras()
            .get_frame(self.request(request))
            .await?
            .into_inner();
        response
            .frame
            .ok_or_else(|| ClientError::Local("the server sent no frame".into()))
    }

    /// Frames as the server sends them; the stream has no overall deadline.
    pub async fn stream_frames(
        &self,
        request: pb::StreamFramesRequest,
    ) -> Result<tonic::Streaming<pb::StreamFramesResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self.cameras().stream_frames(request).await?.into_inner())
    }

    /// Stereo calibration from chessboard pairs: a verdict per pair, then the result; no
    /// overall deadline (capturing takes as long as the pairs take).
    pub async fn calibrate(
        &self,
        request: pb::CalibrateRequest,
    ) -> Result<tonic::Streaming<pb::CalibrateResponse>, ClientError> {
        let mut request = self.request(request);
        request.metadata_mut().remove("grpc-timeout");
        Ok(self.cameras().calibrate(request).await?.into_inner())
    }

    /// The camera's calibration in protobuf terms and as OpenCV YAML files.
    pub async fn get_calibration(
        &self,
        camera_id: &str,
    ) -> Result<pb::GetCalibrationResponse, ClientError> {
        let response = self
            .cameras()
            .get_calibration(self.request(pb::GetCalibrationRequest {
                camera_id: camera_id.into(),
            }))
            .await?
            .into_inner();
        if response.calibration.is_none() {
            return Err(ClientError::Local("the server sent no calibration".into()));
        }
        Ok(response)
    }

    pub async fn get_pan_tilt(
        &self,
        camera_id: &str,
    ) -> Result<pb::GetPanTiltResponse, ClientError> {
        Ok(self
            .cameras()
            .get_pan_tilt(self.request(pb::GetPanTiltRequest {
                camera_id: camera_id.into(),
            }))
            .await?
            .into_inner())
    }

    pub async fn set_pan_tilt(
        &self,
        camera_id: &str,
        pan_deg: f64,
        tilt_deg: f64,
    ) -> Result<pb::SetPanTiltResponse, ClientError> {
        let request = pb::SetPanTiltRequest {
            camera_id: camera_id.into(),
            pose: Some(pb::PanTiltPose { pan_deg, tilt_deg }),
        };
        Ok(self
            .cameras()
            .set_pan_tilt(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn set_illumination(
        &self,
        camera_id: &str,
        illuminance_lux: f64,
        color_temperature_k: f64,
    ) -> Result<pb::SetIlluminationResponse, ClientError> {
        let request = pb::SetIlluminationRequest {
            camera_id: camera_id.into(),
            illumination: Some(pb::Illumination {
                illuminance_lux,
                color_temperature_k,
            }),
        };
        Ok(self
            .simulation()
            .set_illumination(self.request(request))
            .await?
            .into_inner())
    }

    pub async fn ground_truth(
        &self,
        camera_id: &str,
    ) -> Result<pb::GetGroundTruthResponse, ClientError> {
        Ok(self
            .simulation()
            .get_ground_truth(self.request(pb::GetGroundTruthRequest {
                camera_id: camera_id.into(),
            }))
            .await?
            .into_inner())
    }
}

/// An error and its causes on one line: transport errors hide the useful part in the source.
fn source_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_print_like_grpc_tools_with_violations() {
        let error = ClientError::Status {
            code: tonic::Code::InvalidArgument,
            message: "invalid request".into(),
            violations: vec![FieldViolation {
                field: "pose.pan_deg".into(),
                description: "out of range".into(),
            }],
        };
        assert_eq!(
            error.to_string(),
            "INVALID_ARGUMENT: invalid request [pose.pan_deg: out of range]"
        );
    }
}
