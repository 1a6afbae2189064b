//! gRPC adapters: translate protobuf requests, call the service, translate back.

mod audit;
mod camera;
mod container;
mod decode_refusal;
mod inspection;
mod scene;

pub use camera::CameraGrpc as CameraGrpcService;
#[cfg(feature = "sim")]
mod simulation;
mod vision;

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use tonic::service::Routes;

use crate::error::ServiceError;
use crate::state::AppState;
use decode_refusal::DecodeErrorsRefused;

/// Every gRPC service rovisd serves: AuditService, CameraService, VisionService, ContainerService, InspectionService, SceneService, SimulationService (when debug endpoints
/// are on), grpc.health.v1, and reflection (v1 and v1alpha, for grpcurl and grpcio tools).
pub fn routes(
    state: Arc<AppState>,
) -> Result<(Routes, tonic_health::server::HealthReporter), ServiceError> {
    let limit = state.config.server.max_message_bytes as usize;
    // Health and reflection carry names, never images: tonic's own codec, held to the limit
    // of the contract's requests without images, its decode failures refused as the guarded
    // codec refuses them.
    let small = rovis_proto::guard::SMALL_REQUEST_BYTES.min(limit);
    let (health_reporter, health_service) = tonic_health::server::health_reporter();
    let health_service = health_service.max_decoding_message_size(small);
    let reflection_error = |error: tonic_reflection::server::Error| {
        ServiceError::Internal(format!("reflection: {error}"))
    };
    let reflection_v1 = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(rovis_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()
        .map_err(reflection_error)?
        .max_decoding_message_size(small);
    let reflection_v1alpha = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(rovis_proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1alpha()
        .map_err(reflection_error)?
        .max_decoding_message_size(small);
    let camera =
        pb::camera_service_server::CameraServiceServer::new(camera::CameraGrpc::new(state.clone()))
            .max_decoding_message_size(limit)
            .max_encoding_message_size(limit);
    let vision =
        pb::vision_service_server::VisionServiceServer::new(vision::VisionGrpc::new(state.clone()))
            .max_decoding_message_size(limit)
            .max_encoding_message_size(limit);
    let containers = pb::container_service_server::ContainerServiceServer::new(
        container::ContainerGrpc::new(state.clone()),
    )
    .max_decoding_message_size(limit)
    .max_encoding_message_size(limit);
    let inspections = pb::inspection_service_server::InspectionServiceServer::new(
        inspection::InspectionGrpc::new(state.clone()),
    )
    .max_decoding_message_size(limit)
    .max_encoding_message_size(limit);
    // Listings of a few hundred short records: the small limit both ways in.
    let audit =
        pb::audit_service_server::AuditServiceServer::new(audit::AuditGrpc::new(state.clone()))
            .max_decoding_message_size(small);
    let scene =
        pb::scene_service_server::SceneServiceServer::new(scene::SceneGrpc::new(state.clone()))
            .max_decoding_message_size(small)
            .max_encoding_message_size(limit);
    let mut builder = Routes::builder();
    builder
        .add_service(audit)
        .add_service(DecodeErrorsRefused(health_service))
        .add_service(DecodeErrorsRefused(reflection_v1))
        .add_service(DecodeErrorsRefused(reflection_v1alpha))
        .add_service(camera)
        .add_service(containers)
        .add_service(inspections)
        .add_service(scene)
        .add_service(vision);
    #[cfg(feature = "sim")]
    if state.config.server.debug_endpoints {
        let simulation = pb::simulation_service_server::SimulationServiceServer::new(
            simulation::SimulationGrpc::new(state.clone()),
        )
        .max_decoding_message_size(limit)
        .max_encoding_message_size(limit);
        builder.add_service(simulation);
    }
    Ok((builder.routes(), health_reporter))
}

/// A server stream of a service function as tonic sends it: every error through the one error
/// table (the HTTP adapter sends the same items as Server-Sent Events).
pub type StatusStream<M> = futures::stream::Map<
    tokio_stream::wrappers::ReceiverStream<Result<M, ServiceError>>,
    fn(Result<M, ServiceError>) -> Result<M, tonic::Status>,
>;

pub fn status_stream<M>(
    receiver: tokio::sync::mpsc::Receiver<Result<M, ServiceError>>,
) -> StatusStream<M> {
    use futures::StreamExt;
    let to_status: fn(Result<M, ServiceError>) -> Result<M, tonic::Status> =
        |item| item.map_err(tonic::Status::from);
    tokio_stream::wrappers::ReceiverStream::new(receiver).map(to_status)
}
