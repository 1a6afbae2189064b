//! A load generator for rovisd: closed-loop gRPC clients, each on its own connection, calling
//! one operation as fast as the server answers, for a bounded time and count; optionally with
//! many idle server streams held open at the same time. It measures what a cell's clients would
//! see (throughput of answered calls, latency percentiles of the admitted ones, the share shed
//! with RESOURCE_EXHAUSTED) and refuses any server that is not on this machine: it is a
//! measuring instrument, not a way to flood someone else's service.

use std::net::IpAddr;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use futures::future::join_all;
use rovis_client::{ClientError, ClientOptions, RovisClient, proto as pb};
use serde::Serialize;

/// Idle streams per connection: below the 200 concurrent streams a hyper server grants one
/// HTTP/2 connection by default.
const STREAMS_PER_CONNECTION: usize = 100;

/// The longest a shed client backs off (the Retry-After rovisd's HTTP answers carry).
pub const MAX_BACKOFF: Duration = Duration::from_secs(1);

/// What each client calls.
#[derive(Debug, Clone)]
pub enum Operation {
    /// SegmentAndRecognize (closed loop) on a camera's newest frame.
    Segment { camera: String, roi: pb::Rect },
    /// Inspect a task on a camera's newest frame.
    Inspect { task: String, camera: String },
}

impl Operation {
    /// The name shown in reports.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Segment { .. } => "SegmentAndRecognize",
            Self::Inspect { .. } => "Inspect",
        }
    }

    async fn call(&self, client: &RovisClient) -> Result<(), ClientError> {
        let camera = |camera_id: &str| pb::FrameSource {
            source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                camera_id: camera_id.to_owned(),
                eye: pb::Eye::Unspecified.into(),
            })),
        };
        match self {
            Self::Segment { camera: id, roi } => client
                .segment_and_recognize(pb::SegmentAndRecognizeRequest {
                    source: Some(camera(id)),
                    roi: Some(*roi),
                    ..Default::default()
                })
                .await
                .map(drop),
            Self::Inspect { task, camera: id } => client
                .inspect(pb::InspectRequest {
                    task: task.clone(),
                    source: Some(camera(id)),
                    ..Default::default()
                })
                .await
                .map(drop),
        }
    }
}

/// How one load level runs.
#[derive(Debug, Clone)]
pub struct Level {
    pub clients: usize,
    /// The level ends after this long…
    pub duration: Duration,
    /// …or after this many calls in all, whichever comes first.
    pub max_calls: usize,
    /// A shed client waits this long before its next call, doubling with each shed in a row
    /// up to [`MAX_BACKOFF`] and starting again after an answer, as gRPC's retry policy does;
    /// without it the shed calls would only measure how fast the generator can spin, on the
    /// same cores as the server.
    pub shed_backoff: Duration,
    /// Clients calling at a steady cadence from another address alongside the crowd, as a
    /// robot controller does; the server under test names that address in
    /// `server.priority_clients` to show that its calls keep their latency.
    pub robot: Option<Robot>,
}

/// The robot's clients of a level.
#[derive(Debug, Clone)]
pub struct Robot {
    pub clients: usize,
    /// A loopback address other than the crowd's (127.0.0.2, say).
    pub address: IpAddr,
    /// Time between one client's calls.
    pub interval: Duration,
}

