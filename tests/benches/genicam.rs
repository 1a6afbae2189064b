//! What a GenICam frame costs rovisd, against Aravis's own receiver in the same run.
//!
//! Criterion (also the smoke run): turning a 2048x2048 BayerRG8 buffer into the vision
//! crate's BGR image the way the genicam driver does (`from_raw`: the receive buffer read in
//! place, one write into the image) against the straightforward way (copy the buffer out,
//! wrap the copy, convert).
//!
//! Summary (`cargo bench` only): Aravis's GigE Vision emulator at its largest size (2048x2048,
//! BayerRG8) streamed to `arv-camera-test-0.8` and then to rovis's receiver, each for a few
//! seconds: CPU per complete frame of each process (user + system, from /proc, which counts
//! Aravis's receive thread too), and rovis's split into receiving and demosaicing. Then
//! trigger to verdict: rovisd with the emulator in software-trigger mode at that size, a
//! monitor in trigger mode running a whole-frame task, and the latency of each part split
//! into the Trigger call (the camera thread, TriggerSoftware, exposure and transfer, the
//! conversion), the inspection (`millis` of the result) and delivery to the monitor.
#![allow(
    clippy::expect_used,
    clippy::unwrap_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group};
use opencv::core::Mat;
use opencv::prelude::*;
use rovis_e2e::gige::{ADDRESS, Emulator};
use rovis_e2e::{TestServer, config_with};
use rovis_genicam::{BufferStatus, Camera, FeatureValue, StreamTuning};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::CameraConfig;
use rovis_vision::encoding::{BayerPattern, RawLayout, from_raw};

const SIDE: u32 = 2048;
/// How long each receiver takes the emulator's stream.
const WINDOW: Duration = Duration::from_secs(6);

/// A 2048x2048 mosaic with the emulator's diagonal ramp.
fn mosaic() -> Vec<u8> {
    (0..SIDE * SIDE)
        .map(|index| ((index % SIDE + index / SIDE) % 255) as u8)
        .collect()
}

fn straightforward(bytes: &[u8]) -> Mat {
    let copy = bytes.to_vec();
    let flat = Mat::from_slice(&copy).unwrap();
    let owned = flat.reshape(1, SIDE as i32).unwrap().try_clone().unwrap();
    let mut image = Mat::default();
    opencv::imgproc::cvt_color(
        &owned,
        &mut image,
        opencv::imgproc::COLOR_BayerRGGB2BGR_EA,
        0,
    )
    .unwrap();
    image
}

fn in_place(bytes: &[u8]) -> Mat {
    from_raw(bytes, SIDE, SIDE, RawLayout::Bayer(BayerPattern::Rggb)).unwrap()
}

fn benchmarks(criterion: &mut Criterion) {
    let bytes = mosaic();
    let mut group = criterion.benchmark_group("genicam frame 2048x2048 BayerRG8 to BGR");
    group.sample_size(10);
    group.bench_function("rovis from_raw (in place, one write)", |bench| {
        bench.iter(|| black_box(in_place(black_box(&bytes))))
    });
    group.bench_function("copy then convert", |bench| {
        bench.iter(|| black_box(straightforward(black_box(&bytes))))
    });
    group.finish();
}

/// User + system CPU of a process so far, from /proc/PID/stat (clock ticks of 10 ms).
fn cpu(pid: u32) -> Duration {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).expect("the process's stat");
    // The fields after the command name, which is in parentheses and may hold spaces.
    let fields: Vec<&str> = stat[stat.rfind(')').unwrap() + 2..].split(' ').collect();
    let ticks: u64 = fields[11].parse::<u64>().unwrap() + fields[12].parse::<u64>().unwrap();
    Duration::from_millis(ticks * 10)
}

