//! The one way CPU-heavy work (image encoding, vision) runs: on tokio's blocking pool, at most
//! `workers` jobs at a time, inside the caller's tracing span, with queue and activity gauges.
//! A caller that goes away while its job waits for a worker takes the job with it.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use prometheus::IntGauge;
use tokio::sync::Semaphore;
use tracing::Span;

use crate::error::ServiceError;

#[derive(Debug, Clone)]
pub struct CpuPool {
    permits: Arc<Semaphore>,
    queued: IntGauge,
    active: IntGauge,
}

/// Decrements a gauge when dropped, so cancelled waits are counted correctly.
struct GaugeGuard(IntGauge);

impl GaugeGuard {
    fn new(gauge: &IntGauge) -> Self {
        gauge.inc();
        Self(gauge.clone())
    }
}

impl Drop for GaugeGuard {
    fn drop(&mut self) {
        self.0.dec();
    }
}

impl CpuPool {
    /// `workers` = 0 means one per core.
    pub fn new(workers: u32, queued: IntGauge, active: IntGauge) -> Self {
        let workers = match workers {
            0 => std::thread::available_parallelism().map_or(2, std::num::NonZeroUsize::get),
            count => count as usize,
        };
        Self {
            permits: Arc::new(Semaphore::new(workers)),
            queued,
            active,
        }
    }

    /// Runs `job` off the async threads. A panic in the job becomes an internal error.
    pub async fn run<T: Send + 'static>(
        &self,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, ServiceError> {
        let waiting = GaugeGuard::new(&self.queued);
        let permit = self
            .permits
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| ServiceError::Internal("cpu pool closed".into()))?;
        drop(waiting);
        let span = Span::current();
        let active = self.active.clone();
        let result = tokio::task::spawn_blocking(move || {
            let _entered = span.enter();
            let outcome = {
                let _running = GaugeGuard::new(&active);
                catch_unwind(AssertUnwindSafe(job))
            };
            // The job counts as finished before its slot is handed on, so the gauge never shows
            // more active jobs than there are workers.
            drop(permit);
            outcome
        })
        .await
        .map_err(|error| ServiceError::Internal(format!("cpu job failed: {error}")))?;
        result.map_err(|_| ServiceError::Internal("cpu job panicked".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn runs_jobs_and_contains_panics() {
        let pool = CpuPool::new(
            1,
            IntGauge::new("q", "q").unwrap(),
            IntGauge::new("a", "a").unwrap(),
        );
        assert_eq!(pool.run(|| 2 + 2).await.unwrap(), 4);
        let error = pool.run(|| -> u32 { panic!("boom") }).await.unwrap_err();
        assert!(matches!(error, ServiceError::Internal(_)));
        assert_eq!(pool.run(|| "still works").await.unwrap(), "still works");
    }

    #[tokio::test]
    async fn at_most_workers_jobs_run_at_once() {
        let active = IntGauge::new("a", "a").unwrap();
        let pool = CpuPool::new(2, IntGauge::new("q", "q").unwrap(), active.clone());
        let peak = Arc::new(std::sync::atomic::AtomicI64::new(0));
        let jobs = (0..6).map(|_| {
            let (active, peak) = (active.clone(), peak.clone());
            pool.run(move || {
                peak.fetch_max(active.get(), std::sync::atomic::Ordering::SeqCst);
                std::thread::sleep(std::time::Duration::from_millis(20));
            })
        });
        for result in futures::future::join_all(jobs).await {
            result.unwrap();
        }
        assert_eq!(peak.load(std::sync::atomic::Ordering::SeqCst), 2);
        assert_eq!(active.get(), 0);
    }
}
