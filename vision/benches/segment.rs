//! The uncertainty sweep: the fast exact sweep against the obvious 180-mask OpenCV loop, and
//! against one cvtColor of the same ROI, on a 1024x768 synthetic frame (the whole image as ROI).
//! Prints the ratios; the counts of both sweeps are checked to be identical before timing.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;

mod common;

use common::{median, medians_alternated};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group};
use opencv::core::{Mat, Rect};
use opencv::imgproc;
use rovis_vision::segment::naive::sweep_opencv_loop;
use rovis_vision::segment::{ChromaThresholds, DEFAULT_WIDTH, HueStatistics, hue_plane};

const ROI: Rect = Rect {
    x: 0,
    y: 0,
    width: 1024,
    height: 768,
};

/// A real photo where nearly every pixel is chromatic (the sweep's worst case): OpenCV's
/// fruits.jpg scaled to the same size.
fn fruits() -> Mat {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/opencv-samples/fruits.jpg"
    );
    let photo =
        opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR).expect("fruits.jpg");
    let mut scaled = Mat::default();
    imgproc::resize(
        &photo,
        &mut scaled,
        opencv::core::Size::new(ROI.width, ROI.height),
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )
    .expect("resize");
    scaled
}

fn frame() -> Mat {
    let mut camera = common::office_camera(9);
    camera.render(1).expect("render").left
}

/// What ROVIS does per request: colour conversion, mask, one pass, the whole curve.
fn fast_sweep(frame: &Mat) -> Vec<(u32, u32)> {
    let statistics = HueStatistics::from_image(
        frame,
        ROI,
        ChromaThresholds::default(),
        DEFAULT_WIDTH,
        &rovis_vision::Cancel::never(),
    )
    .expect("statistics");
    statistics
        .curve(DEFAULT_WIDTH)
        .expect("curve")
        .points
        .iter()
        .map(|point| (point.segmented, point.interior))
        .collect()
}

/// The obvious way: the same conversion, then 180 masks thresholded, eroded and counted.
fn opencv_loop(frame: &Mat) -> Vec<(u32, u32)> {
    let plane = hue_plane(frame, ROI, ChromaThresholds::default()).expect("plane");
    sweep_opencv_loop(&plane, DEFAULT_WIDTH).expect("loop")
}

fn colour_conversion(frame: &Mat) -> Mat {
    let mut hsv = Mat::default();
    imgproc::cvt_color(
        &Mat::roi(frame, ROI).expect("roi"),
        &mut hsv,
        imgproc::COLOR_BGR2HSV,
        0,
    )
    .expect("cvtColor");
    hsv
}

fn benchmarks(criterion: &mut Criterion) {
    let frame = frame();
    assert_eq!(fast_sweep(&frame), opencv_loop(&frame), "identical counts");
    assert_eq!(
        fast_sweep(&fruits()),
        opencv_loop(&fruits()),
        "identical counts on a photo"
    );
    let size = format!("{}x{}", ROI.width, ROI.height);
    let mut group = criterion.benchmark_group("uncertainty_sweep_w20");
    group.throughput(Throughput::Elements((ROI.width * ROI.height) as u64));
    group.bench_function(BenchmarkId::new("rovis", &size), |bencher| {
        bencher.iter(|| black_box(fast_sweep(&frame)))
    });
    group.bench_function(BenchmarkId::new("naive_opencv", &size), |bencher| {
        bencher.iter(|| black_box(opencv_loop(&frame)))
    });
    group.bench_function(BenchmarkId::new("cvtcolor_only", &size), |bencher| {
        bencher.iter(|| black_box(colour_conversion(&frame)))
    });
    group.finish();
}

/// One line per image and OpenCV threading: the sweep's cost beside the 180-mask loop's and
/// one cvtColor's. rovisd runs OpenCV on one thread per job (`server.opencv_threads = 1`), so
/// the single-threaded line is the comparison that holds for it; with OpenCV's default both
/// the cvtColor and the sweep (in row bands) spread over every core.
fn summary() {
    let images = [
        ("synthetic FRIEND frame", frame()),
        ("fruits.jpg, nearly all chromatic", fruits()),
    ];
    let default_threads = opencv::core::get_num_threads().expect("threads");
    for (threads, label) in [
        (
            default_threads,
            format!("OpenCV on {default_threads} threads"),
        ),
        // 1, not OpenCV's 0: both run sequentially, but 0 reports the default count.
        (1, "OpenCV single-threaded, as in rovisd".to_string()),
    ] {
        opencv::core::set_num_threads(threads).expect("set threads");
        for (name, image) in &images {
            let (fast, conversion) = medians_alternated(
                61,
                || {
                    black_box(fast_sweep(image));
                },
                || {
                    black_box(colour_conversion(image));
                },
            );
            let naive = median(7, || {
                black_box(opencv_loop(image));
            });
            println!(
                "summary: sweep 1024x768 w=20 on {name}, {label}: rovis {:.2} ms, naive OpenCV 180-mask loop {:.1} ms (ratio {:.0}x), cvtColor alone {:.2} ms (sweep = {:.1}x cvtColor)",
                fast.as_secs_f64() * 1e3,
                naive.as_secs_f64() * 1e3,
                naive.as_secs_f64() / fast.as_secs_f64(),
                conversion.as_secs_f64() * 1e3,
                fast.as_secs_f64() / conversion.as_secs_f64()
            );
        }
    }
    opencv::core::set_num_threads(default_threads).expect("set threads");
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
