//! The HTTP operations of AuditService (`mod.rs` joins every table).

use super::*;
use crate::http::audit;

pub(super) fn operations() -> Vec<Operation> {
    vec![
        operation(
            Get,
            "/v1/audit",
            As("ListAuditRecords"),
            "ListAuditRecords: the audit trail, oldest first; query after_id, limit (default 100, at most 1000)",
            None,
            Message("ListAuditRecordsResponse"),
            get(audit::records),
        ),
        operation(
            Get,
            "/v1/audit/verify",
            As("VerifyAudit"),
            "VerifyAudit: whether the audit trail's hash chain holds, or its first broken record",
            None,
            Message("VerifyAuditResponse"),
            get(audit::verify),
        ),
    ]
}
