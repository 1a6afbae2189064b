//! A task's golden set over the API: images with the verdict each must get, stored lossless
//! (an upload of any encoding is kept as the PNG of its decoded pixels), which the activation
//! gate (`gate.rs`) judges every new version by.

use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;

use crate::cameras::sources::decode_image;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;
use crate::store::golden::{ExpectedStep, GoldenImage};

/// Longest golden image name.
const MAX_NAME_CHARS: usize = 64;

pub async fn put_golden_image(
    state: &AppState,
    request: &pb::PutGoldenImageRequest,
) -> Result<pb::PutGoldenImageResponse, ServiceError> {
    check_name(&request.name)?;
    // The task must exist: a golden set belongs to one, and goes when it is deleted.
    let (active, _) = super::tasks::stored_task(state, &request.task, 0).await?;
    let steps: Vec<String> = super::tasks::parse_stored(&active)?
        .steps
        .into_iter()
        .map(|step| step.name)
        .collect();
    let mut expected_steps = expectations(&request.expected_steps, &steps)?;
    let (png, width, height) = if request.archived_result != 0 {
        let (png, width, height, archived) = archived_frame(state, request).await?;
        expected_steps.extend(archived_values(
            &archived,
            request.archived_values_within,
            &expected_steps,
        )?);
        (png, width, height)
    } else {
        if request.archived_values_within != 0.0 {
            return Err(ServiceError::invalid(
                "archived_values_within",
                "needs archived_result: the values come from an archived result",
            ));
        }
        let image = request.image.clone().ok_or_else(|| {
            ServiceError::invalid(
                "image",
                "is required: the golden image (or archived_result, an archived result's frame)",
            )
        })?;
        state
            .cpu
            .run(move || {
                let decoded = decode_image(&image, "image")?;
                let png = rovis_vision::encoding::encode(
                    &decoded,
                    rovis_vision::encoding::ImageFormat::Png,
                )
                .map_err(|error| ServiceError::from_vision(error, "image"))?;
                Ok::<_, ServiceError>((png, decoded.cols() as u32, decoded.rows() as u32))
            })
            .await??
    };
    let row = GoldenImage {
        task: request.task.clone(),
        name: request.name.clone(),
        sha256: crate::store::audit::sha256_hex(&png),
        image_png: png,
        width,
        height,
        expected_passed: request.expected_passed,
        created_at_ms: 0,
        expected_steps,
    };
    let most = state.config.inspection.max_golden_images;
    let actor = crate::runtime::gate::Caller::current().actor();
    let stored = state
        .store
        .run(move |connection| crate::store::golden::put(connection, &row, most, &actor))
        .await
        .map_err(ServiceError::from_store)?
        .ok_or(ServiceError::QuotaReached {
            what: "golden images for this task",
            limit: most as usize,
            key: "inspection.max_golden_images",
        })?;
    tracing::info!(task = %stored.task, image = %stored.name, expected_passed = stored.expected_passed, "golden image stored");
    Ok(convert::golden_stored(&stored))
}

/// The PNG of an archived result's frame (already lossless: stored as it is), checked to be
/// the task's and intact.
async fn archived_frame(
    state: &AppState,
    request: &pb::PutGoldenImageRequest,
) -> Result<(Vec<u8>, u32, u32, pb::InspectResponse), ServiceError> {
    if request.image.is_some() {
        return Err(ServiceError::invalid(
            "image",
            "give either an image or archived_result, not both",
        ));
    }
    let record = super::replay::record(state, request.archived_result).await?;
    if record.task != request.task {
        return Err(ServiceError::invalid(
            "archived_result",
            format!(
                "result {} is task '{}''s, not '{}''s",
                request.archived_result, record.task, request.task
            ),
        ));
    }
    // The archived file is already the lossless PNG of the pixels inspected, its hash checked:
    // stored as it is, not decoded and encoded again.
    let png = super::replay::frame_png(state, &record).await?;
    let archived = super::replay::decoded_response(&record)?;
    Ok((png, record.width, record.height, archived))
}

/// Most expected values per golden image.
const MAX_EXPECTED_STEPS: usize = 100;

