//! ContainerService: the World Model's containers, detecting and centring them.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::container_service_client::ContainerServiceClient;

rpcs! {
    containers: ContainerServiceClient;

    /// Registers a container of the World Model from a model image.
    unary create_container(request: pb::CreateContainerRequest) -> pb::CreateContainerResponse;
    unary list_containers() -> pb::ListContainersResponse = pb::ListContainersRequest {};
    /// One container with its model image.
    unary get_container(name: &str) -> pb::GetContainerResponse
        = pb::GetContainerRequest { name: name.into() };
    unary delete_container(name: &str) -> pb::DeleteContainerResponse
        = pb::DeleteContainerRequest { name: name.into() };
    /// Looks for a container's marker in a frame (with pose and box on a calibrated camera).
    unary detect_container(request: pb::DetectContainerRequest) -> pb::DetectContainerResponse;
    /// Turns the head until the container is centred: one message per step (the request
    /// bounds the steps).
    stream center_container(request: pb::CenterContainerRequest) -> pb::CenterContainerStep;
}
