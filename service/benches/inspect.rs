//! A whole inspection of each of the paper's four tasks (the documents rovisd ships, parsed as
//! PutTask parses them) on a 14 MP workcell frame: what one Inspect costs on the CPU pool,
//! without the upload and decode around it. The summary gives each task's median on a good
//! assembly and on the defect it looks for, with the steps' share.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::collections::HashMap;
use std::hint::black_box;

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group};
use opencv::core::Mat;
use rovis_service::inspection::BUILT_IN_TASKS;
use rovis_service::inspection::document::TaskDocument;
use rovis_vision::inspect::{Task, Template, checks::region, run};
use rovis_vision::sim::headlamp::{HeadlampAssembly, Placement, TEMPLATES, Variation, headlamp};

struct Workcell {
    templates: HashMap<String, Template>,
    tasks: Vec<(&'static str, Task)>,
    good: Mat,
    /// Per task, an assembly with the defect it looks for.
    defective: HashMap<&'static str, Mat>,
}

fn workcell() -> Workcell {
    let nominal = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1)
        .expect("nominal")
        .image;
    let templates = TEMPLATES
        .iter()
        .map(|spec| {
            let template = Template {
                image: region(&nominal, spec.rect).expect("cut"),
                source_rect: spec.rect,
            };
            (spec.name.to_owned(), template)
        })
        .collect();
    let tasks = BUILT_IN_TASKS
        .iter()
        .map(|(name, document)| {
            let task = TaskDocument::from_toml(document)
                .and_then(|document| document.to_task(|_| true))
                .expect("the shipped task is valid");
            (*name, task)
        })
        .collect();
    let scene = |assembly: HeadlampAssembly, seed| {
        headlamp(&assembly, &Variation::WORKCELL, seed)
            .expect("scene")
            .image
    };
    let good = HeadlampAssembly::GOOD;
    let defective = HashMap::from([
        (
            "housing",
            scene(
                HeadlampAssembly {
                    ring_damaged: true,
                    ..good
                },
                12,
            ),
        ),
        (
            "screw",
            scene(
                HeadlampAssembly {
                    screw_height_px: 420.0,
                    ..good
                },
                13,
            ),
        ),
        (
            "lwr_drive",
            scene(
                HeadlampAssembly {
                    lwr: Placement::Displaced(40.0, -25.0),
                    ..good
                },
                14,
            ),
        ),
        (
            "bulb_holder",
            scene(
                HeadlampAssembly {
                    bulb_holder: Placement::Missing,
                    ..good
                },
                15,
            ),
        ),
    ]);
    Workcell {
        templates,
        tasks,
        good: scene(good, 11),
        defective,
    }
}

fn inspect(workcell: &Workcell, task: &Task, image: &Mat) -> bool {
    black_box(
        run(task, image, &workcell.templates)
            .expect("inspect")
            .passed,
    )
}

fn benchmarks(criterion: &mut Criterion) {
    let workcell = workcell();
    let mut group = criterion.benchmark_group("inspect_4608x3288");
    group.sample_size(10);
    for (name, task) in &workcell.tasks {
        group.bench_function(*name, |bencher| {
            bencher.iter(|| inspect(&workcell, task, &workcell.good))
        });
    }
    group.finish();
}

fn summary() {
    let workcell = workcell();
    for (name, task) in &workcell.tasks {
        let defective = &workcell.defective[name];
        assert!(
            inspect(&workcell, task, &workcell.good),
            "{name} passes good"
        );
        assert!(
            !inspect(&workcell, task, defective),
            "{name} fails its defect"
        );
        let good = common::median(7, || {
            inspect(&workcell, task, &workcell.good);
        });
        let bad = common::median(7, || {
            inspect(&workcell, task, defective);
        });
        let steps = run(task, &workcell.good, &workcell.templates)
            .expect("inspect")
            .steps
            .iter()
            .map(|step| format!("{} {:.0} ms", step.name, step.millis))
            .collect::<Vec<_>>()
            .join(", ");
        println!(
            "summary: inspect '{name}' on 4608x3288: {:.0} ms good (PASS), {:.0} ms defective (FAIL); steps: {steps}",
            good.as_secs_f64() * 1e3,
            bad.as_secs_f64() * 1e3,
        );
    }
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
