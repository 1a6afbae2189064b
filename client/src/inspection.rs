//! InspectionService: templates, tasks, inspections, monitoring, triggers, history.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::inspection_service_client::InspectionServiceClient;
use tonic::transport::Channel;

use crate::{ClientError, MAX_MESSAGE_BYTES, RovisClient};

impl RovisClient {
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
}
