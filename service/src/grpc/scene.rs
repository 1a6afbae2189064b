//! SceneService over gRPC: the World Model's objects in the base frame.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::scene_service_server::SceneService;
use tonic::{Request, Response, Status};

use crate::scene::requests;
use crate::state::AppState;

#[derive(Debug, Clone)]
pub struct SceneGrpc {
    state: Arc<AppState>,
}

impl SceneGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl SceneService for SceneGrpc {
    async fn get_scene(
        &self,
        _request: Request<pb::GetSceneRequest>,
    ) -> Result<Response<pb::GetSceneResponse>, Status> {
        Ok(Response::new(requests::get_scene(&self.state).await))
    }

    type WatchSceneStream = super::StatusStream<pb::SceneChange>;

    async fn watch_scene(
        &self,
        _request: Request<pb::WatchSceneRequest>,
    ) -> Result<Response<Self::WatchSceneStream>, Status> {
        let receiver = requests::watch_scene(self.state.clone())?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    async fn forget_object(
        &self,
        request: Request<pb::ForgetObjectRequest>,
    ) -> Result<Response<pb::ForgetObjectResponse>, Status> {
        Ok(Response::new(
            requests::forget_object(&self.state, request.get_ref()).await?,
        ))
    }

    async fn clear_scene(
        &self,
        _request: Request<pb::ClearSceneRequest>,
    ) -> Result<Response<pb::ClearSceneResponse>, Status> {
        Ok(Response::new(requests::clear_scene(&self.state).await?))
    }
}
