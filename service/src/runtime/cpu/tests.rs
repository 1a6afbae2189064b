//! The CPU pool: bounded workers and queue, cancellation when the caller leaves, OpenCV's
//! threads.

use std::sync::atomic::Ordering;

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
            ..JobContext::REQUEST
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
async fn a_stream_job_that_waited_past_its_age_goes_before_a_flood_of_requests() {
    let pool = pool(1);
    let (release, busy) = occupy(&pool).await;
    let order = Arc::new(Mutex::new(Vec::new()));
    let queue = |class: Class, label: &'static str| {
        let (job_pool, order) = (pool.clone(), order.clone());
        let context = JobContext {
            class,
            ..JobContext::REQUEST
        };
        tokio::spawn(context.scope(async move {
            job_pool
                .run(move || order.lock().unwrap().push(label))
                .await
                .unwrap();
        }))
    };
    let trigger = queue(Class::Stream, "trigger");
    wait_for_queued(&pool, 1).await;
    // The trigger ages while the worker is busy; then the flood arrives.
    let aged_at = Instant::now() + AGED + Duration::from_millis(50);
    tokio::time::sleep_until(aged_at.into()).await;
    let flood: Vec<_> = (0..5).map(|_| queue(Class::Request, "request")).collect();
    wait_for_queued(&pool, 6).await;
    drop(release);
    busy.await.unwrap();
    trigger.await.unwrap();
    for request in flood {
        request.await.unwrap();
    }
    assert_eq!(
        order.lock().unwrap()[0],
        "trigger",
        "{:?}",
        order.lock().unwrap()
    );
}

#[tokio::test]
async fn a_job_that_cannot_meet_its_deadline_is_refused_before_it_queues() {
    let pool = pool(1);
    // Enough jobs of 100 ms for an estimate (fewer say too little to refuse by).
    for _ in 0..TIMES_FOR_MEDIAN {
        pool.run(|| std::thread::sleep(Duration::from_millis(100)))
            .await
            .unwrap();
    }
    let (release, busy) = occupy(&pool).await;
    let ran = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let context = JobContext {
        deadline: Some(Instant::now() + Duration::from_millis(30)),
        ..JobContext::REQUEST
    };
    let flag = ran.clone();
    // Refused at once: a job that queued instead would wait for ever behind the held one.
    let refused = tokio::time::timeout(
        Duration::from_secs(10),
        context.scope(pool.run(move || flag.store(true, Ordering::SeqCst))),
    )
    .await
    .expect("refused at once, not queued behind the held worker")
    .unwrap_err();
    assert!(
        matches!(refused, ServiceError::DeadlineUnreachable { left_ms, needed_ms } if left_ms <= 30 && needed_ms > left_ms),
        "{refused:?}"
    );
    assert_eq!(refused.code(), crate::error::ErrorCode::ResourceExhausted);
    assert_eq!(pool.shared.queued.get(), 0);
    // With time enough the same job waits its turn and runs.
    let patient = JobContext {
        deadline: Some(Instant::now() + Duration::from_secs(10)),
        ..JobContext::REQUEST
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

/// What the gate gives an Inspect with a deadline `millis` from now.
fn inspect_within(millis: u64) -> JobContext {
    JobContext {
        deadline: Some(Instant::now() + Duration::from_millis(millis)),
        operation: operation_name("/rovis.v1.InspectionService/Inspect"),
        ..JobContext::REQUEST
    }
}

#[tokio::test]
async fn one_long_job_does_not_lock_an_idle_server_out() {
    let pool = pool(1);
    let inspect = inspect_within(10_000);
    // The first Inspect after a start is a long one: it says too little to refuse by.
    inspect
        .scope(pool.run(|| std::thread::sleep(Duration::from_millis(400))))
        .await
        .unwrap();
    let served = inspect_within(50).scope(pool.run(|| "served")).await;
    assert_eq!(served.unwrap(), "served");
    for millis in [2, 2, 2, 2, 400] {
        inspect
            .scope(pool.run(move || std::thread::sleep(Duration::from_millis(millis))))
            .await
            .unwrap();
    }
    // A moving average would now expect about 80 ms of every Inspect; the median of
    // the recent ones is still 2 ms, so a 50 ms deadline on the idle pool is admitted.
    let served = inspect_within(50).scope(pool.run(|| "served")).await;
    assert_eq!(served.unwrap(), "served");
    // The robot's class and other operations have estimates of their own.
    let robot = JobContext {
        class: Class::Priority,
        ..inspect_within(20)
    };
    assert_eq!(robot.scope(pool.run(|| "robot")).await.unwrap(), "robot");
}

#[tokio::test]
async fn a_running_job_stops_when_its_caller_leaves() {
    let pool = pool(1);
    let (started, running) = oneshot::channel();
    let caller = tokio::spawn({
        let pool = pool.clone();
        async move {
            pool.run_cancellable(move |cancel| {
                started.send(()).unwrap();
                // At most 100 s, far beyond the wait below, unless cancelled.
                let give_up = Instant::now() + Duration::from_secs(100);
                while !cancel.is_cancelled() && Instant::now() < give_up {
                    std::thread::sleep(Duration::from_millis(1));
                }
                cancel.is_cancelled()
            })
            .await
        }
    });
    running.await.unwrap();
    assert_eq!(pool.shared.active.get(), 1);
    let left = Instant::now();
    caller.abort();
    let _ = caller.await;
    while pool.shared.active.get() != 0 {
        assert!(
            left.elapsed() < Duration::from_secs(5),
            "the job still runs 5 s after its caller left"
        );
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    assert_eq!(pool.run(|| "next").await.unwrap(), "next");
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
