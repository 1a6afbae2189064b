//! VisionService over gRPC.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::vision_service_server::VisionService;
use tonic::{Request, Response, Status};
use tracing::instrument;

use crate::state::AppState;

#[derive(Debug, Clone)]
pub struct VisionGrpc {
    state: Arc<AppState>,
}

impl VisionGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl VisionService for VisionGrpc {
    #[instrument(skip_all)]
    async fn segment_and_recognize(
        &self,
        request: Request<pb::SegmentAndRecognizeRequest>,
    ) -> Result<Response<pb::SegmentAndRecognizeResponse>, Status> {
        Ok(Response::new(
            crate::segmentation::segment_and_recognize(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all)]
    async fn define_roi(
        &self,
        request: Request<pb::DefineRoiRequest>,
    ) -> Result<Response<pb::DefineRoiResponse>, Status> {
        Ok(Response::new(
            crate::segmentation::define_roi(&self.state, request.get_ref()).await?,
        ))
    }
}
