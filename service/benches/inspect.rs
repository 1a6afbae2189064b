//! A whole inspection of each of the paper's four tasks (the documents rovisd ships, parsed as
//! PutTask parses them) on a 14 MP workcell frame: what one Inspect costs on the CPU pool,
//! without the upload and decode around it. The summary gives each task's median on a good
//! assembly and on the defect it looks for, with the steps' share.
//!
//! OpenCV runs single-threaded here, as rovisd runs it (`server.opencv_threads = 1`: each job
//! on its worker alone); the summary adds a line with OpenCV's default threading, which is
//! what `server.opencv_threads = 0` gives a lone client.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::collections::HashMap;
use std::hint::black_box;

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use rovis_service::inspection::built_in_tasks;
use rovis_sim::headlamp::{HeadlampAssembly, Placement, Variation, headlamp, workcell_templates};
use rovis_vision::Cancel;
use rovis_vision::corners::grey;
use rovis_vision::encoding::{
    BayerPattern, ImageFormat, RawLayout, decode, encode, from_raw, to_bayer,
};
use rovis_vision::inspect::checks::{circle, region};
use rovis_vision::inspect::{StepKind, Task, Template, preprocess, run};

struct Workcell {
    templates: HashMap<String, Template>,
    tasks: Vec<(&'static str, Task)>,
    good: Mat,
    /// Per task, an assembly with the defect it looks for.
    defective: HashMap<&'static str, Mat>,
}

fn workcell() -> Workcell {
    let templates = workcell_templates().expect("templates");
    let tasks = built_in_tasks().expect("the shipped tasks are valid");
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
        run(task, image, &workcell.templates, &Cancel::never())
            .expect("inspect")
            .passed,
    )
}

/// The housing task as one writes it first with OpenCV: matchTemplate of the ring over the
/// same neighbourhood at full resolution and minMaxLoc, then the same preprocessing and circle
/// check, the template's circle measured at every call (`circle`, no stored reference).
fn straightforward_housing(workcell: &Workcell, image: &Mat) -> bool {
    let (_, task) = workcell
        .tasks
        .iter()
        .find(|(name, _)| *name == "housing")
        .expect("the shipped housing task");
    let (StepKind::Locate(locate), StepKind::Circle(ring)) =
        (&task.steps[0].kind, &task.steps[1].kind)
    else {
        panic!("housing locates the ring, then checks its circle");
    };
    let (template, locate, before, circle_params) = (
        &locate.template,
        locate.params(),
        ring.preprocess(),
        ring.params(),
    );
    let template = &workcell.templates[template.as_str()];
    let expected = template.source_rect;
    let radius = locate.radius_px as i32;
    let window = Rect::new(
        expected.x - radius,
        expected.y - radius,
        expected.width + 2 * radius,
        expected.height + 2 * radius,
    );
    let at = common::match_template_peak(
        &grey(&region(image, window).expect("window")).expect("grey"),
        &grey(&template.image).expect("grey"),
    );
    let found = Rect::new(
        window.x + at.x,
        window.y + at.y,
        expected.width,
        expected.height,
    );
    let seen = preprocess(&region(image, found).expect("region"), &before).expect("preprocess");
    let wanted = preprocess(&template.image, &before).expect("preprocess");
    black_box(
        circle(&seen, &wanted, &circle_params)
            .expect("circle")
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
    let mut good_medians = HashMap::new();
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
        let steps = run(task, &workcell.good, &workcell.templates, &Cancel::never())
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
        good_medians.insert(*name, good);
    }
    // Against the straightforward way, in the same run.
    assert!(
        straightforward_housing(&workcell, &workcell.good),
        "the straightforward housing check passes good"
    );
    let rovis = good_medians["housing"];
    let straightforward = common::median(7, || {
        straightforward_housing(&workcell, &workcell.good);
    });
    println!(
        "summary: 'housing' the straightforward way (full-resolution matchTemplate over the same neighbourhood, the template's circle measured per call): {:.0} ms, rovis {:.0} ms ({:.1}x)",
        straightforward.as_secs_f64() * 1e3,
        rovis.as_secs_f64() * 1e3,
        straightforward.as_secs_f64() / rovis.as_secs_f64(),
    );
    // An upload costs its decode on top: the frame as a camera would send it.
    let mut jpeg_ms = f64::NAN;
    for format in [ImageFormat::Jpeg { quality: 95 }, ImageFormat::Png] {
        let bytes = encode(&workcell.good, format).expect("encode");
        let decoding = common::median(7, || {
            black_box(decode(&bytes).expect("decode"));
        });
        if matches!(format, ImageFormat::Jpeg { .. }) {
            jpeg_ms = decoding.as_secs_f64() * 1e3;
        }
        println!(
            "summary: decoding the 4608x3288 frame uploaded as {format:?} ({:.1} MB): {:.0} ms",
            bytes.len() as f64 / 1e6,
            decoding.as_secs_f64() * 1e3,
        );
    }
    // Or as the sensor reads it out: an RGGB mosaic, demosaiced on arrival.
    let mosaic = to_bayer(&workcell.good, BayerPattern::Rggb).expect("mosaic");
    let (width, height) = (workcell.good.cols() as u32, workcell.good.rows() as u32);
    let demosaicing = common::median(7, || {
        black_box(
            from_raw(&mosaic, width, height, RawLayout::Bayer(BayerPattern::Rggb))
                .expect("demosaic"),
        );
    });
    let demosaic_ms = demosaicing.as_secs_f64() * 1e3;
    let demosaiced =
        from_raw(&mosaic, width, height, RawLayout::Bayer(BayerPattern::Rggb)).expect("demosaic");
    for (name, task) in &workcell.tasks {
        assert!(
            inspect(&workcell, task, &demosaiced),
            "{name} passes the good frame demosaiced"
        );
    }
    opencv::core::set_num_threads(-1).expect("OpenCV's default threading");
    let spread = workcell
        .tasks
        .iter()
        .map(|(name, task)| {
            let good = common::median(7, || {
                inspect(&workcell, task, &workcell.good);
            });
            format!("{name} {:.0} ms", good.as_secs_f64() * 1e3)
        })
        .collect::<Vec<_>>()
        .join(", ");
    opencv::core::set_num_threads(1).expect("single-threaded OpenCV");
    println!(
        "summary: with OpenCV on its default {} threads (server.opencv_threads = 0): {spread}",
        opencv::core::get_number_of_cpus().expect("cores"),
    );
    println!(
        "summary: the same frame uploaded as a raw RGGB Bayer mosaic ({:.1} MB), demosaiced: {demosaic_ms:.0} ms ({:.1}x faster than the JPEG's decode); every task passes it as it passes the frame",
        mosaic.len() as f64 / 1e6,
        jpeg_ms / demosaic_ms,
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    opencv::core::set_num_threads(1).expect("single-threaded OpenCV, as in rovisd");
    common::run(benches, summary);
}
