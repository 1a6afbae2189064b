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
            crate::segmentation::segment::segment_and_recognize(&self.state, request.get_ref())
                .await?,
        ))
    }

    #[instrument(skip_all)]
    async fn reconstruct(
        &self,
        request: Request<pb::ReconstructRequest>,
    ) -> Result<Response<pb::ReconstructResponse>, Status> {
        Ok(Response::new(
            crate::stereo::reconstruct::reconstruct(&self.state, request.get_ref()).await?,
        ))
    }

    type TrackSegmentationStream = super::StatusStream<pb::TrackSegmentationResponse>;

    #[instrument(skip_all)]
    async fn track_segmentation(
        &self,
        request: Request<pb::TrackSegmentationRequest>,
    ) -> Result<Response<Self::TrackSegmentationStream>, Status> {
        let receiver = crate::segmentation::tracking::track_segmentation(
            self.state.clone(),
            request.get_ref(),
        )?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    #[instrument(skip_all)]
    async fn teach_object_class(
        &self,
        request: Request<pb::TeachObjectClassRequest>,
    ) -> Result<Response<pb::TeachObjectClassResponse>, Status> {
        Ok(Response::new(
            crate::segmentation::teaching::teach_object_class(&self.state, request.get_ref())
                .await?,
        ))
    }

    #[instrument(skip_all)]
    async fn list_object_examples(
        &self,
        _request: Request<pb::ListObjectExamplesRequest>,
    ) -> Result<Response<pb::ListObjectExamplesResponse>, Status> {
        Ok(Response::new(
            crate::segmentation::teaching::list_object_examples(&self.state),
        ))
    }

    #[instrument(skip_all)]
    async fn forget_object_example(
        &self,
        request: Request<pb::ForgetObjectExampleRequest>,
    ) -> Result<Response<pb::ForgetObjectExampleResponse>, Status> {
        Ok(Response::new(
            crate::segmentation::teaching::forget_object_example(&self.state, request.get_ref())
                .await?,
        ))
    }

    #[instrument(skip_all)]
    async fn define_roi(
        &self,
        request: Request<pb::DefineRoiRequest>,
    ) -> Result<Response<pb::DefineRoiResponse>, Status> {
        Ok(Response::new(
            crate::segmentation::roi::define_roi(&self.state, request.get_ref()).await?,
        ))
    }
}
