//! Reconstruction end to end on a 1024x768 stereo pair of the synthetic scene (segmentation of
//! the left ROI, segmentation of each object's band in the right image, matching, feature
//! points, triangulation), next to the two sweeps alone (left ROI and the right image's band
//! around it) and to the straightforward OpenCV route to 3D: a dense StereoSGBM disparity map
//! of the ROI's rows, reprojected to 3D (which still knows nothing of objects).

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
use opencv::core::{Mat, Rect};
use opencv::imgproc;
use opencv::prelude::*;
use rovis_vision::segment::{
    ChromaThresholds, DEFAULT_NOISE_DISTANCE, DEFAULT_WIDTH, HueStatistics, SegmentParams,
    ShapeClassifier, built_in_references, expand_within,
};
use rovis_vision::stereo::camera_model::CameraCalibration;
use rovis_vision::stereo::reconstruct::reconstruct;

struct Scene {
    left: Mat,
    right: Mat,
    calibration: CameraCalibration,
    roi: Rect,
    classifier: ShapeClassifier,
}

fn scene() -> Scene {
    let mut camera = common::office_camera(6);
    let pair = camera.render(1).expect("render");
    let union = camera
        .ground_truth()
        .expect("truth")
        .iter()
        .filter_map(|object| object.left_bbox)
        .reduce(|a, b| a | b)
        .expect("objects in view");
    Scene {
        roi: expand_within(union, 30, pair.left.cols(), pair.left.rows()),
        left: pair.left,
        right: pair.right,
        calibration: camera.calibration().clone(),
        classifier: ShapeClassifier::new(built_in_references(), DEFAULT_NOISE_DISTANCE),
    }
}

fn rovis(scene: &Scene) -> usize {
    let result = reconstruct(
        &scene.left,
        &scene.right,
        &scene.calibration,
        scene.roi,
        &SegmentParams::default(),
        &scene.classifier,
        &Cancel::never(),
    )
    .expect("reconstruct");
    assert_eq!(result.objects.len(), 3, "all three objects");
    black_box(result.objects.len())
}

/// The sweeps alone: the left ROI and the same rows of the right image, widened by the
/// largest disparity searched (320 px).
fn sweeps(scene: &Scene) {
    let roi = scene.roi;
    let band_x = (roi.x - 320).max(0);
    let band = Rect::new(band_x, roi.y, roi.x + roi.width - band_x, roi.height);
    for (image, rect) in [(&scene.left, roi), (&scene.right, band)] {
        black_box(
            HueStatistics::from_image(
                image,
                rect,
                ChromaThresholds::default(),
                DEFAULT_WIDTH,
                &rovis_vision::Cancel::never(),
            )
            .expect("sweep"),
        );
    }
}

/// Dense SGBM disparity over the ROI's rows (full width: SGBM needs the disparity range to the
/// left), then 3D for every pixel.
fn opencv_dense(scene: &Scene) {
    let rows = Rect::new(0, scene.roi.y, scene.left.cols(), scene.roi.height);
    let grey = |image: &Mat| {
        let mut grey = Mat::default();
        imgproc::cvt_color(
            &Mat::roi(image, rows).expect("rows"),
            &mut grey,
            imgproc::COLOR_BGR2GRAY,
            0,
        )
        .expect("grey");
        grey
    };
    let mut matcher = calib3d::StereoSGBM::create(
        0,
        128,
        5,
        8 * 25,
        32 * 25,
        1,
        63,
        10,
        100,
        2,
        calib3d::StereoSGBM_MODE_SGBM,
    )
    .expect("sgbm");
    let mut disparity = Mat::default();
    matcher
        .compute(&grey(&scene.left), &grey(&scene.right), &mut disparity)
        .expect("disparity");
    let mut real = Mat::default();
    disparity
        .convert_to(&mut real, opencv::core::CV_32F, 1.0 / 16.0, 0.0)
        .expect("convert");
    let stereo = scene.calibration.stereo.as_ref().expect("stereo");
    let q: Vec<Vec<f64>> = (0..4)
        .map(|row| {
            (0..4)
                .map(|column| stereo.disparity_to_depth[(row, column)])
                .collect()
        })
        .collect();
    let mut points = Mat::default();
    calib3d::reproject_image_to_3d(
        &real,
        &mut points,
        &Mat::from_slice_2d(&q).expect("Q"),
        true,
        -1,
    )
    .expect("3D");
    black_box(points);
}

fn benchmarks(criterion: &mut Criterion) {
    let scene = scene();
    let mut group = criterion.benchmark_group("reconstruct_1024x768");
    group.sample_size(20);
    group.bench_function("rovis_end_to_end", |bencher| bencher.iter(|| rovis(&scene)));
    group.bench_function("rovis_two_sweeps_only", |bencher| {
        bencher.iter(|| sweeps(&scene))
    });
    group.bench_function("opencv_sgbm_dense_3d", |bencher| {
        bencher.iter(|| opencv_dense(&scene))
    });
    group.finish();
}

fn summary() {
    let scene = scene();
    let end_to_end = median(15, || {
        rovis(&scene);
    });
    let two_sweeps = median(15, || sweeps(&scene));
    let dense = median(7, || opencv_dense(&scene));
    println!(
        "summary: reconstruct 1024x768 pair, 3 objects: rovis end to end {:.1} ms (the two sweeps alone {:.1} ms, {:.0}% of it); OpenCV SGBM dense disparity + reprojectImageTo3D of the ROI's rows {:.1} ms ({:.1}x rovis)",
        end_to_end.as_secs_f64() * 1e3,
        two_sweeps.as_secs_f64() * 1e3,
        100.0 * two_sweeps.as_secs_f64() / end_to_end.as_secs_f64(),
        dense.as_secs_f64() * 1e3,
        dense.as_secs_f64() / end_to_end.as_secs_f64()
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
