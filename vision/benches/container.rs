//! Container detection on a 1024x768 frame of the synthetic fridge (its label 240 px across):
//! ROVIS's detection with the model's SIFT features computed once (frame SIFT, ratio test and
//! cross-check, RANSAC, homography checks, correlation refinement), the same plus the pose,
//! and the straightforward OpenCV route a user writes first (SIFT on model and frame every
//! call, knnMatch with the ratio test, findHomography), which finds the label too but neither
//! caches, checks nor refines.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use rovis_vision::Cancel;
use std::hint::black_box;

mod common;

use common::median;
use criterion::{Criterion, criterion_group};
use opencv::calib3d;
use opencv::core::{DMatch, KeyPoint, Mat, NORM_L2, Point2f, Vector, no_array};
use opencv::features2d::{BFMatcher, SIFT};
use opencv::prelude::*;
use rovis_sim::{Illumination, StereoRig, SyntheticStereoCamera};
use rovis_vision::container::{ContainerGeometry, MarkerModel};
use rovis_vision::pan_tilt::PanTilt;
use rovis_vision::stereo::camera_model::PinholeIntrinsics;

struct Scene {
    frame: Mat,
    label: Mat,
    model: MarkerModel,
    geometry: ContainerGeometry,
    eye: PinholeIntrinsics,
}

fn scene() -> Scene {
    let mut camera = SyntheticStereoCamera::new(
        StereoRig::default(),
        Illumination::OFFICE,
        PanTilt {
            pan_deg: 8.0,
            tilt_deg: 5.0,
        },
        4,
    )
    .expect("camera");
    let label = rovis_sim::fridge_label().expect("label");
    Scene {
        frame: camera.render(1).expect("render").left,
        model: MarkerModel::new(&label).expect("model"),
        label,
        geometry: rovis_sim::fridge_geometry(),
        eye: camera.calibration().left.clone(),
    }
}

fn rovis_detect(scene: &Scene) -> usize {
    let found = scene
        .model
        .detect(&scene.frame, None, &Cancel::never())
        .expect("detect")
        .expect("the label is in view");
    black_box(found.inliers.len())
}

fn rovis_detect_and_pose(scene: &Scene) {
    let found = scene
        .model
        .detect(&scene.frame, None, &Cancel::never())
        .expect("detect")
        .expect("the label is in view");
    black_box(
        scene
            .geometry
            .marker_pose(&scene.model, &found, &scene.eye)
            .expect("pose"),
    );
}

/// What a user writes first: everything from scratch per frame.
fn opencv_plain(scene: &Scene) -> usize {
    let mut sift = SIFT::create(0, 3, 0.04, 10.0, 1.6).expect("sift");
    let features = |image: &Mat, sift: &mut opencv::core::Ptr<SIFT>| {
        let mut grey = Mat::default();
        opencv::imgproc::cvt_color(image, &mut grey, opencv::imgproc::COLOR_BGR2GRAY, 0)
            .expect("grey");
        let mut keypoints = Vector::<KeyPoint>::new();
        let mut descriptors = Mat::default();
        sift.detect_and_compute(&grey, &no_array(), &mut keypoints, &mut descriptors, false)
            .expect("sift");
        (keypoints, descriptors)
    };
    let (model_points, model_descriptors) = features(&scene.label, &mut sift);
    let (frame_points, frame_descriptors) = features(&scene.frame, &mut sift);
    let matcher = BFMatcher::new(NORM_L2, false).expect("matcher");
    let mut matches = Vector::<Vector<DMatch>>::new();
    matcher
        .knn_train_match(
            &model_descriptors,
            &frame_descriptors,
            &mut matches,
            2,
            &no_array(),
            false,
        )
        .expect("match");
    let (mut source, mut target) = (Vector::<Point2f>::new(), Vector::<Point2f>::new());
    for pair in &matches {
        if pair.len() == 2 {
            let (best, second) = (pair.get(0).expect("best"), pair.get(1).expect("second"));
            if best.distance < 0.75 * second.distance {
                source.push(model_points.get(best.query_idx as usize).expect("kp").pt());
                target.push(frame_points.get(best.train_idx as usize).expect("kp").pt());
            }
        }
    }
    let mut mask = Mat::default();
    let homography =
        calib3d::find_homography(&source, &target, &mut mask, calib3d::RANSAC, 4.0).expect("H");
    assert!(!homography.empty(), "OpenCV finds the label too");
    black_box(source.len())
}

fn benchmarks(criterion: &mut Criterion) {
    let scene = scene();
    let mut group = criterion.benchmark_group("container_detect_1024x768");
    group.sample_size(10);
    group.bench_function("rovis_detect_cached_model", |bencher| {
        bencher.iter(|| rovis_detect(&scene))
    });
    group.bench_function("rovis_detect_and_pose", |bencher| {
        bencher.iter(|| rovis_detect_and_pose(&scene))
    });
    group.bench_function("opencv_sift_both_match_homography", |bencher| {
        bencher.iter(|| opencv_plain(&scene))
    });
    group.finish();
}

fn summary() {
    let scene = scene();
    let detect = median(9, || {
        rovis_detect(&scene);
    });
    let posed = median(9, || rovis_detect_and_pose(&scene));
    let plain = median(9, || {
        opencv_plain(&scene);
    });
    println!(
        "summary: container detection on a 1024x768 frame: rovis {:.1} ms with the model's SIFT cached ({:.1} ms with the pose); OpenCV from scratch (SIFT on model and frame, knnMatch, findHomography) {:.1} ms ({:.2}x rovis)",
        detect.as_secs_f64() * 1e3,
        posed.as_secs_f64() * 1e3,
        plain.as_secs_f64() * 1e3,
        plain.as_secs_f64() / detect.as_secs_f64()
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
