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

/// What makes any run of `prepared` a trial, whatever its image: overrides, a version that
/// is not the active one.
fn task_reasons(prepared: &Prepared) -> Vec<String> {
    let mut reasons = Vec::new();
    if !prepared.overridden.is_empty() {
        reasons.push(format!(
            "parameters overridden ({})",
            prepared.overridden.join(", ")
        ));
    }
    let stored = &prepared.stored;
    if prepared.is_draft() {
        reasons.push("a draft document (not stored)".into());
    } else if stored.version != stored.active_version {
        reasons.push(format!(
            "version {} is not the active version {}",
            stored.version, stored.active_version
        ));
    }
    reasons
}

/// Why a run of `prepared` on `source` is a trial, or `None` for a production result.
pub(super) fn reason(
    prepared: &Prepared,
    source: &SourceImage,
    production_upload: bool,
) -> Option<String> {
    let mut reasons = task_reasons(prepared);
    if source.frame().is_none() && !production_upload {
        reasons.push("an uploaded image (ask for a production verdict with `production`)".into());
    }
    (!reasons.is_empty()).then(|| reasons.join("; "))
}

/// Refuses a request for a production verdict that could only be a trial (overrides, another
/// version than the active one), saying why.
pub(super) fn check_production_request(
    request: &pb::InspectRequest,
    prepared: &Prepared,
) -> Result<(), ServiceError> {
    let reasons = task_reasons(prepared);
    if !request.production || reasons.is_empty() {
        return Ok(());
    }
    Err(ServiceError::invalid(
        "production",
        format!(
            "a production verdict runs the task's active version as stored, but this run is a trial: {}; drop those (ActivateTask a version first), or leave production off",
            reasons.join("; ")
        ),
    ))
}
