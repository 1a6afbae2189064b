//! What an RPC costs in the service, in process (no sockets), next to the vision work it does,
//! in the same run: SegmentAndRecognize on the fridge ROI from the camera and from an uploaded
//! PNG, against the vision core alone (segment, classify, feature points) on the same frame.
//! The summary prints each one's median and its ratio to the core: what the service adds.

#![allow(
    clippy::expect_used,
    reason = "a benchmark stops at the first broken step"
)]

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

#[path = "../../vision/benches/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group};
use opencv::core::{Mat, Rect};
use rovis_proto::rovis::v1 as pb;
use rovis_service::cameras::Eye;
use rovis_service::config::Config;
use rovis_service::segmentation::segment::segment_and_recognize;
use rovis_service::server::{Started, start};
use rovis_vision::encoding::{ImageFormat, encode};
use rovis_vision::segment::ShapeClassifier;

/// The fridge's bottles in the embedded default camera's view.
const FRIDGE_ROI: pb::Rect = pb::Rect {
    x: 345,
    y: 86,
    width: 309,
    height: 539,
};

struct Fixture {
    runtime: tokio::runtime::Runtime,
    started: Started,
    _data: tempfile::TempDir,
    frame: Mat,
    camera_request: pb::SegmentAndRecognizeRequest,
    upload_request: pb::SegmentAndRecognizeRequest,
    classifier: Arc<ShapeClassifier>,
}

/// The embedded default configuration (the synthetic cameras), on a temporary database.
fn fixture() -> Fixture {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let data = tempfile::tempdir().expect("data directory");
    let mut config = Config::default();
    config.storage.data_dir = data.path().to_owned();
    let started = runtime
        .block_on(start(config, None))
        .expect("the default configuration starts");
    let camera = started
        .state
        .cameras
        .get("bumblebee")
        .expect("the default camera")
        .clone();
    let frame = runtime
        .block_on(camera.frame_after(0, Duration::from_secs(30), Eye::Left))
        .expect("a frame")
        .eye(Eye::Left)
        .expect("left eye")
        .clone();
    let camera_request = pb::SegmentAndRecognizeRequest {
        source: Some(pb::FrameSource {
            source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                camera_id: "bumblebee".into(),
                eye: pb::Eye::Left.into(),
            })),
        }),
        roi: Some(FRIDGE_ROI),
        ..Default::default()
    };
    let png = encode(&frame, ImageFormat::Png).expect("png");
    let upload_request = pb::SegmentAndRecognizeRequest {
        source: Some(pb::FrameSource {
            source: Some(pb::frame_source::Source::Image(pb::Image {
                data: png,
                ..Default::default()
            })),
        }),
        ..camera_request.clone()
    };
    let classifier = started.state.classes.classifier();
    Fixture {
        runtime,
        started,
        _data: data,
        frame,
        camera_request,
        upload_request,
        classifier,
    }
}

impl Fixture {
    fn service(&self, request: &pb::SegmentAndRecognizeRequest) -> usize {
        let response = self
            .runtime
            .block_on(segment_and_recognize(&self.started.state, request))
            .expect("segment and recognize");
        black_box(response.objects.len())
    }

    /// The vision work of the same request: what no service can avoid.
    fn core(&self) -> usize {
        let roi = Rect::new(
            FRIDGE_ROI.x as i32,
            FRIDGE_ROI.y as i32,
            FRIDGE_ROI.width as i32,
            FRIDGE_ROI.height as i32,
        );
        black_box(common::segment_and_recognize_core(
            &self.frame,
            roi,
            &self.classifier,
        ))
    }
}

fn benchmarks(criterion: &mut Criterion) {
    let fixture = fixture();
    let mut group = criterion.benchmark_group("segment_and_recognize_fridge_roi");
    group.sample_size(20);
    group.bench_function("vision_core", |bencher| bencher.iter(|| fixture.core()));
    group.bench_function("service_camera", |bencher| {
        bencher.iter(|| fixture.service(&fixture.camera_request))
    });
    group.bench_function("service_upload_png", |bencher| {
        bencher.iter(|| fixture.service(&fixture.upload_request))
    });
    group.finish();
}

fn summary() {
    let fixture = fixture();
    assert!(fixture.core() > 0, "the core finds the bottles");
    let core = common::median(15, || {
        fixture.core();
    });
    let camera = common::median(15, || {
        fixture.service(&fixture.camera_request);
    });
    let upload = common::median(15, || {
        fixture.service(&fixture.upload_request);
    });
    let millis = |duration: Duration| duration.as_secs_f64() * 1e3;
    println!(
        "summary: SegmentAndRecognize on the fridge ROI in process: vision core {:.1} ms; \
         service from the camera {:.1} ms ({:.2}x the core); from an uploaded PNG {:.1} ms \
         ({:.2}x)",
        millis(core),
        millis(camera),
        camera.as_secs_f64() / core.as_secs_f64(),
        millis(upload),
        upload.as_secs_f64() / core.as_secs_f64(),
    );
}

criterion_group!(benches, benchmarks);

fn main() {
    common::run(benches, summary);
}
