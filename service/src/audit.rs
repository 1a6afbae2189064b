//! The audit trail over the API: reading and verifying what the store writes with every
//! change (`store::audit`).

use rovis_proto::rovis::v1 as pb;

use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// Records per page when a request does not say.
const DEFAULT_PAGE: u32 = 100;
/// The most records one page holds.
const MAX_PAGE: u32 = 1000;

pub async fn list_audit_records(
    state: &AppState,
    request: &pb::ListAuditRecordsRequest,
) -> Result<pb::ListAuditRecordsResponse, ServiceError> {
    let limit = match request.limit {
        0 => DEFAULT_PAGE,
        limit if limit <= MAX_PAGE => limit,
        _ => {
            return Err(ServiceError::invalid(
                "limit",
                format!("must be at most {MAX_PAGE}; page on with after_id"),
            ));
        }
    };
    let after = i64::try_from(request.after_id)
        .map_err(|_| ServiceError::invalid("after_id", "is beyond any record id"))?;
    let records = state
        .store
        .run(move |connection| crate::store::audit::records(connection, after, limit))
        .await
        .map_err(ServiceError::from_store)?;
    Ok(convert::audit_page(&records))
}

pub async fn verify_audit(state: &AppState) -> Result<pb::VerifyAuditResponse, ServiceError> {
    let (checked, broken) = state
        .store
        .run(|connection| crate::store::audit::verify(connection))
        .await
        .map_err(ServiceError::from_store)?;
    if let Some(record) = &broken {
        tracing::error!(
            id = record.id,
            "the audit trail's chain breaks at this record"
        );
    }
    Ok(convert::audit_verified(checked, broken.as_ref()))
}
