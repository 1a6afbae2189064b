//! ContainerService: the World Model's containers, detecting and centring them.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::container_service_client::ContainerServiceClient;
use tonic::transport::Channel;

use crate::{ClientError, MAX_MESSAGE_BYTES, RovisClient};

impl RovisClient {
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
}
