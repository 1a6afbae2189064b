//! Conversions of inspection.proto's messages: templates and tasks as stored.

use rovis_proto::rovis::v1 as pb;

use rovis_vision::encoding::ImageFormat;
use rovis_vision::inspect::{StepResult, Task};

use super::common::*;
use crate::error::ServiceError;
use crate::store::inspection::{StoredTask, StoredTemplate};

/// A stored template as the contract describes it (without its image).
pub fn template_message(stored: &StoredTemplate) -> pb::InspectionTemplate {
    let [x, y, width, height] = stored.rect;
    pb::InspectionTemplate {
        name: stored.name.clone(),
        description: stored.description.clone(),
        rect: Some(rect(opencv::core::Rect::new(x, y, width, height))),
        source_width: stored.source_size[0] as u32,
        source_height: stored.source_size[1] as u32,
        created_at_ms: stored.created_at_ms,
        sha256: stored.sha256.clone(),
    }
}

/// A stored task as ListTasks describes it: its document's description and each step's name
/// and kind.
pub fn task_info(stored: &StoredTask, task: &Task) -> pb::TaskInfo {
    pb::TaskInfo {
        name: stored.name.clone(),
        version: stored.version,
        description: task.description.clone(),
        steps: task
            .steps
            .iter()
            .map(|step| pb::TaskStepInfo {
                name: step.name.clone(),
                kind: step.kind.name().to_owned(),
            })
            .collect(),
        created_at_ms: stored.created_at_ms,
        active_version: stored.active_version,
        latest_version: stored.latest_version,
        template_sha256: stored
            .template_hashes
            .iter()
            .map(|(name, hash)| (name.clone(), hash.clone()))
            .collect(),
    }
}

/// One step's result as the contract describes it, its region cut to the `width` x `height`
/// image it was measured on (a fixtured region can reach past it) and a value only when it is
/// a number.
pub fn inspection_step(step: &StepResult, width: i32, height: i32) -> pb::InspectionStepResult {
    pb::InspectionStepResult {
        name: step.name.clone(),
        kind: step.kind.to_owned(),
        passed: step.passed,
        value: step.value.filter(|value| value.is_finite()),
        margin: step.margin.filter(|margin| margin.is_finite()),
        reason: step.reason.clone(),
        millis: step.millis,
        decides: step.decides,
        region: step
            .region
            .map(|region| rect(rovis_vision::segment::clip_to_image(region, width, height))),
    }
}

/// The picture format an Inspect asks its overlay in: PNG (the default) or JPEG at `quality`.
pub fn overlay_format(encoding: i32, quality: u8) -> Result<ImageFormat, ServiceError> {
    match pb::ImageEncoding::try_from(encoding) {
        Ok(pb::ImageEncoding::Unspecified | pb::ImageEncoding::Png) => Ok(ImageFormat::Png),
        Ok(pb::ImageEncoding::Jpeg) => Ok(ImageFormat::Jpeg { quality }),
        _ => Err(ServiceError::invalid(
            "overlay_encoding",
            "must be IMAGE_ENCODING_PNG or IMAGE_ENCODING_JPEG",
        )),
    }
}

pub fn archived_result(
    record: &crate::store::archive::ArchivedResult,
    mut result: pb::InspectResponse,
) -> pb::ArchivedResult {
    result.result_id = record.result_id as u64;
    pb::ArchivedResult {
        result_id: record.result_id as u64,
        task: record.task.clone(),
        version: record.version,
        passed: record.passed,
        inspected_at: Some(super::timestamp_ms(record.inspected_at_ms)),
        width: record.width,
        height: record.height,
        frame_bytes: record.frame_bytes,
        document_sha256: record.document_sha256.clone(),
        template_sha256: record
            .template_hashes
            .iter()
            .map(|(name, sha)| (name.clone(), sha.clone()))
            .collect(),
        build: record.build.clone(),
        settings: record.settings.clone(),
        result: Some(result),
    }
}

pub fn golden_image(image: &crate::store::golden::GoldenImage) -> pb::GoldenImage {
    pb::GoldenImage {
        task: image.task.clone(),
        name: image.name.clone(),
        expected_passed: image.expected_passed,
        width: image.width,
        height: image.height,
        sha256: image.sha256.clone(),
        created_at: Some(super::timestamp_ms(image.created_at_ms)),
        expected_steps: image
            .expected_steps
            .iter()
            .map(|expected| pb::ExpectedStep {
                step: expected.step.clone(),
                value: expected.value,
                tolerance: expected.tolerance,
            })
            .collect(),
    }
}
