//! The one way CPU-heavy work (image encoding, vision) runs: on the pool's own `workers`
//! threads, inside the caller's tracing span, with queue and activity gauges.
//! Waiting jobs are served by class (the robot's requests, other requests, streams' per-frame
//! work), and a job that could not finish before its caller's deadline is refused before it
//! queues. A caller that goes away while its job waits for a worker takes the job with it.
//!
//! The queue needs no bound of its own: every waiting job belongs to an admitted request or an
//! open stream, each waits for one job at a time, and both are capped by the gate.

use std::collections::VecDeque;
use std::future::Future;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use prometheus::IntGauge;
use tokio::sync::oneshot;
use tracing::Span;

use crate::error::ServiceError;
use crate::runtime::metrics::GaugeGuard;

/// Whom a CPU job serves. A free worker takes the oldest job of the first class that has one:
/// the robot's calls before everyone else's, requests before the per-frame work of streams
/// (a dashboard watching a monitor must not delay the Inspect that releases a part).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Class {
    /// Requests from `server.priority_clients`.
    Priority = 0,
    /// Every other request.
    Request = 1,
    /// Work a server stream's producer does for each message.
    Stream = 2,
}

const CLASSES: usize = 3;

/// What the CPU pool knows of the job it is asked to run: set once per request by the gate
/// (class and deadline) and once per stream producer, and read wherever the request's code
/// calls [`CpuPool::run`], without threading it through every signature.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JobContext {
    pub class: Class,
    /// When the caller stops waiting (its grpc-timeout, or the server's request timeout).
    pub deadline: Option<Instant>,
    /// The address the request came from, for the per-client limits.
    pub client: Option<std::net::IpAddr>,
}

tokio::task_local! {
    static CONTEXT: JobContext;
}

impl JobContext {
    /// The context of a stream's producer: after every request, no deadline (each message is
    /// as late as it is).
    pub const STREAM: Self = Self {
        class: Class::Stream,
        deadline: None,
        client: None,
    };

    /// An ordinary request with no deadline and no known client: in-process callers and
    /// start-up work.
    pub const REQUEST: Self = Self {
        class: Class::Request,
        deadline: None,
        client: None,
    };

    /// Runs `future` with this context.
    pub async fn scope<F: Future>(self, future: F) -> F::Output {
        CONTEXT.scope(self, future).await
    }

    /// The context of the running task; outside any scope (start-up work), a request with no
    /// deadline.
    pub fn current() -> Self {
        CONTEXT
            .try_with(|context| *context)
            .unwrap_or(Self::REQUEST)
    }
}

#[derive(Debug, Clone)]
pub struct CpuPool {
    shared: Arc<Shared>,
    /// Stops the workers when the last handle of the pool is dropped.
    _closer: Arc<Closer>,
}

#[derive(Debug)]
struct Shared {
    workers: usize,
    queues: Mutex<Queues>,
    /// Signalled when a job is queued or the pool closes.
    ready: Condvar,
    queued: IntGauge,
    active: IntGauge,
    /// Moving average of how long a job runs, in nanoseconds (f64 bits): what a waiting job's
    /// wait is estimated from.
    mean_job_nanos: AtomicU64,
}

#[derive(Debug, Default)]
struct Queues {
    /// Jobs running now.
    running: usize,
    waiting: [VecDeque<Job>; CLASSES],
    next_id: u64,
    closed: bool,
}

/// A queued job: its caller's closure, which sends the outcome back itself.
struct Job {
    id: u64,
    work: Box<dyn FnOnce() + Send>,
}

impl std::fmt::Debug for Job {
    fn fmt(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        formatter.debug_struct("Job").field("id", &self.id).finish()
    }
}

/// A caller's place in the queue. Dropped before a worker took the job (the caller went
/// away), it takes the job out, with the images it holds.
struct Ticket {
    shared: Arc<Shared>,
    class: Class,
    id: u64,
}

