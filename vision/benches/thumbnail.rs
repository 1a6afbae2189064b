//! The thumbnail of a 14 MP frame (4608x3288, the workcell camera's size) that every inspection
//! keeps in its history and the live view shows: `overlay::scaled_down` to 480 px across
//! against what one writes first, one `resize` with area averaging to the same size. Both run
//! OpenCV single-threaded, as rovisd does.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;

mod common;

use criterion::{Criterion, criterion_group};
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use rovis_vision::overlay::scaled_down;

const WIDTH: i32 = 480;

fn rovis(frame: &Mat) -> Mat {
    scaled_down(frame, WIDTH).expect("scale").expect("smaller")
}

fn straightforward(frame: &Mat, size: Size) -> Mat {
    let mut thumbnail = Mat::default();
    imgproc::resize(frame, &mut thumbnail, size, 0.0, 0.0, imgproc::INTER_AREA).expect("resize");
    thumbnail
}

fn benchmarks(criterion: &mut Criterion) {
    let frame = common::textured_frame();
    let size = rovis(&frame).size().expect("size");
    let mut group = criterion.benchmark_group("thumbnail_4608x3288_to_480");
    group.sample_size(20);
    group.bench_function("rovis_pick_then_2x2_average", |bencher| {
        bencher.iter(|| black_box(rovis(&frame)))
    });
    group.bench_function("opencv_resize_inter_area", |bencher| {
        bencher.iter(|| black_box(straightforward(&frame, size)))
    });
    group.finish();
}

fn summary() {
    let frame = common::textured_frame();
    let size = rovis(&frame).size().expect("size");
    let (ours, theirs) = common::medians_alternated(
        21,
        || {
            black_box(rovis(&frame));
        },
        || {
            black_box(straightforward(&frame, size));
        },
    );
    // How far the quick thumbnail is from the full average, for the eye: mean absolute
    // difference per channel value.
    let mut difference = Mat::default();
    opencv::core::absdiff(
        &rovis(&frame),
        &straightforward(&frame, size),
        &mut difference,
    )
    .expect("difference");
    let mean = opencv::core::mean(&difference, &opencv::core::no_array()).expect("mean");
    println!(
        "summary: thumbnail of a 4608x3288 frame to {}x{}: rovis {:.1} ms, OpenCV resize(INTER_AREA) {:.1} ms ({:.1}x); mean difference {:.1} of 255",
        size.width,
        size.height,
        ours.as_secs_f64() * 1e3,
        theirs.as_secs_f64() * 1e3,
        theirs.as_secs_f64() / ours.as_secs_f64(),
        (mean[0] + mean[1] + mean[2]) / 3.0,
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    opencv::core::set_num_threads(1).expect("single-threaded OpenCV, as in rovisd");
    common::run(benches, summary);
}
