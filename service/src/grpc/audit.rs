//! AuditService over gRPC: the trail every change leaves, and its verification.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::audit_service_server::AuditService;
use tonic::{Request, Response, Status};

use crate::state::AppState;

#[derive(Debug, Clone)]
pub struct AuditGrpc {
    state: Arc<AppState>,
}

impl AuditGrpc {
    pub fn new(state: Arc<AppState>) -> Self {
        Self { state }
    }
}

#[tonic::async_trait]
impl AuditService for AuditGrpc {
    async fn list_audit_records(
        &self,
        request: Request<pb::ListAuditRecordsRequest>,
    ) -> Result<Response<pb::ListAuditRecordsResponse>, Status> {
        Ok(Response::new(
            crate::audit::list_audit_records(&self.state, request.get_ref()).await?,
        ))
    }

    async fn verify_audit(
        &self,
        _request: Request<pb::VerifyAuditRequest>,
    ) -> Result<Response<pb::VerifyAuditResponse>, Status> {
        Ok(Response::new(
            crate::audit::verify_audit(&self.state).await?,
        ))
    }
}
