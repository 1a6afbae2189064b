//! `rovis-load`: drives a rovisd on this machine with concurrent gRPC clients and prints
//! throughput, latency percentiles and the shed rate per concurrency level.

use std::time::Duration;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use rovis_client::{ClientOptions, proto as pb};
use rovis_load::{Goals, IdleStreams, Level, LevelReport, Operation, Robot, run_level};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum OperationName {
    /// SegmentAndRecognize on a camera's newest frame (`--camera`, `--roi`).
    Segment,
    /// Inspect a task on a camera's newest frame (`--task`, `--inspect-camera`).
    Inspect,
}

/// Measures a running rovisd under concurrent load: for each operation and each client count,
/// clients on their own connections call it back to back for `--seconds` (at most
/// `--max-calls` calls), optionally while `--idle-streams` server streams are held open.
/// Only servers on this machine are accepted.
#[derive(Debug, Parser)]
#[command(
    name = "rovis-load",
    version,
    after_help = "Example (release build, default configuration):\n  \
        cargo run --release --bin rovisd &\n  \
        cargo run --release -p rovis-load -- --clients 1,16,256 --idle-streams 1000\n\n\
        Goals printed at the end are the hardening issue's: 16 clients reach at least 1.7x the \
        throughput of one, and admitted calls keep p99 <= 1.5 x (16 / cores) x the one-client p50."
)]
struct Args {
    /// gRPC address of rovisd (loopback only).
    #[arg(long, env = "ROVIS_SERVER", default_value = rovis_client::DEFAULT_SERVER)]
    server: String,
    /// Bearer token, if the server requires one.
    #[arg(long, env = "ROVIS_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Operations to measure, in order.
    #[arg(long, value_delimiter = ',', default_value = "segment,inspect")]
    operations: Vec<OperationName>,
    /// Concurrent clients per level, in order.
    #[arg(long, value_delimiter = ',', default_value = "1,16,256")]
    clients: Vec<usize>,
    /// Length of each level.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Calls per level at most.
    #[arg(long, default_value_t = 50_000)]
    max_calls: usize,
    /// A shed client waits this long before calling again (milliseconds), doubling per shed in
    /// a row up to 1 s.
    #[arg(long, default_value_t = 20)]
    shed_backoff_ms: u64,
    /// Deadline of each call (milliseconds), sent as grpc-timeout.
    #[arg(long, default_value_t = 30_000)]
    timeout_ms: u64,
    /// StreamFrames streams to open (at the slowest rate) and hold unread during every level.
    #[arg(long, default_value_t = 0)]
    idle_streams: usize,
    /// Camera of the idle streams.
    #[arg(long, default_value = "bumblebee")]
    stream_camera: String,
    /// Camera for SegmentAndRecognize.
    #[arg(long, default_value = "bumblebee")]
    camera: String,
    /// ROI for SegmentAndRecognize: x,y,width,height (default: the fridge's bottles).
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 4,
        default_value = "345,86,309,539"
    )]
    roi: Vec<u32>,
    /// Task for Inspect.
    #[arg(long, default_value = "screw")]
    task: String,
    /// Camera for Inspect.
    #[arg(long, default_value = "workcell")]
    inspect_camera: String,
    /// Robot clients calling at a steady cadence from `--robot-address` during every level
    /// (start rovisd with that address in server.priority_clients to see priority at work).
    #[arg(long, default_value_t = 0)]
    robot_clients: usize,
    /// The robot clients' local address: a loopback address other than 127.0.0.1.
    #[arg(long, default_value = "127.0.0.2")]
    robot_address: std::net::IpAddr,
    /// Time between one robot client's calls (milliseconds).
    #[arg(long, default_value_t = 100)]
    robot_interval_ms: u64,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