/// The request's expected values, checked: steps the task has (each once), finite values,
/// tolerances of at least 0.
fn expectations(
    requested: &[pb::ExpectedStep],
    steps: &[String],
) -> Result<Vec<ExpectedStep>, ServiceError> {
    if requested.len() > MAX_EXPECTED_STEPS {
        return Err(ServiceError::invalid(
            "expected_steps",
            format!("{} are more than {MAX_EXPECTED_STEPS}", requested.len()),
        ));
    }
    let mut violations = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (index, expected) in requested.iter().enumerate() {
        let at = |field: &str| format!("expected_steps[{index}].{field}");
        if !steps.contains(&expected.step) {
            violations.push(crate::error::FieldViolation {
                field: at("step"),
                description: format!(
                    "the task has no step '{}'; its steps: {}",
                    expected.step,
                    steps.join(", ")
                ),
            });
        } else if !seen.insert(expected.step.as_str()) {
            violations.push(crate::error::FieldViolation {
                field: at("step"),
                description: format!("'{}' is expected twice", expected.step),
            });
        }
        if !expected.value.is_finite() {
            violations.push(crate::error::FieldViolation {
                field: at("value"),
                description: "must be a finite number".into(),
            });
        }
        if !(expected.tolerance.is_finite() && expected.tolerance >= 0.0) {
            violations.push(crate::error::FieldViolation {
                field: at("tolerance"),
                description: "must be a finite number of at least 0".into(),
            });
        }
    }
    if !violations.is_empty() {
        return Err(ServiceError::InvalidArgument { violations });
    }
    Ok(requested
        .iter()
        .map(|expected| ExpectedStep {
            step: expected.step.clone(),
            value: expected.value,
            tolerance: expected.tolerance,
        })
        .collect())
}

/// Every step the archived result measured a value for and `given` does not expect already,
/// expected again within `share` of that value; none for a share of 0.
fn archived_values(
    archived: &pb::InspectResponse,
    share: f64,
    given: &[ExpectedStep],
) -> Result<Vec<ExpectedStep>, ServiceError> {
    if !(share.is_finite() && (0.0..=1.0).contains(&share)) {
        return Err(ServiceError::invalid(
            "archived_values_within",
            format!("{share} is outside 0..1 (a share of each value: 0.05 is ±5 %)"),
        ));
    }
    if share == 0.0 {
        return Ok(Vec::new());
    }
    Ok(archived
        .steps
        .iter()
        .filter(|step| !given.iter().any(|expected| expected.step == step.name))
        .filter_map(|step| {
            step.value.map(|value| ExpectedStep {
                step: step.name.clone(),
                value,
                tolerance: (value.abs() * share).max(1e-9),
            })
        })
        .collect())
}

pub async fn list_golden_images(
    state: &AppState,
    request: &pb::ListGoldenImagesRequest,
) -> Result<pb::ListGoldenImagesResponse, ServiceError> {
    super::tasks::stored_task(state, &request.task, 0).await?;
    let task = request.task.clone();
    let images = state
        .store
        .run(move |connection| crate::store::golden::list(connection, &task))
        .await
        .map_err(ServiceError::from_store)?;
    Ok(convert::golden_list(&images))
}

pub async fn delete_golden_image(
    state: &AppState,
    request: &pb::DeleteGoldenImageRequest,
) -> Result<pb::DeleteGoldenImageResponse, ServiceError> {
    let (task, name) = (request.task.clone(), request.name.clone());
    let actor = crate::runtime::gate::Caller::current().actor();
    let removed = state
        .store
        .run(move |connection| crate::store::golden::remove(connection, &task, &name, &actor))
        .await
        .map_err(ServiceError::from_store)?
        .ok_or_else(|| ServiceError::UnknownGoldenImage {
            task: request.task.clone(),
            name: request.name.clone(),
        })?;
    Ok(convert::golden_deleted(&removed))
}

fn check_name(name: &str) -> Result<(), ServiceError> {
    let fine = !name.is_empty()
        && name.chars().count() <= MAX_NAME_CHARS
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if fine {
        Ok(())
    } else {
        Err(ServiceError::invalid(
            "name",
            format!("must be 1..{MAX_NAME_CHARS} letters, digits, '-', '_' or '.'"),
        ))
    }
}
