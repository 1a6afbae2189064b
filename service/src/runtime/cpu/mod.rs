//! The one way CPU-heavy work (image encoding, vision) runs: on the pool's own `workers`
//! threads, inside the caller's tracing span, with queue and activity gauges.
//! Waiting jobs are served by class (the robot's requests, other requests, streams' per-frame
//! work), and a job that could not finish before its caller's deadline is refused before it
//! queues. A caller that goes away while its job waits for a worker takes the job with it; one
//! that goes while its job runs sets the job's cancel flag, which the vision code checks.
//!
//! How long a job will take is estimated per class and operation (the RPC or route) from the
//! recent jobs of that kind: the median of the last few, forgotten after half a minute. One
//! unusually long job therefore neither moves the estimate of the others nor, once it is over,
//! keeps an idle server refusing short deadlines.
//!
//! The queue needs no bound of its own: every waiting job belongs to an admitted request or an
//! open stream, each waits for one job at a time, and both are capped by the gate.

use std::collections::{HashMap, HashSet, VecDeque};
use std::future::Future;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Condvar, Mutex, OnceLock, PoisonError};
use std::time::{Duration, Instant};

use prometheus::IntGauge;
use rovis_vision::Cancel;
use tokio::sync::oneshot;
use tracing::Span;

use crate::error::ServiceError;
use crate::runtime::metrics::GaugeGuard;

/// Whom a CPU job serves. A free worker takes the oldest job of the first class that has one:
/// the robot's calls before everyone else's, requests before the per-frame work of streams
/// (a dashboard watching a monitor must not delay the Inspect that releases a part). A job
/// that has waited longer than [`AGED`] goes first whatever its class, so that a steady flood
/// of one class cannot starve the others.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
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
    /// The RPC or route, by which the job's time is estimated ("" for in-process work).
    pub operation: &'static str,
}

/// `operation` as a `&'static str`, so that a context stays `Copy`. The names are the
/// contract's methods and the route table's paths (the gate labels anything else `unknown`),
/// a fixed set, so what is kept does not grow with requests.
pub fn operation_name(operation: &str) -> &'static str {
    static NAMES: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut names = NAMES
        .get_or_init(Mutex::default)
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    if let Some(name) = names.get(operation) {
        return name;
    }
    let name: &'static str = Box::leak(operation.to_owned().into_boxed_str());
    names.insert(name);
    name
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
        operation: "stream",
    };

    /// An ordinary request with no deadline and no known client: in-process callers and
    /// start-up work.
    pub const REQUEST: Self = Self {
        class: Class::Request,
        deadline: None,
        client: None,
        operation: "",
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
    /// Recent job times per class and operation.
    times: Mutex<JobTimes>,
}