#[derive(Debug, serde::Serialize)]
struct Report {
    server: String,
    cores: usize,
    idle_streams_opened: usize,
    idle_streams_refused: usize,
    levels: Vec<LevelReport>,
    goals: Vec<(&'static str, Goals)>,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let options = ClientOptions {
        token: args.token.clone(),
        timeout: Duration::from_millis(args.timeout_ms),
        ..ClientOptions::new(args.server.clone())
    };
    let cores = std::thread::available_parallelism().map_or(1, |count| count.get());
    let idle = if args.idle_streams > 0 {
        eprintln!(
            "opening {} idle streams of {} …",
            args.idle_streams, args.stream_camera
        );
        let idle = IdleStreams::open(&options, &args.stream_camera, args.idle_streams).await?;
        eprintln!(
            "  {} open, {} refused with RESOURCE_EXHAUSTED",
            idle.opened, idle.refused
        );
        Some(idle)
    } else {
        None
    };
    let [x, y, width, height] = args.roi[..] else {
        anyhow::bail!("--roi takes x,y,width,height");
    };
    let mut levels = Vec::new();
    let mut goals = Vec::new();
    for name in &args.operations {
        let operation = match name {
            OperationName::Segment => Operation::Segment {
                camera: args.camera.clone(),
                roi: pb::Rect {
                    x,
                    y,
                    width,
                    height,
                },
            },
            OperationName::Inspect => Operation::Inspect {
                task: args.task.clone(),
                camera: args.inspect_camera.clone(),
            },
        };
        let mut these = Vec::new();
        for &clients in &args.clients {
            eprintln!(
                "{}: {clients} clients for {} s …",
                operation.name(),
                args.seconds
            );
            let level = Level {
                clients,
                duration: Duration::from_secs_f64(args.seconds),
                max_calls: args.max_calls,
                shed_backoff: Duration::from_millis(args.shed_backoff_ms),
                robot: (args.robot_clients > 0).then(|| Robot {
                    clients: args.robot_clients,
                    address: args.robot_address,
                    interval: Duration::from_millis(args.robot_interval_ms),
                }),
            };
            let report = run_level(&options, &operation, &level)
                .await
                .with_context(|| format!("{} with {clients} clients", operation.name()))?;
            these.push(report);
        }
        goals.push((operation.name(), Goals::judge(&these, cores)));
        levels.extend(these);
    }
    print_table(&levels);
    for (operation, goal) in &goals {
        print_goals(operation, goal);
    }
    let report = Report {
        server: args.server,
        cores,
        idle_streams_opened: idle.as_ref().map_or(0, |idle| idle.opened),
        idle_streams_refused: idle.as_ref().map_or(0, |idle| idle.refused),
        levels,
        goals,
    };
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    drop(idle);
    Ok(())
}

fn print_table(levels: &[LevelReport]) {
    println!(
        "{:<20} {:>7} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9} {:>7} {:>7}",
        "operation",
        "clients",
        "ok",
        "req/s",
        "p50 ms",
        "p99 ms",
        "max ms",
        "shed",
        "shed %",
        "failed"
    );
    for level in levels {
        println!(
            "{:<20} {:>7} {:>8} {:>8.1} {:>8.1} {:>9.1} {:>9.1} {:>9} {:>7.1} {:>7}",
            level.operation,
            level.clients,
            level.ok,
            level.throughput,
            level.p50_ms,
            level.p99_ms,
            level.max_ms,
            level.shed,
            level.shed_rate * 100.0,
            level.failed + level.deadline_exceeded,
        );
        if let Some(failure) = &level.first_failure {
            println!("  first failure: {failure}");
        }
        if let Some(robot) = &level.robot {
            println!(
                "  robot: {} ok, {} refused, p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
                robot.ok, robot.refused, robot.p50_ms, robot.p99_ms, robot.max_ms
            );
        }
    }
}

fn print_goals(operation: &str, goals: &Goals) {
    if let Some(scaling) = goals.scaling_16 {
        let verdict = if scaling >= 1.7 { "met" } else { "MISSED" };
        println!(
            "{operation}: 16 clients give {scaling:.2}x one client's throughput (goal >= 1.7x: {verdict})"
        );
    }
    if let Some(bound) = goals.p99_bound_ms {
        if goals.p99_over_bound.is_empty() {
            println!("{operation}: every level's admitted p99 within {bound:.1} ms (met)");
        } else {
            println!(
                "{operation}: admitted p99 above {bound:.1} ms at {:?} clients (MISSED)",
                goals.p99_over_bound
            );
        }
    }
}
