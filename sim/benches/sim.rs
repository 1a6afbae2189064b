//! Synthetic camera speed: a stereo frame at 1024x768 must render at 10 frames per second or
//! better on a 2-core machine, since the camera actor renders every frame it publishes.
//!
//! Compares, in the same run, the sensor model as ROVIS implements it (one fused pass with a
//! gamma table, both eyes in parallel) with the straightforward OpenCV way (whole-image
//! multiply, sqrt, randn, pow, convertTo per eye), and prints the ratio and frame rates.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use common::median;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group};
use nalgebra::Vector3;
use opencv::core::{self, CV_8UC3, CV_32FC3, Mat, Scalar};
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rovis_sim::sensor::{FULL_WELL_ELECTRONS, GAMMA, READ_NOISE_ELECTRONS, Sensor};
use rovis_sim::{
    FULL_SCALE_LUX, Illumination, SyntheticStereoCamera, auto_white_balance, illuminant_gains,
};
use rovis_vision::pan_tilt::PanTilt;

const WIDTH: i32 = 1024;
const HEIGHT: i32 = 768;

fn camera() -> SyntheticStereoCamera {
    common::office_camera(7)
}

/// A random reflectance image (seeded), standing in for a rendered scene.
fn reflectance() -> Mat {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(11);
    let mut image =
        Mat::new_rows_cols_with_default(HEIGHT, WIDTH, CV_32FC3, Scalar::all(0.0)).expect("mat");
    for value in image.data_typed_mut::<core::Vec3f>().expect("f32x3") {
        *value = core::Vec3f::from([
            rng.random_range(0.0..1.0),
            rng.random_range(0.0..1.0),
            rng.random_range(0.0..1.0),
        ]);
    }
    image
}

fn gains() -> Vector3<f64> {
    illuminant_gains(Illumination::OFFICE.color_temperature_k)
        * (Illumination::OFFICE.illuminance_lux / FULL_SCALE_LUX)
}

fn white_balance() -> Vector3<f64> {
    auto_white_balance(Illumination::OFFICE.color_temperature_k)
}

/// The straightforward OpenCV sensor model: one whole-image operation per step.
fn naive_opencv_expose(
    reflectance: &Mat,
    gains: Vector3<f64>,
    rng: &mut core::RNG,
) -> opencv::Result<Mat> {
    let full_well = f64::from(FULL_WELL_ELECTRONS);
    let mut electrons = Mat::default();
    core::multiply(
        reflectance,
        &Scalar::new(
            gains.x * full_well,
            gains.y * full_well,
            gains.z * full_well,
            0.0,
        ),
        &mut electrons,
        1.0,
        -1,
    )?;
    let mut variance = Mat::default();
    core::add(
        &electrons,
        &Scalar::all(f64::from(READ_NOISE_ELECTRONS * READ_NOISE_ELECTRONS)),
        &mut variance,
        &core::no_array(),
        -1,
    )?;
    let mut sigma = Mat::default();
    core::sqrt(&variance, &mut sigma)?;
    let mut noise = Mat::new_rows_cols_with_default(
        reflectance.rows(),
        reflectance.cols(),
        CV_32FC3,
        Scalar::all(0.0),
    )?;
    rng.fill(
        &mut noise,
        core::RNG_NORMAL,
        &Scalar::all(0.0),
        &Scalar::all(1.0),
        false,
    )?;
    let mut scaled_noise = Mat::default();
    core::multiply(&sigma, &noise, &mut scaled_noise, 1.0, -1)?;
    let mut noisy = Mat::default();
    core::scale_add(&scaled_noise, 1.0, &electrons, &mut noisy)?;
    let balance = white_balance();
    let mut normalised = Mat::default();
    core::multiply(
        &noisy,
        &Scalar::new(
            balance.x / full_well,
            balance.y / full_well,
            balance.z / full_well,
            0.0,
        ),
        &mut normalised,
        1.0,
        -1,
    )?;
    let mut clipped = Mat::default();
    core::min(&normalised, &Scalar::all(1.0), &mut clipped)?;
    let mut positive = Mat::default();
    core::max(&clipped, &Scalar::all(0.0), &mut positive)?;
    let mut encoded = Mat::default();
    core::pow(&positive, 1.0 / GAMMA, &mut encoded)?;
    let mut output = Mat::default();
    encoded.convert_to(&mut output, CV_8UC3, 255.0, 0.0)?;
    Ok(output)
}

