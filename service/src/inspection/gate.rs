//! The activation gate: before a version becomes the one the line runs, it judges every image
//! of the task's golden set, beside the version active now, and refuses on an escape (a part
//! expected to fail passes), false rejects over the task's `[gate]` budget, or a deciding step
//! whose margin to its limit is under the task's minimum. The same images, templates and
//! version give the same report: runs are deterministic and reported in image order.

use std::sync::Arc;
use std::time::Instant;

use futures::{StreamExt, TryStreamExt};
use rovis_proto::rovis::v1 as pb;

use super::inspect::{Prepared, RunOptions, prepare, run_inspection};
use crate::cameras::sources::SourceImage;
use crate::convert;
use crate::error::{FieldViolation, ServiceError};
use crate::state::AppState;

/// The gate's report on `version` of task `name` over its golden set.
pub(super) async fn judge(
    state: &AppState,
    name: &str,
    version: u32,
) -> Result<pb::GateReport, ServiceError> {
    let candidate = Arc::new(prepare(state, name, version, &[]).await?);
    let active_version = candidate.stored.active_version;
    let active = if active_version == version {
        None
    } else {
        Some(Arc::new(prepare(state, name, active_version, &[]).await?))
    };
    judge_prepared(state, name, candidate, active).await
}

/// The gate's report on a draft document (not stored) over the golden set of task `name`,
/// beside its active version when the task exists: what an editor shows before saving.
pub(super) async fn judge_draft(
    state: &AppState,
    name: &str,
    draft: Arc<Prepared>,
) -> Result<pb::GateReport, ServiceError> {
    let active = match prepare(state, name, 0, &[]).await {
        Ok(active) => Some(Arc::new(active)),
        Err(ServiceError::UnknownTask { .. }) => None,
        Err(other) => return Err(other),
    };
    judge_prepared(state, name, draft, active).await
}

/// `candidate` judged over task `name`'s golden set, beside `active` (none: the candidate is
/// the active version, or the task has none yet).
async fn judge_prepared(
    state: &AppState,
    name: &str,
    candidate: Arc<Prepared>,
    active: Option<Arc<Prepared>>,
) -> Result<pb::GateReport, ServiceError> {
    let started = Instant::now();
    let version = candidate.stored.version;
    let active_version = active
        .as_ref()
        .map_or(candidate.stored.active_version, |active| {
            active.stored.version
        });
    let policy = candidate.task.gate.clone();
    let task = name.to_owned();
    let images = state
        .store
        .run(move |connection| crate::store::golden::list(connection, &task))
        .await
        .map_err(ServiceError::from_store)?;
    // As many images at once as there are CPU workers (each holds one decoded frame), in the
    // golden set's order whatever finishes first.
    let verdicts: Vec<pb::GoldenVerdict> = futures::stream::iter(images)
        .map(|image| {
            judge_one(
                state,
                candidate.clone(),
                active.clone(),
                image,
                policy.min_margin,
            )
        })
        .buffered(state.cpu.workers().max(1))
        .try_collect()
        .await?;
    let count = |problem: &str| verdicts.iter().filter(|v| v.problem == problem).count() as u32;
    let drifted = verdicts.iter().filter(|v| !v.drifts.is_empty()).count() as u32;
    let tally = convert::GateTally {
        escapes: count("escape"),
        false_rejects: count("false_reject"),
        near_limit: verdicts
            .iter()
            .filter(|verdict| {
                verdict
                    .closest_margin
                    .is_some_and(|margin| margin.abs() < policy.min_margin)
            })
            .count() as u32,
        drifted,
    };
    let passed = tally.escapes == 0
        && tally.false_rejects <= policy.false_reject_budget
        && tally.drifted == 0
        && tally.near_limit == 0;
    Ok(convert::gate_report(
        passed,
        tally,
        &policy,
        (version, active_version),
        verdicts,
        started.elapsed().as_secs_f64() * 1e3,
    ))
}

