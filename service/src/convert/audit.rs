//! audit.proto: the trail's records as the API sends them.

use rovis_proto::rovis::v1 as pb;

use crate::store::audit::Record;

pub fn audit_record(record: &Record) -> pb::AuditRecord {
    pb::AuditRecord {
        id: record.id.max(0) as u64,
        time: Some(super::timestamp_ms(record.at_ms)),
        who: record.who.clone(),
        operation: record.operation.clone(),
        subject: record.subject.clone(),
        before_sha256: record.before.clone(),
        after_sha256: record.after.clone(),
        reason: record.reason.clone(),
        hash: record.hash.clone(),
    }
}

/// A page of the audit trail, with the id to page on after.
pub fn audit_page(records: &[Record]) -> pb::ListAuditRecordsResponse {
    pb::ListAuditRecordsResponse {
        next_after_id: records.last().map_or(0, |record| record.id as u64),
        records: records.iter().map(audit_record).collect(),
    }
}

/// VerifyAudit's answer: how many records were checked and the first whose hash breaks the
/// chain, if any.
pub fn audit_verified(checked: u64, broken: Option<&Record>) -> pb::VerifyAuditResponse {
    pb::VerifyAuditResponse {
        checked,
        intact: broken.is_none(),
        first_broken: broken.map(audit_record),
    }
}