impl Drop for Ticket {
    fn drop(&mut self) {
        let mut queues = self.shared.lock();
        let queue = &mut queues.waiting[self.class as usize];
        if let Some(place) = queue.iter().position(|job| job.id == self.id) {
            queue.remove(place);
            self.shared.queued.dec();
        }
    }
}

#[derive(Debug)]
struct Closer(Arc<Shared>);

impl Drop for Closer {
    fn drop(&mut self) {
        self.0.lock().closed = true;
        self.0.ready.notify_all();
    }
}

/// Weight of the newest job in the moving average of job time.
const MEAN_WEIGHT: f64 = 0.2;
/// The job time assumed before any job has run.
const FIRST_MEAN: Duration = Duration::from_millis(10);

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, Queues> {
        self.queues.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Queues `work` behind the jobs of its class.
    fn push(self: &Arc<Self>, class: Class, work: Box<dyn FnOnce() + Send>) -> Ticket {
        let mut queues = self.lock();
        queues.next_id += 1;
        let id = queues.next_id;
        queues.waiting[class as usize].push_back(Job { id, work });
        self.queued.inc();
        drop(queues);
        self.ready.notify_one();
        Ticket {
            shared: self.clone(),
            class,
            id,
        }
    }

    /// One worker: takes the oldest job of the first class that has one, as soon as it is
    /// free. A worker takes the next job itself, so no core idles between two jobs while
    /// another task is scheduled to start one.
    fn work(&self) {
        loop {
            let job = {
                let mut queues = self.lock();
                loop {
                    if let Some(job) = queues.waiting.iter_mut().find_map(VecDeque::pop_front) {
                        queues.running += 1;
                        self.queued.dec();
                        break job;
                    }
                    if queues.closed {
                        return;
                    }
                    queues = self
                        .ready
                        .wait(queues)
                        .unwrap_or_else(PoisonError::into_inner);
                }
            };
            let started = Instant::now();
            {
                let _running = GaugeGuard::new(&self.active);
                (job.work)();
            }
            self.record(started.elapsed());
            self.lock().running -= 1;
        }
    }

    fn mean_job(&self) -> Duration {
        let nanos = f64::from_bits(self.mean_job_nanos.load(Ordering::Relaxed));
        Duration::from_nanos(nanos as u64)
    }

    fn record(&self, took: Duration) {
        let sample = took.as_nanos() as f64;
        // A lost update between two finishing jobs only skips one sample of an estimate.
        let old = f64::from_bits(self.mean_job_nanos.load(Ordering::Relaxed));
        let new = old + MEAN_WEIGHT * (sample - old);
        self.mean_job_nanos.store(new.to_bits(), Ordering::Relaxed);
    }

    /// How long a job of `class` queued now would wait for a worker: the jobs ahead of it
    /// (its own class and the ones served first) shared among the workers.
    fn expected_wait(&self, class: Class) -> Duration {
        let queues = self.lock();
        let ahead: usize = queues.waiting[..=class as usize]
            .iter()
            .map(VecDeque::len)
            .sum();
        if queues.running + ahead < self.workers {
            return Duration::ZERO;
        }
        self.mean_job()
            .mul_f64((ahead as f64 + 1.0) / self.workers as f64)
    }
}

