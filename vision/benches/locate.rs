//! Template location on a 14 MP frame (4608x3288, the workcell camera's size): ROVIS's
//! coarse-to-fine pyramid search inside a 60 px neighbourhood of the expected place (with
//! subpixel refinement), against what a user writes first: one full-frame, single-scale
//! matchTemplate (TM_CCOEFF_NORMED) and minMaxLoc, given the frame already in grey (the most
//! favourable case for it). The summary checks both found the same place.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;

mod common;

use common::median;
use criterion::{Criterion, criterion_group};
use opencv::core::{Mat, Point, Rect, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use rovis_vision::corners::grey;
use rovis_vision::inspect::{LocateParams, Location, RotationSearch, locate};

/// Where the part was cut from, and how far the frame moves it.
const PLACE: Rect = Rect {
    x: 2100,
    y: 1500,
    width: 320,
    height: 240,
};
const SHIFT: (f64, f64) = (23.4, -17.8);

struct Scene {
    frame: Mat,
    frame_grey: Mat,
    template: Mat,
    template_grey: Mat,
}

fn scene() -> Scene {
    let original = common::textured_frame();
    let template = Mat::roi(&original, PLACE)
        .expect("cut")
        .try_clone()
        .expect("copy");
    let shift = Mat::from_slice_2d(&[[1.0, 0.0, SHIFT.0], [0.0, 1.0, SHIFT.1]]).expect("shift");
    let mut frame = Mat::default();
    imgproc::warp_affine(
        &original,
        &mut frame,
        &shift,
        original.size().expect("size"),
        imgproc::INTER_LINEAR,
        opencv::core::BORDER_REFLECT,
        Scalar::default(),
    )
    .expect("move");
    Scene {
        frame_grey: grey(&frame).expect("grey"),
        template_grey: grey(&template).expect("grey"),
        frame,
        template,
    }
}

fn rovis(scene: &Scene, params: &LocateParams) -> Location {
    black_box(
        locate(
            &scene.frame,
            &scene.template,
            Point::new(PLACE.x, PLACE.y),
            params,
        )
        .expect("locate"),
    )
}

fn opencv_full_frame(scene: &Scene) -> Point {
    black_box(common::match_template_peak(
        &scene.frame_grey,
        &scene.template_grey,
    ))
}

fn rotation() -> LocateParams {
    LocateParams {
        rotation: Some(RotationSearch {
            max_deg: 10.0,
            step_deg: 2.0,
        }),
        ..LocateParams::default()
    }
}

fn benchmarks(criterion: &mut Criterion) {
    let scene = scene();
    let mut group = criterion.benchmark_group("locate_4608x3288");
    group.sample_size(10);
    group.bench_function("rovis_pyramid_neighbourhood", |bencher| {
        bencher.iter(|| rovis(&scene, &LocateParams::default()))
    });
    group.bench_function("rovis_pyramid_neighbourhood_rotation_10deg", |bencher| {
        bencher.iter(|| rovis(&scene, &rotation()))
    });
    group.bench_function("opencv_full_frame_match_template", |bencher| {
        bencher.iter(|| opencv_full_frame(&scene))
    });
    group.finish();
}

fn summary() {
    let scene = scene();
    let found = rovis(&scene, &LocateParams::default());
    let full = opencv_full_frame(&scene);
    let offset = (found.top_left.x - f64::from(full.x)).hypot(found.top_left.y - f64::from(full.y));
    let truth = (f64::from(PLACE.x) + SHIFT.0, f64::from(PLACE.y) + SHIFT.1);
    let pyramid = median(15, || {
        rovis(&scene, &LocateParams::default());
    });
    let turned = median(9, || {
        rovis(&scene, &rotation());
    });
    let plain = median(3, || {
        opencv_full_frame(&scene);
    });
    println!(
        "summary: template 320x240 in a 4608x3288 frame: rovis pyramid + 60 px neighbourhood {:.2} ms ({:.1} ms with ±10° in 2° steps); OpenCV full-frame matchTemplate {:.0} ms ({:.0}x rovis); same place: {} (rovis ({:.2}, {:.2}), OpenCV ({}, {}), {:.2} px apart; truth ({:.1}, {:.1}))",
        pyramid.as_secs_f64() * 1e3,
        turned.as_secs_f64() * 1e3,
        plain.as_secs_f64() * 1e3,
        plain.as_secs_f64() / pyramid.as_secs_f64(),
        if offset <= 1.0 { "yes" } else { "NO" },
        found.top_left.x,
        found.top_left.y,
        full.x,
        full.y,
        offset,
        truth.0,
        truth.1
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
