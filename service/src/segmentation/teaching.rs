//! TeachObjectClass and the examples it keeps: users extend the recogniser with examples of
//! their own objects, segmented the same way recognition will segment them later.

use std::sync::Arc;

use opencv::core::Mat;
use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::segment::{Candidate, ShapeFeatures, segment_with_cancel};

use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::segmentation::segment::{recognize, search_params};
use crate::state::AppState;

/// Longest note kept with an example, in characters.
const MAX_NOTE_CHARS: usize = 200;

pub async fn teach_object_class(
    state: &AppState,
    request: &pb::TeachObjectClassRequest,
) -> Result<pb::TeachObjectClassResponse, ServiceError> {
    let class = convert::teachable_class(request.object_class, "object_class")?;
    if request.note.chars().count() > MAX_NOTE_CHARS {
        return Err(ServiceError::invalid(
            "note",
            format!("is longer than {MAX_NOTE_CHARS} characters"),
        ));
    }
    let params = search_params(request.width, request.s_min, request.v_min)?;
    // Checked before the segmentation is run (a full store refuses at once), and again where
    // the example is stored, so concurrent teachers cannot pass it together.
    let max_examples = state.config.storage.max_examples;
    let quota_reached = || ServiceError::QuotaReached {
        what: "taught object examples",
        limit: max_examples,
        key: "storage.max_examples",
    };
    if state.classes.taught_count() >= max_examples {
        return Err(quota_reached());
    }
    let roi = request.roi.ok_or_else(|| {
        ServiceError::invalid("roi", "is required: {x, y, width, height} in image pixels")
    })?;
    let point = request.point;
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let classifier = state.classes.classifier();
    let (object, features) = state
        .cpu
        .run_cancellable(move |cancel| {
            let image = source.mat()?;
            if let Some(point) = point {
                check_point(image, point)?;
            }
            let segmentation = segment_with_cancel(image, convert::rect_from(roi), &params, cancel)
                .map_err(|error| ServiceError::from_vision_params(error, "source"))?;
            let chosen = choose(&segmentation.candidates, point)?;
            let (object, _) = recognize(chosen, &classifier, false)?;
            Ok::<_, ServiceError>((object, ShapeFeatures::of(&chosen.object)))
        })
        .await??;
    let (stored, count) = state
        .classes
        .teach(class, features, request.note.clone(), max_examples)
        .await
        .map_err(ServiceError::from_store)?
        .ok_or_else(quota_reached)?;
    tracing::info!(
        id = stored.id,
        class = class.name(),
        "object example taught"
    );
    Ok(convert::example_taught(&stored, object, count))
}

fn check_point(image: &Mat, point: pb::Point2) -> Result<(), ServiceError> {
    let inside = point.x.is_finite()
        && point.y.is_finite()
        && point.x >= 0.0
        && point.y >= 0.0
        && point.x < f64::from(image.cols())
        && point.y < f64::from(image.rows());
    if inside {
        Ok(())
    } else {
        Err(ServiceError::invalid(
            "point",
            format!(
                "({}, {}) is outside the {}x{} image",
                point.x,
                point.y,
                image.cols(),
                image.rows()
            ),
        ))
    }
}

/// The object under `point`, or the largest one.
fn choose(candidates: &[Candidate], point: Option<pb::Point2>) -> Result<&Candidate, ServiceError> {
    match point {
        None => candidates
            .iter()
            .max_by_key(|candidate| candidate.object.area_px)
            .ok_or_else(|| ServiceError::NothingToTeach {
                reason: "no uniformly coloured object inside the ROI; draw the ROI around one object with some background".into(),
            }),
        Some(point) => candidates
            .iter()
            .find(|candidate| silhouette_contains(candidate, point))
            .ok_or_else(|| ServiceError::NothingToTeach {
                reason: format!(
                    "no segmented object under ({:.1}, {:.1}); {} object(s) in the ROI, none there",
                    point.x,
                    point.y,
                    candidates.len()
                ),
            }),
    }
}

fn silhouette_contains(candidate: &Candidate, point: pb::Point2) -> bool {
    let bbox = candidate.object.bbox;
    let (column, row) = (
        point.x.floor() as i32 - bbox.x,
        point.y.floor() as i32 - bbox.y,
    );
    (0..bbox.width).contains(&column)
        && (0..bbox.height).contains(&row)
        && candidate
            .object
            .mask
            .at_2d::<u8>(row, column)
            .is_ok_and(|value| *value != 0)
}

pub fn list_object_examples(state: &AppState) -> pb::ListObjectExamplesResponse {
    convert::example_list(state.classes.built_in(), &state.classes.taught())
}

pub async fn forget_object_example(
    state: &AppState,
    request: &pb::ForgetObjectExampleRequest,
) -> Result<pb::ForgetObjectExampleResponse, ServiceError> {
    if request.id == 0 {
        return Err(ServiceError::invalid(
            "id",
            "0 names the built-in examples, which cannot be removed; give a taught example's id",
        ));
    }
    let removed = state
        .classes
        .forget(request.id)
        .await
        .map_err(ServiceError::from_store)?
        .ok_or(ServiceError::UnknownExample { id: request.id })?;
    tracing::info!(id = removed.id, "object example forgotten");
    Ok(convert::example_forgotten(&removed))
}
