//! InspectionService over gRPC: templates, task documents and inspections.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::inspection_service_server::InspectionService;
use tonic::{Request, Response, Status};
use tracing::instrument;

use crate::inspection;
use crate::state::AppState;

#[derive(Debug, Clone)]
pub struct InspectionGrpc {
    state: Arc<AppState>,
}

impl InspectionGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl InspectionService for InspectionGrpc {
    #[instrument(skip_all, fields(template = %request.get_ref().name))]
    async fn create_template(
        &self,
        request: Request<pb::CreateTemplateRequest>,
    ) -> Result<Response<pb::CreateTemplateResponse>, Status> {
        Ok(Response::new(
            inspection::create_template(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all)]
    async fn list_templates(
        &self,
        _request: Request<pb::ListTemplatesRequest>,
    ) -> Result<Response<pb::ListTemplatesResponse>, Status> {
        Ok(Response::new(inspection::list_templates(&self.state)))
    }

    #[instrument(skip_all, fields(template = %request.get_ref().name))]
    async fn get_template(
        &self,
        request: Request<pb::GetTemplateRequest>,
    ) -> Result<Response<pb::GetTemplateResponse>, Status> {
        Ok(Response::new(inspection::get_template(
            &self.state,
            request.get_ref(),
        )?))
    }

    #[instrument(skip_all, fields(template = %request.get_ref().name))]
    async fn delete_template(
        &self,
        request: Request<pb::DeleteTemplateRequest>,
    ) -> Result<Response<pb::DeleteTemplateResponse>, Status> {
        Ok(Response::new(
            inspection::delete_template(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all)]
    async fn put_task(
        &self,
        request: Request<pb::PutTaskRequest>,
    ) -> Result<Response<pb::PutTaskResponse>, Status> {
        Ok(Response::new(
            inspection::put_task(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().name, version = request.get_ref().version))]
    async fn activate_task(
        &self,
        request: Request<pb::ActivateTaskRequest>,
    ) -> Result<Response<pb::ActivateTaskResponse>, Status> {
        Ok(Response::new(
            inspection::activate_task(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task, image = %request.get_ref().name))]
    async fn put_golden_image(
        &self,
        request: Request<pb::PutGoldenImageRequest>,
    ) -> Result<Response<pb::PutGoldenImageResponse>, Status> {
        Ok(Response::new(
            inspection::put_golden_image(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task))]
    async fn list_golden_images(
        &self,
        request: Request<pb::ListGoldenImagesRequest>,
    ) -> Result<Response<pb::ListGoldenImagesResponse>, Status> {
        Ok(Response::new(
            inspection::list_golden_images(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task, image = %request.get_ref().name))]
    async fn delete_golden_image(
        &self,
        request: Request<pb::DeleteGoldenImageRequest>,
    ) -> Result<Response<pb::DeleteGoldenImageResponse>, Status> {
        Ok(Response::new(
            inspection::delete_golden_image(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().name))]
    async fn get_task(
        &self,
        request: Request<pb::GetTaskRequest>,
    ) -> Result<Response<pb::GetTaskResponse>, Status> {
        Ok(Response::new(
            inspection::get_task(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all)]
    async fn list_step_kinds(
        &self,
        _request: Request<pb::ListStepKindsRequest>,
    ) -> Result<Response<pb::ListStepKindsResponse>, Status> {
        Ok(Response::new(inspection::list_step_kinds()))
    }

    async fn list_tasks(
        &self,
        _request: Request<pb::ListTasksRequest>,
    ) -> Result<Response<pb::ListTasksResponse>, Status> {
        Ok(Response::new(inspection::list_tasks(&self.state).await?))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().name))]
    async fn delete_task(
        &self,
        request: Request<pb::DeleteTaskRequest>,
    ) -> Result<Response<pb::DeleteTaskResponse>, Status> {
        Ok(Response::new(
            inspection::delete_task(&self.state, request.get_ref()).await?,
        ))
    }

    type MonitorInspectionsStream = super::StatusStream<pb::InspectResponse>;

    #[instrument(skip_all, fields(task = %request.get_ref().task))]
    async fn monitor_inspections(
        &self,
        request: Request<pb::MonitorInspectionsRequest>,
    ) -> Result<Response<Self::MonitorInspectionsStream>, Status> {
        let receiver = inspection::monitor(self.state.clone(), request.get_ref()).await?;
        Ok(Response::new(super::status_stream(receiver)))
    }

    #[instrument(skip_all, fields(camera = %request.get_ref().camera_id))]
    async fn trigger(
        &self,
        request: Request<pb::TriggerRequest>,
    ) -> Result<Response<pb::TriggerResponse>, Status> {
        Ok(Response::new(
            inspection::trigger(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task))]
    async fn list_inspection_results(
        &self,
        request: Request<pb::ListInspectionResultsRequest>,
    ) -> Result<Response<pb::ListInspectionResultsResponse>, Status> {
        Ok(Response::new(
            inspection::list_inspection_results(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(result = request.get_ref().id))]
    async fn get_inspection_result(
        &self,
        request: Request<pb::GetInspectionResultRequest>,
    ) -> Result<Response<pb::GetInspectionResultResponse>, Status> {
        Ok(Response::new(
            inspection::get_inspection_result(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task))]
    async fn inspect(
        &self,
        request: Request<pb::InspectRequest>,
    ) -> Result<Response<pb::InspectResponse>, Status> {
        Ok(Response::new(
            inspection::inspect(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task))]
    async fn list_archived_results(
        &self,
        request: Request<pb::ListArchivedResultsRequest>,
    ) -> Result<Response<pb::ListArchivedResultsResponse>, Status> {
        Ok(Response::new(
            inspection::list_archived_results(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(result_id = request.get_ref().result_id, version = request.get_ref().version))]
    async fn replay_inspection(
        &self,
        request: Request<pb::ReplayInspectionRequest>,
    ) -> Result<Response<pb::ReplayInspectionResponse>, Status> {
        Ok(Response::new(
            inspection::replay_inspection(&self.state, request.get_ref()).await?,
        ))
    }

    #[instrument(skip_all, fields(task = %request.get_ref().task, up_to_id = request.get_ref().up_to_id))]
    async fn delete_archived_results(
        &self,
        request: Request<pb::DeleteArchivedResultsRequest>,
    ) -> Result<Response<pb::DeleteArchivedResultsResponse>, Status> {
        Ok(Response::new(
            inspection::delete_archived_results(&self.state, request.get_ref()).await?,
        ))
    }
}
