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