/// Per class and operation, when each recent job ended and how long it ran.
type JobTimes = HashMap<(Class, &'static str), VecDeque<(Instant, Duration)>>;

#[derive(Debug, Default)]
struct Queues {
    /// Jobs running now: when each started and how long it was expected to take.
    running: HashMap<u64, (Instant, Duration)>,
    waiting: [VecDeque<Job>; CLASSES],
    next_id: u64,
    closed: bool,
}

/// A queued job: its caller's closure, which sends the outcome back itself.
struct Job {
    id: u64,
    queued_at: Instant,
    key: (Class, &'static str),
    expected: Duration,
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

/// Sets a running job's cancel flag when its caller's future goes (after the answer, too,
/// when the job is over and no longer looks).
struct CancelOnDrop(Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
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

/// How long a job waits before it is served ahead of the classes before its own.
pub const AGED: Duration = Duration::from_millis(500);

/// Job times kept per class and operation.
const TIMES_KEPT: usize = 16;
/// How long a job time counts for the estimate.
const TIMES_FORGOTTEN: Duration = Duration::from_secs(30);
/// Fewer recent times than this say too little: the first estimate is taken instead (a server
/// that knows little admits rather than refuses: a job admitted wrongly is cancelled at its
/// deadline, one refused wrongly is a part not inspected).
const TIMES_FOR_MEDIAN: usize = 3;
/// The job time assumed for an operation with no recent job.
const FIRST_ESTIMATE: Duration = Duration::from_millis(10);

impl Queues {
    /// The job to run next: the longest-waiting one past [`AGED`], else the oldest of the
    /// first class that has one.
    fn next(&mut self) -> Option<Job> {
        let now = Instant::now();
        let aged = self
            .waiting
            .iter()
            .enumerate()
            .filter_map(|(class, queue)| Some((class, queue.front()?.queued_at)))
            .filter(|(_, queued_at)| now.duration_since(*queued_at) > AGED)
            .min_by_key(|(_, queued_at)| *queued_at)
            .map(|(class, _)| class);
        match aged {
            Some(class) => self.waiting[class].pop_front(),
            None => self.waiting.iter_mut().find_map(VecDeque::pop_front),
        }
    }
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, Queues> {
        self.queues.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Queues `work` behind the jobs of its class, `expected` to take that long.
    fn push(
        self: &Arc<Self>,
        context: &JobContext,
        expected: Duration,
        work: Box<dyn FnOnce() + Send>,
    ) -> Ticket {
        let class = context.class;
        let key = (class, context.operation);
        let mut queues = self.lock();
        queues.next_id += 1;
        let id = queues.next_id;
        queues.waiting[class as usize].push_back(Job {
            id,
            queued_at: Instant::now(),
            key,
            expected,
            work,
        });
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
                    if let Some(job) = queues.next() {
                        queues
                            .running
                            .insert(job.id, (Instant::now(), job.expected));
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
            self.record(job.key, started.elapsed());
            self.lock().running.remove(&job.id);
        }
    }

    fn times(&self) -> std::sync::MutexGuard<'_, JobTimes> {
        self.times.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// How long a job of this class and operation takes, from the recent ones.
    fn estimate(&self, key: (Class, &'static str)) -> Duration {
        let now = Instant::now();
        let mut times = self.times();
        let Some(kept) = times.get_mut(&key) else {
            return FIRST_ESTIMATE;
        };
        kept.retain(|(when, _)| now.duration_since(*when) < TIMES_FORGOTTEN);
        let mut recent: Vec<Duration> = kept.iter().map(|(_, took)| *took).collect();
        recent.sort_unstable();
        match recent.len() {
            count if count < TIMES_FOR_MEDIAN => FIRST_ESTIMATE,
            count => recent[count / 2],
        }
    }

    fn record(&self, key: (Class, &'static str), took: Duration) {
        let mut times = self.times();
        let kept = times.entry(key).or_default();
        if kept.len() == TIMES_KEPT {
            kept.pop_front();
        }
        kept.push_back((Instant::now(), took));
    }

    /// How long a job of `class` queued now would wait for a worker: what is left of the
    /// running jobs and the jobs ahead of it (its own class and the ones served first), shared
    /// among the workers; nothing while a worker is free.
    fn expected_wait(&self, class: Class) -> Duration {
        let queues = self.lock();
        let ahead = queues.waiting[..=class as usize].iter().flatten();
        if queues.running.len() + ahead.clone().count() < self.workers {
            return Duration::ZERO;
        }
        let now = Instant::now();
        let running: Duration = queues
            .running
            .values()
            .map(|(started, expected)| expected.saturating_sub(now.duration_since(*started)))
            .sum();
        let queued: Duration = ahead.map(|job| job.expected).sum();
        (running + queued).div_f64(self.workers as f64)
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
            times: Mutex::default(),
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

    /// How many jobs run at once.
    pub fn workers(&self) -> usize {
        self.shared.workers
    }

    /// How long a job of this context is expected to take, or a refusal at once of one that
    /// would not finish before its caller's deadline: the wait for a worker as the queue
    /// stands plus a typical job of its kind. Waiting anyway would use a worker for an answer
    /// nobody reads, and make every job behind it later too.
    fn admit(&self, context: &JobContext) -> Result<Duration, ServiceError> {
        let expected = self.shared.estimate((context.class, context.operation));
        let Some(deadline) = context.deadline else {
            return Ok(expected);
        };
        let left = deadline.saturating_duration_since(Instant::now());
        let needed = self.shared.expected_wait(context.class) + expected;
        if needed > left {
            return Err(ServiceError::DeadlineUnreachable {
                needed_ms: needed.as_millis() as u64,
                left_ms: left.as_millis() as u64,
            });
        }
        Ok(expected)
    }

    /// Runs `job` off the async threads, in the turn of the caller's [`JobContext`]. A panic in
    /// the job becomes an internal error.
    pub async fn run<T: Send + 'static>(
        &self,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, ServiceError> {
        self.run_cancellable(move |_| job()).await
    }

    /// [`CpuPool::run`] for a job that can stop early: its [`Cancel`] is set when the caller
    /// stops waiting (this future is dropped: the request's deadline passed or its client went
    /// away), and the job checks it between its units of work.
    pub async fn run_cancellable<T: Send + 'static>(
        &self,
        job: impl FnOnce(&Cancel) -> T + Send + 'static,
    ) -> Result<T, ServiceError> {
        let context = JobContext::current();
        let expected = self.admit(&context)?;
        let (sender, outcome) = oneshot::channel();
        let span = Span::current();
        let cancel = Cancel::new();
        let _cancel_when_dropped = CancelOnDrop(cancel.clone());
        let ticket = self.shared.push(
            &context,
            expected,
            Box::new(move || {
                let _entered = span.enter();
                let _ = sender.send(catch_unwind(AssertUnwindSafe(|| job(&cancel))));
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
mod tests;