impl CpuPool {
    /// `workers` = 0 means one per core. The workers are threads of their own
    /// (`rovisd-cpu-N`), started here and stopped when the last handle is dropped.
    pub fn new(workers: u32, queued: IntGauge, active: IntGauge) -> Self {
        let workers = match workers {
            0 => std::thread::available_parallelism().map_or(2, std::num::NonZeroUsize::get),
            count => count as usize,
        };
        let shared = Arc::new(Shared {
            workers,
            queues: Mutex::new(Queues::default()),
            ready: Condvar::new(),
            queued,
            active,
            mean_job_nanos: AtomicU64::new((FIRST_MEAN.as_nanos() as f64).to_bits()),
        });
        for index in 0..workers {
            let worker = shared.clone();
            let started = std::thread::Builder::new()
                .name(format!("rovisd-cpu-{index}"))
                .spawn(move || worker.work());
            if let Err(error) = started {
                // Fewer workers than asked for still serve; none at all would hang every
                // request, so that is worth dying for at start-up.
                assert!(index > 0, "cannot start a CPU worker: {error}");
                tracing::warn!(%error, index, "cannot start another CPU worker");
            }
        }
        Self {
            _closer: Arc::new(Closer(shared.clone())),
            shared,
        }
    }

    /// Refuses at once a job that would not finish before its caller's deadline: the wait for
    /// a worker as the queue stands plus a typical job. Waiting anyway would use a worker for
    /// an answer nobody reads, and make every job behind it later too.
    pub fn check_deadline(&self, context: &JobContext) -> Result<(), ServiceError> {
        let Some(deadline) = context.deadline else {
            return Ok(());
        };
        let left = deadline.saturating_duration_since(Instant::now());
        let needed = self.shared.expected_wait(context.class) + self.shared.mean_job();
        if needed > left {
            return Err(ServiceError::DeadlineUnreachable {
                needed_ms: needed.as_millis() as u64,
                left_ms: left.as_millis() as u64,
            });
        }
        Ok(())
    }

    /// Runs `job` off the async threads, in the turn of the caller's [`JobContext`]. A panic in
    /// the job becomes an internal error.
    pub async fn run<T: Send + 'static>(
        &self,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, ServiceError> {
        let context = JobContext::current();
        self.check_deadline(&context)?;
        let (sender, outcome) = oneshot::channel();
        let span = Span::current();
        let ticket = self.shared.push(
            context.class,
            Box::new(move || {
                let _entered = span.enter();
                let _ = sender.send(catch_unwind(AssertUnwindSafe(job)));
            }),
        );
        let outcome = outcome.await;
        drop(ticket);
        outcome
            .map_err(|_| ServiceError::Internal("cpu pool closed".into()))?
            .map_err(|_| ServiceError::Internal("cpu job panicked".into()))
    }
}

