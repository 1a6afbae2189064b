//! What the replay archive costs an inspection: the housing task on the workcell camera's
//! 14 MP frames, in process, by a rovisd that archives every result (`keep = "all"`) and by
//! one with the archive off (`inspection.archive_max_mb = 0`), in the same run. The target:
//! archiving adds at most 2 ms to the inspection's p50.
//!
//! The summary paces the parts as a line does: after each archived inspection it waits for
//! the writer to finish (so neither server's inspection runs beside the other's writer), and
//! reports the writer's time per frame beside the two p50s; a line faster than that writer
//! drops archive records (counted in `rovis_archive_dropped_total`), never verdicts.
#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;
use std::time::{Duration, Instant};

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::Config;
use rovis_service::inspection::{built_in_tasks, inspect, put_task};
use rovis_service::server::{Started, start};

/// One rovisd with the housing task stored as `archived` (every result archived, or none
/// archived when the archive is off).
struct Server {
    started: Started,
    _data: tempfile::TempDir,
}

fn server(runtime: &tokio::runtime::Runtime, archive_max_mb: u64) -> Server {
    let data = tempfile::tempdir().expect("data directory");
    let mut config = Config::default();
    config.storage.data_dir = data.path().to_owned();
    config.inspection.archive_max_mb = archive_max_mb;
    let started = runtime
        .block_on(start(config, None))
        .expect("the default configuration starts");
    let housing = built_in_tasks()
        .expect("the shipped tasks")
        .into_iter()
        .find(|(name, _)| *name == "housing")
        .expect("the housing task")
        .1;
    let document = housing.to_toml().expect("a document").replacen(
        "name = \"housing\"",
        "name = \"archived\"",
        1,
    ) + "\n[archive]\nkeep = \"all\"\n";
    runtime
        .block_on(put_task(
            &started.state,
            &pb::PutTaskRequest {
                document,
                format: pb::TaskFormat::Toml as i32,
            },
        ))
        .expect("the archived task");
    Server {
        started,
        _data: data,
    }
}

impl Server {
    /// One production inspection of the camera's newest frame; its wall time.
    fn inspect(&self, runtime: &tokio::runtime::Runtime) -> Duration {
        let request = pb::InspectRequest {
            task: "archived".into(),
            source: Some(pb::FrameSource {
                source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                    camera_id: "workcell".into(),
                    eye: pb::Eye::Unspecified as i32,
                })),
            }),
            ..Default::default()
        };
        let started = Instant::now();
        let answer = runtime
            .block_on(inspect(&self.started.state, &request))
            .expect("an inspection");
        let took = started.elapsed();
        assert!(
            !answer.trial && answer.result_id != 0,
            "a production result"
        );
        black_box(answer);
        took
    }

    fn written(&self) -> u64 {
        self.started.state.metrics.archive.written.get()
    }

    /// Waits until the writer has archived `count` results in all.
    fn wait_written(&self, count: u64) {
        let deadline = Instant::now() + Duration::from_secs(120);
        while self.written() < count {
            assert!(Instant::now() < deadline, "the archive writer stalled");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

fn benchmarks(criterion: &mut Criterion) {
    let runtime = runtime();
    let (on, off) = (server(&runtime, 2048), server(&runtime, 0));
    let mut group = criterion.benchmark_group("inspect_housing_14mp_archive");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(2));
    group.bench_function("archive_all", |bencher| {
        bencher.iter(|| on.inspect(&runtime))
    });
    group.bench_function("archive_off", |bencher| {
        bencher.iter(|| off.inspect(&runtime))
    });
    group.finish();
}

fn median(mut samples: Vec<Duration>) -> Duration {
    samples.sort();
    samples[samples.len() / 2]
}

fn summary() {
    const PARTS: usize = 15;
    let runtime = runtime();
    let (on, off) = (server(&runtime, 2048), server(&runtime, 0));
    // A first inspection each: templates decoded, caches warm.
    on.inspect(&runtime);
    off.inspect(&runtime);
    on.wait_written(1);
    let (mut with, mut without, mut writer) = (Vec::new(), Vec::new(), Vec::new());
    for part in 0..PARTS {
        with.push(on.inspect(&runtime));
        let answered = Instant::now();
        on.wait_written(part as u64 + 2);
        writer.push(answered.elapsed());
        without.push(off.inspect(&runtime));
    }
    let (with, without, writer) = (median(with), median(without), median(writer));
    let added_ms = (with.as_secs_f64() - without.as_secs_f64()) * 1e3;
    println!(
        "summary: inspection p50 over {PARTS} parts of 14 MP (housing): {:.1} ms archiving every \
         result, {:.1} ms with the archive off: {added_ms:+.2} ms (target at most +2 ms), \
         {:.3}x; the writer takes {:.0} ms per frame after the answer (PNG and file, off the \
         inspection path)",
        with.as_secs_f64() * 1e3,
        without.as_secs_f64() * 1e3,
        with.as_secs_f64() / without.as_secs_f64(),
        writer.as_secs_f64() * 1e3,
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