/// What the robot's calls met.
#[derive(Debug, Clone, Serialize)]
pub struct RobotReport {
    pub ok: usize,
    pub refused: usize,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// What one level measured.
#[derive(Debug, Clone, Serialize)]
pub struct LevelReport {
    pub operation: &'static str,
    pub clients: usize,
    pub seconds: f64,
    /// Calls answered OK.
    pub ok: usize,
    /// Calls refused with RESOURCE_EXHAUSTED (shed by admission).
    pub shed: usize,
    /// Calls that ran out of their deadline.
    pub deadline_exceeded: usize,
    /// Any other failure, with the first one's text.
    pub failed: usize,
    pub first_failure: Option<String>,
    /// OK calls per second.
    pub throughput: f64,
    /// Latency of OK calls, milliseconds.
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    /// shed / every call made.
    pub shed_rate: f64,
    /// The robot's calls during the level, when it had one.
    pub robot: Option<RobotReport>,
}

/// Connects one client; the server must be on this machine.
pub async fn connect(options: &ClientOptions) -> anyhow::Result<RovisClient> {
    ensure_loopback(&options.server)?;
    RovisClient::connect(options.clone())
        .await
        .with_context(|| format!("connecting to {}", options.server))
}

/// Connects `count` clients at once, each on its own connection.
async fn connect_many(options: &ClientOptions, count: usize) -> anyhow::Result<Vec<RovisClient>> {
    join_all((0..count).map(|_| connect(options)))
        .await
        .into_iter()
        .collect()
}

/// Refuses a server address whose host is not a loopback address or `localhost`.
pub fn ensure_loopback(server: &str) -> anyhow::Result<()> {
    let uri: tonic::transport::Uri = server
        .parse()
        .with_context(|| format!("{server} is not a URL such as http://127.0.0.1:50051"))?;
    let host = uri.host().unwrap_or_default();
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let loopback = host.eq_ignore_ascii_case("localhost")
        || host
            .parse::<IpAddr>()
            .is_ok_and(|address| address.is_loopback());
    if !loopback {
        bail!(
            "{server}: the load generator only drives a rovisd on this machine (a loopback \
             address or localhost)"
        );
    }
    Ok(())
}

#[derive(Debug, Default)]
struct ClientTally {
    latencies: Vec<Duration>,
    shed: usize,
    deadline_exceeded: usize,
    failed: usize,
    first_failure: Option<String>,
}

/// Runs one level: `level.clients` clients, each on its own connection, call `operation` in
/// a closed loop until the time or the call budget is spent. Each client's first call (the
/// robots' too) warms its connection and the camera, and is not counted.
pub async fn run_level(
    options: &ClientOptions,
    operation: &Operation,
    level: &Level,
) -> anyhow::Result<LevelReport> {
    let clients = connect_many(options, level.clients).await?;
    let robots = match &level.robot {
        Some(robot) => {
            let options = ClientOptions {
                local_address: Some(robot.address),
                ..options.clone()
            };
            connect_many(&options, robot.clients).await?
        }
        None => Vec::new(),
    };
    // After the pause between levels an on-demand camera has gone idle, and its first frame
    // (a 14 MP render) is start-up, not the steady state this measures.
    join_all(
        clients
            .iter()
            .chain(&robots)
            .map(|client| operation.call(client)),
    )
    .await;
    let calls = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let started = Instant::now();
    let deadline = started + level.duration;
    let robot_calls = join_all(robots.iter().map(|client| async move {
        let interval = level
            .robot
            .as_ref()
            .map_or(Duration::ZERO, |robot| robot.interval);
        let mut ticks = tokio::time::interval(interval);
        ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut tally = ClientTally::default();
        loop {
            ticks.tick().await;
            if Instant::now() >= deadline {
                break tally;
            }
            let sent = Instant::now();
            match operation.call(client).await {
                Ok(()) => tally.latencies.push(sent.elapsed()),
                Err(error) => {
                    tally.failed += 1;
                    tally.first_failure.get_or_insert_with(|| error.to_string());
                }
            }
        }
    }));
    let crowd = join_all(clients.iter().map(|client| {
        let calls = calls.clone();
        async move {
            let mut tally = ClientTally::default();
            let mut backoff = level.shed_backoff;
            while Instant::now() < deadline
                && calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed) < level.max_calls
            {
                let sent = Instant::now();
                match operation.call(client).await {
                    Ok(()) => {
                        tally.latencies.push(sent.elapsed());
                        backoff = level.shed_backoff;
                    }
                    Err(error) => match error.code() {
                        Some(tonic::Code::ResourceExhausted) => {
                            tally.shed += 1;
                            tokio::time::sleep(backoff).await;
                            backoff = (backoff * 2).min(MAX_BACKOFF);
                        }
                        Some(tonic::Code::DeadlineExceeded) => tally.deadline_exceeded += 1,
                        _ => {
                            tally.failed += 1;
                            tally.first_failure.get_or_insert_with(|| error.to_string());
                        }
                    },
                }
            }
            tally
        }
    }));
    let (tallies, robot_tallies) = futures::join!(crowd, robot_calls);
    let seconds = started.elapsed().as_secs_f64();
    let robot = level.robot.as_ref().map(|_| {
        let (latencies, total) = merge(robot_tallies);
        RobotReport {
            ok: latencies.count,
            refused: total.failed,
            p50_ms: latencies.p50_ms,
            p99_ms: latencies.p99_ms,
            max_ms: latencies.max_ms,
        }
    });
    let (latencies, total) = merge(tallies);
    let ok = latencies.count;
    let made = ok + total.shed + total.deadline_exceeded + total.failed;
    Ok(LevelReport {
        operation: operation.name(),
        clients: level.clients,
        seconds,
        ok,
        shed: total.shed,
        deadline_exceeded: total.deadline_exceeded,
        failed: total.failed,
        first_failure: total.first_failure,
        throughput: ok as f64 / seconds,
        p50_ms: latencies.p50_ms,
        p99_ms: latencies.p99_ms,
        max_ms: latencies.max_ms,
        shed_rate: if made == 0 {
            0.0
        } else {
            total.shed as f64 / made as f64
        },
        robot,
    })
}