/// One golden image judged by the candidate and, when it is another, the active version.
async fn judge_one(
    state: &AppState,
    candidate: Arc<Prepared>,
    active: Option<Arc<Prepared>>,
    image: crate::store::golden::GoldenImage,
    min_margin: f64,
) -> Result<pb::GoldenVerdict, ServiceError> {
    // Read and decoded on a CPU worker: a 14 MP PNG is a third of a second to inflate.
    let (store, task, name) = (state.store.clone(), image.task.clone(), image.name.clone());
    let decoded = state
        .cpu
        .run(move || {
            let stored = store
                .with(|connection| crate::store::golden::get(connection, &task, &name))
                .map_err(ServiceError::from_store)?
                .ok_or_else(|| ServiceError::UnknownGoldenImage {
                    task: task.clone(),
                    name: name.clone(),
                })?;
            // The store's own PNG: decoded as it is, not as a client's upload.
            rovis_vision::encoding::decode(&stored.image_png)
                .map_err(|error| ServiceError::vision_failure(error, "decoding a golden image"))
        })
        .await??;
    let source = Arc::new(SourceImage::Uploaded(Arc::new(decoded)));
    let judged = run_inspection(state, candidate, source.clone(), RunOptions::default()).await?;
    let active_passed = match active {
        Some(active) => {
            run_inspection(state, active, source, RunOptions::default())
                .await?
                .passed
        }
        None => judged.passed,
    };
    let closest = judged
        .steps
        .iter()
        .filter(|step| step.decides)
        .filter_map(|step| step.margin.map(|margin| (step.name.clone(), margin)))
        .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
    let drifts = drifts(&image.expected_steps, &judged.steps);
    let problem = match (image.expected_passed, judged.passed) {
        (false, true) => "escape",
        (true, false) => "false_reject",
        _ if !drifts.is_empty() => "value_drift",
        _ if closest
            .as_ref()
            .is_some_and(|(_, margin)| margin.abs() < min_margin) =>
        {
            "near_limit"
        }
        _ => "",
    };
    Ok(convert::golden_verdict(
        image,
        judged,
        active_passed,
        problem,
        closest,
        drifts,
    ))
}

/// The expected values the steps did not measure within their tolerance (or at all).
fn drifts(
    expected: &[crate::store::golden::ExpectedStep],
    steps: &[pb::InspectionStepResult],
) -> Vec<pb::ValueDrift> {
    expected
        .iter()
        .filter_map(|expected| {
            let value = steps
                .iter()
                .find(|step| step.name == expected.step)
                .and_then(|step| step.value);
            let within =
                value.is_some_and(|value| (value - expected.value).abs() <= expected.tolerance);
            (!within).then(|| convert::value_drift(expected, value))
        })
        .collect()
}

/// The problems of a refused report, one per image, for the refusal's details.
pub(super) fn problems(report: &pb::GateReport) -> Vec<FieldViolation> {
    report
        .verdicts
        .iter()
        .filter(|verdict| !verdict.problem.is_empty())
        .map(|verdict| FieldViolation {
            field: format!("golden/{}", verdict.image),
            description: describe(verdict),
        })
        .collect()
}

fn describe(verdict: &pb::GoldenVerdict) -> String {
    let expected = if verdict.expected_passed {
        "pass"
    } else {
        "fail"
    };
    let got = if verdict.passed { "passed" } else { "failed" };
    let closest = verdict.closest_margin.map_or(String::new(), |margin| {
        format!(
            "; closest step {} at margin {margin:+.3}",
            verdict.closest_step
        )
    });
    let was = if verdict.active_passed == verdict.passed {
        String::new()
    } else {
        format!(
            " (the active version {})",
            if verdict.active_passed {
                "passed it"
            } else {
                "failed it"
            }
        )
    };
    match verdict.problem.as_str() {
        "escape" => format!("expected to {expected}, {got}{was}: an escape{closest}"),
        "false_reject" => format!("expected to {expected}, {got}{was}: a false reject{closest}"),
        "value_drift" => format!(
            "{got} as expected, but measured otherwise: {}",
            verdict
                .drifts
                .iter()
                .map(|drift| format!(
                    "{} {} (expected {} ± {})",
                    drift.step,
                    drift
                        .value
                        .map_or_else(|| "nothing".to_owned(), |value| value.to_string()),
                    drift.expected,
                    drift.tolerance
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        _ => format!("{got} as expected, but too close to a limit{closest}"),
    }
}

/// The report's one-line summary.
pub(super) fn summary(report: &pb::GateReport) -> String {
    format!(
        "{} golden image(s): {} escape(s), {} false reject(s) (budget {}), {} measured off their expected values, {} too close to a limit (margin under {})",
        report.images,
        report.escapes,
        report.false_rejects,
        report.false_reject_budget,
        report.drifted,
        report.near_limit,
        report.min_margin
    )
}
