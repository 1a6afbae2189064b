//! SimulationService over gRPC: illumination control and ground truth of synthetic cameras.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::simulation_service_server::SimulationService;
use tonic::{Request, Response, Status};
use tracing::instrument;

use crate::state::AppState;

#[derive(Debug, Clone)]
pub struct SimulationGrpc {
    state: Arc<AppState>,
}

impl SimulationGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl SimulationService for SimulationGrpc {
    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn set_illumination(
        &self,
        request: Request<pb::SetIlluminationRequest>,
    ) -> Result<Response<pb::SetIlluminationResponse>, Status> {
        Ok(Response::new(
            crate::simulation::set_illumination(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn get_ground_truth(
        &self,
        request: Request<pb::GetGroundTruthRequest>,
    ) -> Result<Response<pb::GetGroundTruthResponse>, Status> {
        Ok(Response::new(
            crate::simulation::get_ground_truth(&self.state, request.get_ref()).await?,
        ))
    }
}
