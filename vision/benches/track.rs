//! The closed loop over time: one tracker step (warm start and local search per object, then
//! each object's components) against the full closed loop per frame (sweep, minima at three
//! widths, components of every minimum), and against the obvious per-frame sweep (OpenCV's
//! 180-mask loop, before any object is even extracted), on the FRIEND scene's ROI.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use rovis_vision::Cancel;
use std::hint::black_box;

mod common;

use common::median;
use criterion::{Criterion, criterion_group};
use opencv::core::{Mat, Rect};
use opencv::prelude::*;
use rovis_vision::segment::naive::sweep_opencv_loop;
use rovis_vision::segment::{
    ChromaThresholds, DEFAULT_WIDTH, SegmentParams, Tracker, TrackerParams, expand_within,
    hue_plane, segment,
};

/// A frame and the ROI holding all three objects.
fn scene() -> (Mat, Rect) {
    let mut camera = common::office_camera(4);
    let frame = camera.render(1).expect("render").left;
    let union = camera
        .ground_truth()
        .expect("truth")
        .iter()
        .filter_map(|object| object.left_bbox)
        .reduce(|a, b| a | b)
        .expect("objects in view");
    let roi = expand_within(union, 30, frame.cols(), frame.rows());
    (frame, roi)
}

/// A tracker that has seen the scene once (its ids and intervals are set).
fn warm_tracker(frame: &Mat, roi: Rect) -> Tracker {
    let mut tracker = Tracker::new(
        roi,
        TrackerParams {
            resweep_every: 0,
            ..TrackerParams::default()
        },
    );
    let first = tracker.step(frame, &Cancel::never()).expect("first step");
    assert_eq!(first.objects.len(), 3, "three objects tracked");
    tracker
}

fn tracker_step(tracker: &mut Tracker, frame: &Mat) {
    let step = tracker.step(frame, &Cancel::never()).expect("step");
    assert!(!step.full_sweep);
    black_box(step);
}

fn full_closed_loop(frame: &Mat, roi: Rect) {
    black_box(segment(frame, roi, &SegmentParams::default()).expect("segment"));
}

fn opencv_sweep(frame: &Mat, roi: Rect) {
    let plane = hue_plane(frame, roi, ChromaThresholds::default()).expect("plane");
    black_box(sweep_opencv_loop(&plane, DEFAULT_WIDTH).expect("loop"));
}

fn benchmarks(criterion: &mut Criterion) {
    let (frame, roi) = scene();
    let mut tracker = warm_tracker(&frame, roi);
    let size = format!("{}x{}", roi.width, roi.height);
    let mut group = criterion.benchmark_group(format!("closed_loop_per_frame_{size}"));
    group.bench_function("rovis_tracker_step", |bencher| {
        bencher.iter(|| tracker_step(&mut tracker, &frame))
    });
    group.bench_function("rovis_full_closed_loop", |bencher| {
        bencher.iter(|| full_closed_loop(&frame, roi))
    });
    group.bench_function("naive_opencv_sweep_only", |bencher| {
        bencher.iter(|| opencv_sweep(&frame, roi))
    });
    group.finish();
}

fn summary() {
    let (frame, roi) = scene();
    let mut tracker = warm_tracker(&frame, roi);
    let step = median(31, || tracker_step(&mut tracker, &frame));
    let full = median(31, || full_closed_loop(&frame, roi));
    let naive = median(7, || opencv_sweep(&frame, roi));
    println!(
        "summary: closed loop per frame on a {}x{} ROI with 3 objects: tracker step {:.2} ms, full closed loop {:.2} ms ({:.1}x the step), OpenCV 180-mask sweep alone {:.1} ms ({:.0}x the step)",
        roi.width,
        roi.height,
        step.as_secs_f64() * 1e3,
        full.as_secs_f64() * 1e3,
        full.as_secs_f64() / step.as_secs_f64(),
        naive.as_secs_f64() * 1e3,
        naive.as_secs_f64() / step.as_secs_f64()
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
