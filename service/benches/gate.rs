//! The activation gate on a golden set of 14 MP workcell frames (40 under `cargo bench`, 4 in
//! the smoke run): ActivateTask with dry_run in process, judging a new version of the housing
//! task beside the active one (each image read from the database, decoded and inspected twice
//! on the CPU pool), against the straightforward script over the same PNGs: decode each with
//! OpenCV and run both versions one after the other on one thread. The target is at most 15 s
//! for 40 images on a 2-core machine.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::collections::HashMap;
use std::hint::black_box;
use std::time::Duration;

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group};
use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::Config;
use rovis_service::inspection::{activate_task, built_in_tasks, put_golden_image, put_task};
use rovis_service::server::{Started, start};
use rovis_vision::Cancel;
use rovis_vision::encoding::{ImageFormat, decode, encode};
use rovis_vision::inspect::{Task, Template, run};

struct Fixture {
    runtime: tokio::runtime::Runtime,
    started: Started,
    _data: tempfile::TempDir,
    /// The golden set as stored (lossless PNG).
    pngs: Vec<Vec<u8>>,
    templates: HashMap<String, Template>,
    housing: Task,
}

fn images() -> u64 {
    if std::env::args().any(|argument| argument == "--bench") {
        40
    } else {
        4
    }
}

/// The embedded default (the workcell camera and its four tasks) with a golden set for the
/// housing task and a second version of it to judge.
fn fixture() -> Fixture {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let data = tempfile::tempdir().expect("data directory");
    let mut config = Config::default();
    config.storage.data_dir = data.path().to_owned();
    let started = runtime
        .block_on(start(config, None))
        .expect("the default configuration starts");
    let mut pngs = Vec::new();
    for index in 0..images() {
        let (scene, label) =
            rovis_sim::headlamp::workcell_frame(index, 1, 1).expect("a workcell frame");
        let png = encode(&scene.image, ImageFormat::Png).expect("png");
        let request = pb::PutGoldenImageRequest {
            task: "housing".into(),
            name: format!("frame-{index:02}"),
            image: Some(pb::Image {
                encoding: pb::ImageEncoding::Png as i32,
                data: png.clone(),
                ..Default::default()
            }),
            expected_passed: rovis_sim::headlamp::rejected_by(label) != Some("housing"),
            ..Default::default()
        };
        runtime
            .block_on(put_golden_image(&started.state, &request))
            .expect("a golden image");
        pngs.push(png);
    }
    let housing = built_in_tasks()
        .expect("the shipped tasks")
        .into_iter()
        .find(|(name, _)| *name == "housing")
        .expect("the housing task")
        .1;
    let document = housing.to_toml().expect("a document").replacen(
        "description = \"",
        "description = \"v2: ",
        1,
    );
    runtime
        .block_on(put_task(
            &started.state,
            &pb::PutTaskRequest {
                document,
                format: pb::TaskFormat::Toml as i32,
            },
        ))
        .expect("a second version");
    Fixture {
        runtime,
        started,
        _data: data,
        pngs,
        templates: rovis_sim::headlamp::workcell_templates().expect("templates"),
        housing,
    }
}

impl Fixture {
    fn gate(&self) -> pb::GateReport {
        let request = pb::ActivateTaskRequest {
            name: "housing".into(),
            version: 2,
            dry_run: true,
            force: false,
            ..Default::default()
        };
        let answer = self
            .runtime
            .block_on(activate_task(&self.started.state, &request))
            .expect("the gate's report");
        let report = answer.gate.expect("a report");
        assert_eq!(report.images as usize, self.pngs.len());
        black_box(report)
    }

    /// The script: decode each PNG and run both versions, one thread, one image after another.
    fn script(&self) -> usize {
        let mut passed = 0;
        for png in &self.pngs {
            let image = decode(png).expect("decodes");
            for _version in 0..2 {
                let result =
                    run(&self.housing, &image, &self.templates, &Cancel::never()).expect("runs");
                passed += usize::from(result.passed);
            }
            black_box(image.cols());
        }
        passed
    }
}

fn benchmarks(criterion: &mut Criterion) {
    let fixture = fixture();
    let mut group = criterion.benchmark_group("gate_housing_golden_set");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(1));
    group.bench_function("activate_dry_run", |bencher| {
        bencher.iter(|| fixture.gate())
    });
    group.bench_function("script_decode_and_run", |bencher| {
        bencher.iter(|| fixture.script())
    });
    group.finish();
}

fn summary() {
    let fixture = fixture();
    let report = fixture.gate();
    assert!(
        report.passed,
        "the shipped task passes its own workcell cycle"
    );
    let (gate, script) = common::medians_alternated(
        3,
        || {
            fixture.gate();
        },
        || {
            fixture.script();
        },
    );
    println!(
        "summary: the gate over {} golden images of 14 MP (housing, new version beside the \
         active one): {:.1} s in rovisd (target 15 s), {:.1} s for the one-thread script \
         (decode and run both); rovisd {:.2}x the script's time",
        fixture.pngs.len(),
        gate.as_secs_f64(),
        script.as_secs_f64(),
        gate.as_secs_f64() / script.as_secs_f64(),
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