/// The OK calls' latencies of several clients together.
#[derive(Debug)]
struct Latencies {
    count: usize,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
}

/// Sums several clients' tallies: their latencies summarised, their failures counted (the
/// returned tally's own latencies are empty).
fn merge(tallies: Vec<ClientTally>) -> (Latencies, ClientTally) {
    let mut latencies = Vec::new();
    let mut total = ClientTally::default();
    for tally in tallies {
        latencies.extend(tally.latencies);
        total.shed += tally.shed;
        total.deadline_exceeded += tally.deadline_exceeded;
        total.failed += tally.failed;
        total.first_failure = total.first_failure.or(tally.first_failure);
    }
    latencies.sort_unstable();
    let summary = Latencies {
        count: latencies.len(),
        p50_ms: percentile_ms(&latencies, 0.50),
        p99_ms: percentile_ms(&latencies, 0.99),
        max_ms: latencies.last().map_or(0.0, millis),
    };
    (summary, total)
}

fn millis(duration: &Duration) -> f64 {
    duration.as_secs_f64() * 1000.0
}

/// The nearest-rank percentile of sorted latencies, in milliseconds (0 when there are none).
pub fn percentile_ms(sorted: &[Duration], quantile: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = (quantile * sorted.len() as f64).ceil() as usize;
    millis(&sorted[rank.clamp(1, sorted.len()) - 1])
}

/// Server streams held open and never read, as many dashboards that stopped looking would.
#[derive(Debug)]
pub struct IdleStreams {
    _streams: Vec<tonic::Streaming<pb::StreamFramesResponse>>,
    pub opened: usize,
    pub refused: usize,
}

impl IdleStreams {
    /// Asks for `count` StreamFrames streams of `camera` at the slowest rate the server allows,
    /// over as few connections as HTTP/2 permits.
    pub async fn open(options: &ClientOptions, camera: &str, count: usize) -> anyhow::Result<Self> {
        let mut streams = Vec::new();
        let mut refused = 0;
        for chunk in 0..count.div_ceil(STREAMS_PER_CONNECTION) {
            let client = connect(options).await?;
            let size = STREAMS_PER_CONNECTION.min(count - chunk * STREAMS_PER_CONNECTION);
            let opened = join_all((0..size).map(|_| {
                client.stream_frames(pb::StreamFramesRequest {
                    camera_id: camera.to_owned(),
                    encoding: pb::ImageEncoding::Jpeg.into(),
                    max_rate_hz: 0.001,
                    ..Default::default()
                })
            }))
            .await;
            for stream in opened {
                match stream {
                    Ok(stream) => streams.push(stream),
                    Err(error) if error.code() == Some(tonic::Code::ResourceExhausted) => {
                        refused += 1;
                    }
                    Err(error) => return Err(error).context("opening an idle stream"),
                }
            }
        }
        Ok(Self {
            opened: streams.len(),
            _streams: streams,
            refused,
        })
    }
}

