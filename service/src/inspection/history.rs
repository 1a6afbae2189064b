//! The recent results of each task, kept in the store (so a restart keeps them) with a small
//! JPEG of the verdicts each: what an operator scrolls back through ("when did the screws
//! start failing?") and what a filmstrip shows.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use prost::Message;
use rovis_proto::rovis::v1 as pb;

use super::paging::row_id;
use crate::convert;
use crate::error::ServiceError;
use crate::runtime::metrics::Metrics;
use crate::state::AppState;
use crate::store::inspection::{ResultQuery, StoredResult};

/// How long a burst of failed history writes is logged as one line.
const FAILURE_LOG_EVERY: Duration = Duration::from_secs(10);

/// Failed history writes: each counted in `rovis_history_write_failures_total`, logged once per
/// burst (a full disk fails every inspection, and a log line per part would fill what is left).
#[derive(Debug, Default)]
pub(super) struct HistoryFailures {
    log: BurstLog,
}

impl HistoryFailures {
    pub(super) fn record(&self, metrics: &Metrics, error: &ServiceError) {
        metrics.history_write_failed();
        self.log.log(&format!(
            "an inspection result could not be kept in the history ({error}); verdicts are still answered"
        ));
    }
}

/// An error that may repeat with every part, logged once per burst with how many came since.
#[derive(Debug, Default)]
pub(super) struct BurstLog {
    /// When the last line was logged, and how many failures came since.
    logged: Mutex<Option<(Instant, u64)>>,
}

impl BurstLog {
    pub(super) fn log(&self, message: &str) {
        let mut logged = self
            .logged
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        match &mut *logged {
            Some((at, since)) if at.elapsed() < FAILURE_LOG_EVERY => *since += 1,
            _ => {
                let since = logged.as_ref().map_or(0, |(_, since)| *since);
                tracing::error!(failures_since_last_line = since, "{message}");
                *logged = Some((Instant::now(), 0));
            }
        }
    }
}

/// Keeps a result (without its overlay) and its thumbnail (JPEG); returns its id.
pub(super) async fn keep(
    state: &AppState,
    response: &pb::InspectResponse,
    thumbnail: pb::Image,
) -> Result<Option<u64>, ServiceError> {
    let row = StoredResult {
        id: 0,
        task: response.task.clone(),
        passed: response.passed,
        inspected_at_ms: crate::store::inspection::now_ms(),
        response: response.encode_to_vec(),
        thumbnail: thumbnail.encode_to_vec(),
    };
    let keep = state.inspection.history_per_task;
    let id = state
        .inspection
        .db(move |connection| crate::store::inspection::add_result(connection, &row, keep))
        .await?;
    Ok(id.map(|id| id as u64))
}

pub async fn list_inspection_results(
    state: &AppState,
    request: &pb::ListInspectionResultsRequest,
) -> Result<pb::ListInspectionResultsResponse, ServiceError> {
    let limit = super::paging::limit(request.limit)?;
    // An unknown task is NOT_FOUND, not an empty history.
    super::tasks::stored_task(state, &request.task, 0).await?;
    let query = ResultQuery {
        limit,
        failed_only: request.failed_only,
        before_id: (request.before_id > 0).then(|| row_id(request.before_id)),
    };
    let task = request.task.clone();
    let (rows, kept, passed) = state
        .inspection
        .db(move |connection| crate::store::inspection::results(connection, &task, query))
        .await?;
    convert::kept_page(&rows, kept, passed)
}

pub async fn get_inspection_result(
    state: &AppState,
    request: &pb::GetInspectionResultRequest,
) -> Result<pb::GetInspectionResultResponse, ServiceError> {
    convert::kept_with_thumbnail(&kept_row(state, request.id).await?)
}

/// The kept result `id`, or NOT_FOUND.
pub(super) async fn kept_row(state: &AppState, id: u64) -> Result<StoredResult, ServiceError> {
    state
        .inspection
        .db(move |connection| crate::store::inspection::result(connection, row_id(id)))
        .await?
        .ok_or(ServiceError::UnknownResult { id })
}