/// Sets how many threads OpenCV may use inside one job (`server.opencv_threads`; 0: its
/// default). Process-wide, as OpenCV's setting is.
pub fn limit_opencv_threads(threads: u32) -> Result<(), ServiceError> {
    // OpenCV's own 0 also runs sequentially, but then reports its default count, by which
    // code that spreads its own work (the banded sweep) would take more threads than asked.
    let threads = match threads {
        0 => -1,
        count => i32::try_from(count).unwrap_or(i32::MAX),
    };
    opencv::core::set_num_threads(threads)
        .map_err(|error| ServiceError::Internal(format!("cannot set OpenCV's threads: {error}")))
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
        // A job's answer is sent from inside it, so its worker counts it finished a moment
        // after the caller has the answer.
        let settled = std::time::Instant::now();
        while active.get() != 0 && settled.elapsed() < std::time::Duration::from_secs(5) {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
        assert_eq!(active.get(), 0);
    }

    fn pool(workers: u32) -> CpuPool {
        CpuPool::new(
            workers,
            IntGauge::new("q", "q").unwrap(),
            IntGauge::new("a", "a").unwrap(),
        )
    }

    /// Fills the pool's only worker until the returned sender is dropped.
    async fn occupy(pool: &CpuPool) -> (std::sync::mpsc::Sender<()>, tokio::task::JoinHandle<()>) {
        let (release, hold) = std::sync::mpsc::channel::<()>();
        let (started, running) = oneshot::channel();
        let busy = pool.clone();
        let handle = tokio::spawn(async move {
            busy.run(move || {
                started.send(()).unwrap();
                let _ = hold.recv();
            })
            .await
            .unwrap();
        });
        running.await.unwrap();
        (release, handle)
    }

    async fn wait_for_queued(pool: &CpuPool, count: i64) {
        while pool.shared.queued.get() < count {
            tokio::task::yield_now().await;
        }
    }

    #[tokio::test]
    async fn the_robot_goes_first_and_streams_last() {
        let pool = pool(1);
        let (release, busy) = occupy(&pool).await;
        let order = Arc::new(Mutex::new(Vec::new()));
        let mut waiting = Vec::new();
        for (count, class) in [
            Class::Stream,
            Class::Request,
            Class::Priority,
            Class::Request,
        ]
        .into_iter()
        .enumerate()
        {
            let (job_pool, order) = (pool.clone(), order.clone());
            let context = JobContext {
                class,
                deadline: None,
                client: None,
            };
            waiting.push(tokio::spawn(context.scope(async move {
                job_pool
                    .run(move || order.lock().unwrap().push((class, count)))
                    .await
                    .unwrap();
            })));
            wait_for_queued(&pool, count as i64 + 1).await;
        }
        drop(release);
        busy.await.unwrap();
        for job in waiting {
            job.await.unwrap();
        }
        assert_eq!(
            *order.lock().unwrap(),
            [
                (Class::Priority, 2),
                (Class::Request, 1),
                (Class::Request, 3),
                (Class::Stream, 0)
            ]
        );
    }

    #[tokio::test]
    async fn a_job_that_cannot_meet_its_deadline_is_refused_before_it_queues() {
        let pool = pool(1);
        pool.run(|| std::thread::sleep(Duration::from_millis(100)))
            .await
            .unwrap();
        let (release, busy) = occupy(&pool).await;
        let ran = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let context = JobContext {
            class: Class::Request,
            deadline: Some(Instant::now() + Duration::from_millis(30)),
            client: None,
        };
        let flag = ran.clone();
        let refused = context
            .scope(pool.run(move || flag.store(true, Ordering::SeqCst)))
            .await
            .unwrap_err();
        assert!(
            matches!(refused, ServiceError::DeadlineUnreachable { left_ms, needed_ms } if left_ms <= 30 && needed_ms > left_ms),
            "{refused:?}"
        );
        assert_eq!(refused.code(), crate::error::ErrorCode::ResourceExhausted);
        assert_eq!(pool.shared.queued.get(), 0);
        // With time enough the same job waits its turn and runs.
        let patient = JobContext {
            class: Class::Request,
            deadline: Some(Instant::now() + Duration::from_secs(10)),
            client: None,
        };
        let flag = ran.clone();
        let waiting = tokio::spawn(patient.scope({
            let pool = pool.clone();
            async move { pool.run(move || flag.store(true, Ordering::SeqCst)).await }
        }));
        wait_for_queued(&pool, 1).await;
        drop(release);
        busy.await.unwrap();
        waiting.await.unwrap().unwrap();
        assert!(ran.load(Ordering::SeqCst));
    }

    #[tokio::test]
    async fn a_caller_that_leaves_the_queue_does_not_keep_its_worker() {
        let pool = pool(1);
        let (release, busy) = occupy(&pool).await;
        // What the job holds (a request's images) goes with it, not when a worker gets to it.
        let image = Arc::new(vec![0u8; 1024]);
        let leaving = tokio::spawn({
            let (pool, image) = (pool.clone(), image.clone());
            async move { pool.run(move || image.len()).await }
        });
        wait_for_queued(&pool, 1).await;
        leaving.abort();
        let _ = leaving.await;
        assert_eq!(pool.shared.queued.get(), 0);
        assert_eq!(
            Arc::strong_count(&image),
            1,
            "the abandoned job still holds its data"
        );
        drop(release);
        busy.await.unwrap();
        assert_eq!(pool.run(|| "served").await.unwrap(), "served");
        assert_eq!(pool.run(|| "again").await.unwrap(), "again");
    }
}