fn benchmarks(criterion: &mut Criterion) {
    let size = format!("{WIDTH}x{HEIGHT}");
    let pixels = u64::from((WIDTH * HEIGHT) as u32);

    let mut sensor_group = criterion.benchmark_group("sensor_exposure_one_eye");
    sensor_group.throughput(Throughput::Elements(pixels));
    let (image, gains, sensor) = (reflectance(), gains(), Sensor::new());
    let mut seed = 0;
    sensor_group.bench_function(BenchmarkId::new("rovis", &size), |bencher| {
        bencher.iter(|| {
            seed += 1;
            black_box(
                sensor
                    .expose(&image, gains, white_balance(), seed)
                    .expect("expose"),
            )
        })
    });
    let mut rng = core::RNG::new(5).expect("rng");
    sensor_group.bench_function(BenchmarkId::new("naive_opencv", &size), |bencher| {
        bencher.iter(|| black_box(naive_opencv_expose(&image, gains, &mut rng).expect("naive")))
    });
    sensor_group.finish();

    let mut frame_group = criterion.benchmark_group("stereo_frame");
    frame_group.throughput(Throughput::Elements(2 * pixels));
    let (mut steady, mut moving, mut index) = (camera(), camera(), 0);
    frame_group.bench_function(BenchmarkId::new("rovis_fixed_pose", &size), |bencher| {
        bencher.iter(|| render_fixed(&mut steady, &mut index))
    });
    frame_group.bench_function(BenchmarkId::new("rovis_moving_head", &size), |bencher| {
        bencher.iter(|| render_moving(&mut moving, &mut index))
    });
    frame_group.finish();
}

/// The camera actor's steady state: the head is still, only the sensor runs.
fn render_fixed(camera: &mut SyntheticStereoCamera, index: &mut u64) {
    *index += 1;
    black_box(camera.render(*index).expect("render"));
}

/// A new pose every frame: the scene is re-rasterised, not just re-exposed.
fn render_moving(camera: &mut SyntheticStereoCamera, index: &mut u64) {
    *index += 1;
    let pan_deg = if index.is_multiple_of(2) { 1.0 } else { -1.0 };
    camera
        .set_pan_tilt(PanTilt {
            pan_deg,
            tilt_deg: 15.0,
        })
        .expect("pose");
    black_box(camera.render(*index).expect("render"));
}

/// One line per comparison, for the README and reviewers.
fn summary() {
    let (image, gains, sensor) = (reflectance(), gains(), Sensor::new());
    let mut rng = core::RNG::new(5).expect("rng");
    let mut seed = 0;
    let ours = median(31, || {
        seed += 1;
        black_box(
            sensor
                .expose(&image, gains, white_balance(), seed)
                .expect("expose"),
        );
    });
    let naive = median(31, || {
        black_box(naive_opencv_expose(&image, gains, &mut rng).expect("naive"));
    });
    println!(
        "summary: sensor exposure 1024x768, one eye: rovis {:.2} ms, naive OpenCV {:.2} ms, ratio naive/rovis = {:.2}",
        ours.as_secs_f64() * 1e3,
        naive.as_secs_f64() * 1e3,
        naive.as_secs_f64() / ours.as_secs_f64()
    );
    let (mut steady, mut moving, mut index) = (camera(), camera(), 0);
    let fixed = median(21, || render_fixed(&mut steady, &mut index));
    let moved = median(21, || render_moving(&mut moving, &mut index));
    println!(
        "summary: stereo frame 1024x768: fixed pose {:.1} ms ({:.0} fps), moving head {:.1} ms ({:.0} fps); the camera needs 10 fps",
        fixed.as_secs_f64() * 1e3,
        1.0 / fixed.as_secs_f64(),
        moved.as_secs_f64() * 1e3,
        1.0 / moved.as_secs_f64()
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