/// The hardening issue's goals, judged from the levels of one operation.
#[derive(Debug, Clone, Serialize)]
pub struct Goals {
    /// Throughput at 16 clients over throughput at 1 (goal ≥ 1.7 on 2 cores).
    pub scaling_16: Option<f64>,
    /// The p99 bound for admitted calls: 1.5 × (16 / cores) × the one-client p50.
    pub p99_bound_ms: Option<f64>,
    /// Levels whose admitted p99 exceeds the bound.
    pub p99_over_bound: Vec<usize>,
}

impl Goals {
    pub fn judge(levels: &[LevelReport], cores: usize) -> Self {
        let at = |clients: usize| levels.iter().find(|level| level.clients == clients);
        let one = at(1);
        let scaling_16 = one
            .zip(at(16))
            .filter(|(one, _)| one.throughput > 0.0)
            .map(|(one, sixteen)| sixteen.throughput / one.throughput);
        let p99_bound_ms = one.map(|one| 1.5 * (16.0 / cores as f64) * one.p50_ms);
        let p99_over_bound = p99_bound_ms.map_or_else(Vec::new, |bound| {
            levels
                .iter()
                .filter(|level| level.clients > 1 && level.p99_ms > bound)
                .map(|level| level.clients)
                .collect()
        });
        Self {
            scaling_16,
            p99_bound_ms,
            p99_over_bound,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_servers_on_this_machine_are_driven() {
        for server in [
            "http://127.0.0.1:50051",
            "http://127.4.5.6:1",
            "http://localhost:50051",
            "https://[::1]:50051",
        ] {
            assert!(ensure_loopback(server).is_ok(), "{server}");
        }
        for server in [
            "http://10.0.0.5:50051",
            "http://example.com:50051",
            "http://[2001:db8::1]:1",
            "not a url",
        ] {
            assert!(ensure_loopback(server).is_err(), "{server}");
        }
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let sorted: Vec<Duration> = (1..=100).map(Duration::from_millis).collect();
        assert_eq!(percentile_ms(&sorted, 0.50), 50.0);
        assert_eq!(percentile_ms(&sorted, 0.99), 99.0);
        assert_eq!(percentile_ms(&sorted[..1], 0.99), 1.0);
        assert_eq!(percentile_ms(&[], 0.5), 0.0);
    }

    fn level(clients: usize, throughput: f64, p50_ms: f64, p99_ms: f64) -> LevelReport {
        LevelReport {
            operation: "SegmentAndRecognize",
            clients,
            seconds: 1.0,
            ok: 1,
            shed: 0,
            deadline_exceeded: 0,
            failed: 0,
            first_failure: None,
            throughput,
            p50_ms,
            p99_ms,
            max_ms: p99_ms,
            shed_rate: 0.0,
            robot: None,
        }
    }

    #[test]
    fn goals_compare_against_the_one_client_level() {
        let levels = [
            level(1, 100.0, 10.0, 12.0),
            level(16, 180.0, 80.0, 110.0),
            level(256, 170.0, 90.0, 130.0),
        ];
        let goals = Goals::judge(&levels, 2);
        assert_eq!(goals.scaling_16, Some(1.8));
        assert_eq!(goals.p99_bound_ms, Some(120.0));
        assert_eq!(goals.p99_over_bound, vec![256]);
    }
}
