//! Which results are the line's verdict. A production result ran the task's active version as
//! stored on a camera frame (or on an upload its caller asked to be judged as production); it
//! is kept in the history, published on MQTT and OPC UA and counted in the verdict metrics.
//! Anything else is a trial: a tolerance tried with overrides, a draft version, a picture
//! from a file. A trial is answered to its caller only, so an engineer's experiment can never
//! pass a defective part in the line's record.

use rovis_proto::rovis::v1 as pb;

use super::inspect::Prepared;
use crate::cameras::sources::SourceImage;
use crate::error::ServiceError;

/// Why a run of `prepared` on `source` is a trial, or `None` for a production result.
pub(super) fn reason(
    prepared: &Prepared,
    source: &SourceImage,
    production_upload: bool,
) -> Option<String> {
    let mut reasons = Vec::new();
    if !prepared.overridden.is_empty() {
        reasons.push(format!(
            "parameters overridden ({})",
            prepared.overridden.join(", ")
        ));
    }
    let stored = &prepared.stored;
    if stored.version != stored.active_version {
        reasons.push(format!(
            "version {} is not the active version {}",
            stored.version, stored.active_version
        ));
    }
    if source.frame().is_none() && !production_upload {
        reasons.push("an uploaded image (ask for a production verdict with `production`)".into());
    }
    (!reasons.is_empty()).then(|| reasons.join("; "))
}

/// Refuses a request for a production verdict that could only be a trial: one with overrides
/// or for another version than the active one.
pub(super) fn check_production_request(
    request: &pb::InspectRequest,
    prepared: &Prepared,
) -> Result<(), ServiceError> {
    if !request.production {
        return Ok(());
    }
    if !request.overrides.is_empty() {
        return Err(ServiceError::invalid(
            "production",
            "a production verdict runs the task as stored: drop the overrides, or leave production off for a trial",
        ));
    }
    let stored = &prepared.stored;
    if stored.version != stored.active_version {
        return Err(ServiceError::invalid(
            "production",
            format!(
                "version {} of task '{}' is not its active version {}: activate it first (ActivateTask), or leave production off for a trial",
                stored.version, stored.name, stored.active_version
            ),
        ));
    }
    Ok(())
}
