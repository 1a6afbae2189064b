//! AuditService: the trail of every change, and its verification.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::audit_service_client::AuditServiceClient;

rpcs! {
    audit: AuditServiceClient;

    /// Records oldest first, after `after_id`, at most `limit` (0: the server's page).
    unary list_audit_records(after_id: u64, limit: u32) -> pb::ListAuditRecordsResponse
        = pb::ListAuditRecordsRequest { after_id, limit };
    /// Whether the hash chain holds over every record, or the first that breaks it.
    unary verify_audit() -> pb::VerifyAuditResponse = pb::VerifyAuditRequest {};
}
