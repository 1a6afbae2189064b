//! ContainerService over gRPC: the World Model's containers, their detection and the pan-tilt
//! feedback that centres them.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::container_service_server::ContainerService;
use tonic::{Request, Response, Status};
use tracing::instrument;

use crate::containers::{detect, manage};
use crate::state::AppState;

#[derive(Debug, Clone)]
pub struct ContainerGrpc {
    state: Arc<AppState>,
}

impl ContainerGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl ContainerService for ContainerGrpc {
    #[instrument(skip_all, fields(container = %request.get_ref().name))]
    async fn create_container(
        &self,
        request: Request<pb::CreateContainerRequest>,
    ) -> Result<Response<pb::CreateContainerResponse>, Status> {
        Ok(Response::new(
            manage::create_container(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all)]
    async fn list_containers(
        &self,
        _request: Request<pb::ListContainersRequest>,
    ) -> Result<Response<pb::ListContainersResponse>, Status> {
        Ok(Response::new(manage::list_containers(&self.state)))
    }

    #[instrument(skip_all, fields(container = %request.get_ref().name))]
    async fn get_container(
        &self,
        request: Request<pb::GetContainerRequest>,
    ) -> Result<Response<pb::GetContainerResponse>, Status> {
        Ok(Response::new(manage::get_container(
            &self.state,
            request.get_ref(),
        )?))
    }

    #[instrument(skip_all, fields(container = %request.get_ref().name))]
    async fn delete_container(
        &self,
        request: Request<pb::DeleteContainerRequest>,
    ) -> Result<Response<pb::DeleteContainerResponse>, Status> {
        Ok(Response::new(
            manage::delete_container(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(container = %request.get_ref().container))]
    async fn detect_container(
        &self,
        request: Request<pb::DetectContainerRequest>,
    ) -> Result<Response<pb::DetectContainerResponse>, Status> {
        Ok(Response::new(
            detect::detect_container(&self.state, request.get_ref()).await?,
        ))
    }

    type CenterContainerStream = super::StatusStream<pb::CenterContainerStep>;

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id, container = %request.get_ref().container))]
    async fn center_container(
        &self,
        request: Request<pb::CenterContainerRequest>,
    ) -> Result<Response<Self::CenterContainerStream>, Status> {
        let receiver =
            crate::containers::centering::center_container(self.state.clone(), request.get_ref())?;
        Ok(Response::new(super::status_stream(receiver)))
    }
}