/// Aravis's own receiver on the emulator's stream: CPU per frame and frames.
fn aravis_receiver() -> (Duration, u64) {
    let mut child = Command::new("arv-camera-test-0.8")
        .args(["-n", ADDRESS, "-w", "2048", "-h", "2048"])
        .args(["--features", "PixelFormat=BayerRG8"])
        .args(["--duration", &WINDOW.as_secs().to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("arv-camera-test-0.8 (aravis-tools, installed by dev.sh)");
    let pid = child.id();
    let mut used = Duration::ZERO;
    // Sampled until it exits by itself (--duration): /proc goes with the process.
    while child.try_wait().unwrap().is_none() {
        if let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/stat"))
            && !text.is_empty()
        {
            used = cpu(pid);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let output = child.wait_with_output().unwrap();
    // One line per second: " 25 frames/s -  100.00 MiB/s".
    let frames: u64 = String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|line| line.split_whitespace().next()?.parse::<u64>().ok())
        .sum();
    (used / frames.max(1) as u32, frames)
}

/// rovis's receiver (rovis-genicam, as the genicam driver takes frames), with or without the
/// conversion into the vision image: CPU per complete frame and frames.
fn rovis_receiver(convert: bool) -> (Duration, u64) {
    let camera = Camera::open(ADDRESS).expect("the emulator");
    for (name, value) in [
        ("Width", FeatureValue::Integer(SIDE.into())),
        ("Height", FeatureValue::Integer(SIDE.into())),
        ("PixelFormat", FeatureValue::Text("BayerRG8".into())),
    ] {
        camera
            .set(name, &value)
            .expect("a feature the emulator has");
    }
    let stream = camera.stream(8, &StreamTuning::default()).unwrap();
    camera.start_acquisition().unwrap();
    let started = (Instant::now(), cpu(std::process::id()));
    let mut frames = 0u64;
    while started.0.elapsed() < WINDOW {
        let Some(buffer) = stream.pop(Duration::from_secs(1)) else {
            continue;
        };
        if buffer.status() == BufferStatus::Complete {
            if convert {
                black_box(in_place(buffer.data()));
            }
            frames += 1;
        }
    }
    let used = cpu(std::process::id()) - started.1;
    camera.stop_acquisition().unwrap();
    (used / frames.max(1) as u32, frames)
}

fn summary() {
    let bytes = mosaic();
    let (rovis, copied) = common::medians_alternated(
        11,
        || {
            black_box(in_place(&bytes));
        },
        || {
            black_box(straightforward(&bytes));
        },
    );
    println!(
        "summary: genicam 2048x2048 BayerRG8 to BGR: rovis from_raw {:.1} ms, copy then convert {:.1} ms, ratio {:.2}",
        rovis.as_secs_f64() * 1e3,
        copied.as_secs_f64() * 1e3,
        rovis.as_secs_f64() / copied.as_secs_f64()
    );
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let _emulator = runtime.block_on(Emulator::start("BENCH", 0));
    let (aravis, aravis_frames) = aravis_receiver();
    let (receive, receive_frames) = rovis_receiver(false);
    let (convert, convert_frames) = rovis_receiver(true);
    let ms = |duration: Duration| duration.as_secs_f64() * 1e3;
    println!(
        "summary: genicam emulator 2048x2048 BayerRG8, CPU per complete frame: arv-camera-test-0.8 {:.1} ms ({aravis_frames} frames), \
         rovis receive {:.1} ms ({receive_frames} frames), rovis receive + demosaic {:.1} ms ({convert_frames} frames); receive ratio {:.2}",
        ms(aravis),
        ms(receive),
        ms(convert),
        ms(receive) / ms(aravis).max(0.001)
    );
    let (call, verdict, inspection) = runtime.block_on(trigger_to_verdict());
    println!(
        "summary: genicam trigger to verdict, 2048x2048 BayerRG8, whole-frame blob_count, median of {TRIGGERS}: {:.1} ms = \
         Trigger call {:.1} ms (of which demosaic {:.1} ms; the rest camera thread, TriggerSoftware, exposure and transfer) \
         + inspection {:.1} ms + delivery {:.1} ms",
        ms(verdict),
        ms(call),
        ms(rovis),
        ms(inspection),
        ms(verdict.saturating_sub(call + inspection))
    );
}

/// Triggers fired for the latency figures.
const TRIGGERS: usize = 15;

/// A whole-frame check, as a presence check on a part would be: dark blobs by Otsu.
const WHOLE_FRAME_TASK: &str = "name = \"frame\"\ndescription = \"dark blobs over the whole frame\"\n\
    [[steps]]\nname = \"blobs\"\nkind = \"blob_count\"\nregion = [0, 0, 2048, 2048]\n\
    min_area_px = 50\nmin_count = 0\nmax_count = 1000000\n";

/// Median trigger-call, verdict and inspection times over [`TRIGGERS`] triggers.
async fn trigger_to_verdict() -> (Duration, Duration, Duration) {
    let genicam = toml::from_str(&format!(
        "device = \"{ADDRESS}\"\ntrigger = \"software\"\nfeatures = [\
         {{ name = \"Width\", value = {SIDE} }}, {{ name = \"Height\", value = {SIDE} }}, \
         {{ name = \"PixelFormat\", value = \"BayerRG8\" }}]"
    ))
    .unwrap();
    let camera = CameraConfig {
        frame_rate_hz: Some(25.0),
        synthetic: None,
        genicam: Some(genicam),
        ..CameraConfig::synthetic("line")
    };
    let server = TestServer::start(config_with(vec![camera])).await;
    server.wait_ready().await;
    let client = server.client().await;
    client
        .put_task(pb::PutTaskRequest {
            document: WHOLE_FRAME_TASK.into(),
            format: pb::TaskFormat::Toml as i32,
        })
        .await
        .unwrap();
    let mut results = client
        .monitor_inspections(pb::MonitorInspectionsRequest {
            task: "frame".into(),
            camera: Some(pb::CameraRef {
                camera_id: "line".into(),
                eye: 0,
            }),
            on_trigger: true,
            ..Default::default()
        })
        .await
        .unwrap();
    let (mut calls, mut verdicts, mut inspections) = (Vec::new(), Vec::new(), Vec::new());
    for part in 0..TRIGGERS {
        let fired_at = Instant::now();
        client
            .trigger(pb::TriggerRequest {
                camera_id: "line".into(),
                label: format!("part-{part}"),
            })
            .await
            .unwrap();
        calls.push(fired_at.elapsed());
        let result = futures::StreamExt::next(&mut results)
            .await
            .unwrap()
            .unwrap();
        verdicts.push(fired_at.elapsed());
        inspections.push(Duration::from_secs_f64(result.millis / 1e3));
    }
    server.stop().await;
    let median = |mut values: Vec<Duration>| {
        values.sort();
        values[values.len() / 2]
    };
    (median(calls), median(verdicts), median(inspections))
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
