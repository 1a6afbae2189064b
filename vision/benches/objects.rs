//! From hue intervals to objects on the fridge ROI of a synthetic frame: the run labelling
//! (`interval_components`) against the straightforward OpenCV way (the interval's mask, then
//! `connectedComponentsWithStats`), for every interval the closed loop looks at; and the whole
//! closed loop with its shapes and feature points (what SegmentAndRecognize's vision costs).
//! Both labellings are checked to find the same components before timing.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;

mod common;

use common::median;
use criterion::{Criterion, criterion_group};
use opencv::core::{CV_32S, Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;
use rovis_vision::segment::{
    BUILT_IN_REFERENCES, ChromaThresholds, DEFAULT_MIN_OBJECT_AREA_PX, DEFAULT_NOISE_DISTANCE,
    DEFAULT_WIDTH, HuePlane, HueStatistics, MinimaParams, ShapeClassifier, find_minima, hue_plane,
    interval_components, interval_mask,
};

/// The fridge's bottles and handle in the synthetic camera's view.
const FRIDGE_ROI: Rect = Rect {
    x: 345,
    y: 86,
    width: 309,
    height: 539,
};

struct Fixture {
    frame: Mat,
    plane: HuePlane,
    /// The intervals the closed loop labels: the minima at the width, half and a quarter.
    intervals: Vec<(u8, u8)>,
    classifier: ShapeClassifier,
}

fn fixture() -> Fixture {
    let frame = common::office_camera(9).render(1).expect("render").left;
    let chroma = ChromaThresholds::default();
    let statistics = HueStatistics::from_image(
        &frame,
        FRIDGE_ROI,
        chroma,
        DEFAULT_WIDTH,
        &rovis_vision::Cancel::never(),
    )
    .expect("statistics");
    let mut intervals = Vec::new();
    for width in [DEFAULT_WIDTH, DEFAULT_WIDTH / 2, DEFAULT_WIDTH / 4] {
        let curve = statistics.curve(width).expect("curve");
        for minimum in find_minima(&curve, &MinimaParams::default()) {
            intervals.push((minimum.increment, minimum.width));
        }
    }
    Fixture {
        plane: hue_plane(&frame, FRIDGE_ROI, chroma).expect("plane"),
        frame,
        intervals,
        classifier: ShapeClassifier::new(BUILT_IN_REFERENCES.to_vec(), DEFAULT_NOISE_DISTANCE),
    }
}

/// Area and box of every component of at least the minimum area, per interval.
type Found = Vec<Vec<(u32, Rect)>>;

fn runs(fixture: &Fixture) -> Found {
    fixture
        .intervals
        .iter()
        .map(|&(start, width)| {
            interval_components(&fixture.plane, start, width, DEFAULT_MIN_OBJECT_AREA_PX)
                .expect("components")
                .iter()
                .map(|component| (component.area_px, component.bbox))
                .collect()
        })
        .collect()
}

fn opencv(fixture: &Fixture) -> Found {
    fixture
        .intervals
        .iter()
        .map(|&(start, width)| {
            let mask = interval_mask(&fixture.plane, start, width).expect("mask");
            let (mut labels, mut stats, mut centroids) =
                (Mat::default(), Mat::default(), Mat::default());
            let count = imgproc::connected_components_with_stats(
                &mask,
                &mut labels,
                &mut stats,
                &mut centroids,
                8,
                CV_32S,
            )
            .expect("components");
            let stat = |label, column| *stats.at_2d::<i32>(label, column).expect("stat");
            let mut found: Vec<(u32, Rect)> = (1..count)
                .filter(|&label| {
                    stat(label, imgproc::CC_STAT_AREA) >= DEFAULT_MIN_OBJECT_AREA_PX as i32
                })
                .map(|label| {
                    (
                        stat(label, imgproc::CC_STAT_AREA) as u32,
                        Rect::new(
                            stat(label, imgproc::CC_STAT_LEFT),
                            stat(label, imgproc::CC_STAT_TOP),
                            stat(label, imgproc::CC_STAT_WIDTH),
                            stat(label, imgproc::CC_STAT_HEIGHT),
                        ),
                    )
                })
                .collect();
            found.sort_by_key(|(area, _)| std::cmp::Reverse(*area));
            found
        })
        .collect()
}

/// The vision work of SegmentAndRecognize: the closed loop, each object's class and points.
fn closed_loop(fixture: &Fixture) -> usize {
    common::segment_and_recognize_core(&fixture.frame, FRIDGE_ROI, &fixture.classifier)
}

fn benchmarks(criterion: &mut Criterion) {
    let fixture = fixture();
    assert_eq!(runs(&fixture), opencv(&fixture), "the same components");
    let mut group = criterion.benchmark_group("objects_fridge_roi");
    group.bench_function("run_labelling", |bencher| {
        bencher.iter(|| black_box(runs(&fixture)))
    });
    group.bench_function("opencv_connected_components", |bencher| {
        bencher.iter(|| black_box(opencv(&fixture)))
    });
    group.bench_function("closed_loop_with_classes_and_points", |bencher| {
        bencher.iter(|| black_box(closed_loop(&fixture)))
    });
    group.finish();
}

fn summary() {
    let fixture = fixture();
    let ours = median(31, || {
        black_box(runs(&fixture));
    });
    let theirs = median(31, || {
        black_box(opencv(&fixture));
    });
    let whole = median(31, || {
        black_box(closed_loop(&fixture));
    });
    println!(
        "summary: labelling the {} intervals of the closed loop on the 309x539 fridge ROI: runs {:.2} ms, OpenCV mask + connectedComponentsWithStats {:.2} ms (ratio {:.1}x); the whole closed loop with classes and feature points {:.2} ms",
        fixture.intervals.len(),
        ours.as_secs_f64() * 1e3,
        theirs.as_secs_f64() * 1e3,
        theirs.as_secs_f64() / ours.as_secs_f64(),
        whole.as_secs_f64() * 1e3,
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
