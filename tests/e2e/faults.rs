//! Cameras that fail: panicking drivers, devices that vanish and come back, deadlines.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use opencv::core::{CV_8UC3, Scalar};
use rovis_client::ClientOptions;
use rovis_e2e::{
    TestServer, config_with, factory_of, fault_camera, fault_frame, sample_data, synthetic_camera,
    wait_until,
};
use rovis_proto::rovis::v1 as pb;
use rovis_service::cameras::{CameraDescription, CameraDriver, Capture, Eye};
use rovis_service::config::{CameraConfig, FilesCameraConfig, OpencvCameraConfig};

/// A device that panics on its third capture, then cannot be opened twice, then works:
/// the fault injection the issue allows for what a real device cannot be made to do on cue.
struct FlakyDriver {
    captures: Arc<AtomicU32>,
    opens: Arc<AtomicU32>,
}

impl CameraDriver for FlakyDriver {
    fn describe(&self) -> CameraDescription {
        fault_camera("flaky", "fault injection")
    }

    fn open(&mut self) -> Result<(), String> {
        let attempt = self.opens.fetch_add(1, Ordering::SeqCst);
        // Attempt 0 is the first open; attempts 1 and 2 follow the panic and fail.
        if (1..=2).contains(&attempt) {
            Err(format!("usb device gone (open attempt {attempt})"))
        } else {
            Ok(())
        }
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        let count = self.captures.fetch_add(1, Ordering::SeqCst) + 1;
        if count == 3 {
            panic!("driver bug on capture {count}");
        }
        fault_frame(count).map(Some)
    }
}

#[tokio::test]
async fn a_panicking_driver_is_contained_and_the_camera_recovers() {
    let mut flaky = synthetic_camera("flaky");
    flaky.reconnect_initial_ms = 10;
    flaky.reconnect_max_ms = 40;
    let (captures, opens) = (Arc::new(AtomicU32::new(0)), Arc::new(AtomicU32::new(0)));
    let factory_counters = (captures.clone(), opens.clone());
    let factory = factory_of(move || FlakyDriver {
        captures: factory_counters.0.clone(),
        opens: factory_counters.1.clone(),
    });
    let healthy = synthetic_camera("bumblebee");
    let healthy_factory = rovis_service::cameras::driver_factory(&healthy).unwrap();
    let config = config_with(vec![flaky.clone(), healthy.clone()]);
    let server = TestServer::start_with_drivers(
        config,
        Some(vec![(flaky, factory), (healthy, healthy_factory)]),
    )
    .await;
    let client = server.client().await;
    wait_until("the flaky camera to get past its faults", || async {
        captures.load(Ordering::SeqCst) >= 8
    })
    .await;
    let cameras = client.list_cameras().await.unwrap().cameras;
    let flaky = cameras.iter().find(|camera| camera.id == "flaky").unwrap();
    let health = flaky.health.clone().unwrap();
    assert_eq!(
        health.state,
        pb::CameraState::Streaming as i32,
        "{health:?}"
    );
    assert!(
        health.last_error.contains("usb device gone"),
        "the last failure stays visible: {health:?}"
    );
    assert!(health.frames_dropped >= 1, "{health:?}");
    assert!(opens.load(Ordering::SeqCst) >= 4);
    let frame = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "flaky".into(),
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(frame.sequence >= 3);
    // The other camera never noticed.
    client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            ..Default::default()
        })
        .await
        .unwrap();
    let metrics = server.get_text("/metrics").await;
    assert!(
        metrics.contains(r#"rovis_camera_reconnects_total{camera="flaky"} 2"#),
        "{metrics}"
    );
    server.stop().await;
}

#[tokio::test]
async fn a_recording_that_vanishes_is_unavailable_and_recovers_when_it_returns() {
    let root = tempfile::tempdir().unwrap();
    let folder = root.path().join("run1");
    let restore = || {
        std::fs::create_dir_all(&folder).unwrap();
        for name in ["left01.jpg", "right01.jpg", "left02.jpg", "right02.jpg"] {
            std::fs::copy(sample_data().join(name), folder.join(name)).unwrap();
        }
    };
    restore();
    let mut camera = CameraConfig {
        files: Some(FilesCameraConfig {
            path: folder.clone(),
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("recorded")
    };
    camera.reconnect_initial_ms = 20;
    camera.reconnect_max_ms = 100;
    let server = TestServer::start(config_with(vec![camera])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let pair = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "recorded".into(),
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(
        pair.images.len(),
        2,
        "left/right files make a stereo camera"
    );
    assert!(pair.metadata.unwrap().source.contains("left0"));

    std::fs::remove_dir_all(&folder).unwrap();
    let state = |client: rovis_client::RovisClient| async move {
        client.list_cameras().await.unwrap().cameras[0]
            .health
            .clone()
            .unwrap()
    };
    wait_until("the camera to notice", || async {
        state(client.clone()).await.state == pb::CameraState::Reconnecting as i32
    })
    .await;
    let started = Instant::now();
    let error = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "recorded".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(error.code(), Some(tonic::Code::Unavailable), "{error}");
    assert!(
        error.to_string().contains("run1"),
        "says what is wrong: {error}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "answers at once, no hang"
    );

    restore();
    wait_until("the camera to recover", || async {
        state(client.clone()).await.state == pb::CameraState::Streaming as i32
    })
    .await;
    client
        .get_frame(pb::GetFrameRequest {
            camera_id: "recorded".into(),
            ..Default::default()
        })
        .await
        .unwrap();
    server.stop().await;
}

#[tokio::test]
async fn a_camera_that_never_opens_answers_unavailable_and_deadlines_are_honoured() {
    let broken = CameraConfig {
        opencv: Some(OpencvCameraConfig {
            source: "rtsp-camera-that-does-not-exist.invalid/stream".into(),
            width: None,
            height: None,
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("gripper")
    };
    let mut config = config_with(vec![synthetic_camera("bumblebee"), broken]);
    config.server.frame_wait_ms = 30_000;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let error = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "gripper".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(error.code(), Some(tonic::Code::Unavailable), "{error}");

    // A frame that will never come, asked for with a 500 ms deadline, ends well inside the
    // server's 30 s wait: the server answers UNAVAILABLE before the client's deadline.
    let impatient = server
        .client_with(ClientOptions {
            timeout: Duration::from_millis(500),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await;
    let started = Instant::now();
    let error = impatient
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            after_sequence: u64::MAX - 1,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(error.code(), Some(tonic::Code::Unavailable), "{error}");
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "took {:?}",
        started.elapsed()
    );
    server.stop().await;
}

#[tokio::test]
async fn an_opencv_video_source_streams_and_loops() {
    use opencv::prelude::*;
    use opencv::videoio::{VideoWriter, VideoWriterTrait};
    let folder = tempfile::tempdir().unwrap();
    let video = folder.path().join("cell.avi");
    {
        let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
        let mut writer = VideoWriter::new(
            video.to_str().unwrap(),
            fourcc,
            10.0,
            opencv::core::Size::new(160, 120),
            true,
        )
        .unwrap();
        assert!(
            writer.is_opened().unwrap(),
            "OpenCV's built-in MJPEG writer"
        );
        for shade in [40.0, 120.0, 200.0] {
            let image =
                Mat::new_rows_cols_with_default(120, 160, CV_8UC3, Scalar::all(shade)).unwrap();
            writer.write(&image).unwrap();
        }
        writer.release().unwrap();
    }
    let mut camera = CameraConfig {
        opencv: Some(OpencvCameraConfig {
            source: video.to_str().unwrap().to_owned(),
            width: None,
            height: None,
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("video")
    };
    camera.frame_rate_hz = Some(30.0);
    let server = TestServer::start(config_with(vec![camera])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let info = client.list_cameras().await.unwrap().cameras.remove(0);
    assert_eq!(
        (
            info.driver.as_str(),
            info.width,
            info.height,
            info.eyes.len()
        ),
        ("opencv", 160, 120, 1)
    );
    let first = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "video".into(),
            ..Default::default()
        })
        .await
        .unwrap();
    // Three frames in the file; frame 7 exists only if the video loops.
    let later = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "video".into(),
            after_sequence: first.sequence + 6,
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(later.sequence > first.sequence + 6);
    let health = client
        .list_cameras()
        .await
        .unwrap()
        .cameras
        .remove(0)
        .health
        .unwrap();
    assert_eq!(
        health.reconnect_attempts, 0,
        "looping is not a failure: {health:?}"
    );
    assert!(health.last_error.is_empty(), "{health:?}");
    server.stop().await;
}

/// A device that opens and then fails every capture (a camera whose cable carries power but
/// no data) was reopened in a hot loop that never looked at the stop flag: one core spent and a
/// server that could not shut down. Now each failure in a row waits longer.
struct NeverDelivers {
    captures: Arc<AtomicU32>,
}

impl CameraDriver for NeverDelivers {
    fn describe(&self) -> CameraDescription {
        fault_camera("never-delivers", "opens, then fails every capture")
    }

    fn open(&mut self) -> Result<(), String> {
        Ok(())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        self.captures.fetch_add(1, Ordering::SeqCst);
        Err("no data on the link".into())
    }
}

#[tokio::test]
async fn a_device_that_opens_but_never_delivers_is_retried_with_backoff_and_stops() {
    let mut dead = synthetic_camera("dead");
    dead.reconnect_initial_ms = 50;
    dead.reconnect_max_ms = 400;
    let captures = Arc::new(AtomicU32::new(0));
    let counter = captures.clone();
    let factory = factory_of(move || NeverDelivers {
        captures: counter.clone(),
    });
    // Before the first attempt, which the server's start makes.
    let started = Instant::now();
    let server = TestServer::start_with_drivers(
        config_with(vec![dead.clone()]),
        Some(vec![(dead, factory)]),
    )
    .await;
    let client = server.client().await;
    // Immediately, at once again (a glitch), then after 100, 200, 400 ms: the fifth attempt
    // comes 700 ms after the first at the earliest (a hot loop would make it in microseconds;
    // a slow machine only makes it later).
    wait_until("five attempts to open the device", || async {
        captures.load(Ordering::SeqCst) >= 5
    })
    .await;
    assert!(
        started.elapsed() >= Duration::from_millis(700),
        "five attempts in {:?}: no backoff",
        started.elapsed()
    );
    let error = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "dead".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    let (code, _, message) = rovis_e2e::refusal(error);
    assert_eq!(code, tonic::Code::Unavailable, "{message}");
    assert!(message.contains("no data on the link"), "{message}");
    let stopping = Instant::now();
    server.stop().await;
    assert!(
        stopping.elapsed() < Duration::from_secs(10),
        "shutdown hung"
    );
}

/// A device that delivers, then hangs inside a capture (a USB camera whose driver stops
/// answering) until told to go on.
struct HangingDriver {
    hang: Arc<std::sync::atomic::AtomicBool>,
    captures: Arc<AtomicU32>,
    /// When the capture under way began to hang (`None`: it has not).
    hung_since: Arc<std::sync::Mutex<Option<Instant>>>,
}

impl CameraDriver for HangingDriver {
    fn describe(&self) -> CameraDescription {
        fault_camera("hanging", "hangs inside a capture on cue")
    }

    fn open(&mut self) -> Result<(), String> {
        Ok(())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        while self.hang.load(Ordering::SeqCst) {
            self.hung_since
                .lock()
                .unwrap()
                .get_or_insert_with(Instant::now);
            std::thread::sleep(Duration::from_millis(10));
        }
        *self.hung_since.lock().unwrap() = None;
        let count = self.captures.fetch_add(1, Ordering::SeqCst) + 1;
        fault_frame(count).map(Some)
    }
}

/// Before, a camera that stalled without failing kept answering "the newest frame" with the last
/// one it delivered, however old: a robot would have acted on an image of the past. Now a
/// request answers UNAVAILABLE within its frame wait, the rest of the server answers meanwhile,
/// and the camera serves fresh frames again once the device does, without a restart.
#[tokio::test]
async fn a_camera_that_hangs_mid_stream_answers_unavailable_then_recovers() {
    let mut hanging = synthetic_camera("hanging");
    hanging.frame_rate_hz = Some(20.0);
    let hang = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let captures = Arc::new(AtomicU32::new(0));
    let hung_since = Arc::new(std::sync::Mutex::new(None));
    let shared = (hang.clone(), captures.clone(), hung_since.clone());
    let factory = factory_of(move || HangingDriver {
        hang: shared.0.clone(),
        captures: shared.1.clone(),
        hung_since: shared.2.clone(),
    });
    let mut config = config_with(vec![hanging.clone()]);
    config.server.frame_wait_ms = 400;
    let server = TestServer::start_with_drivers(config, Some(vec![(hanging, factory)])).await;
    let client = server.client().await;
    let newest = || {
        client.get_frame(pb::GetFrameRequest {
            camera_id: "hanging".into(),
            ..Default::default()
        })
    };
    let before = newest().await.expect("frames while the device works");
    hang.store(true, Ordering::SeqCst);
    // Past two frame periods (100 ms) the last frame is no longer "the newest frame": wait
    // until the device is inside a hung capture and has been for longer than that (the frame
    // before it is older still).
    rovis_e2e::wait_until("the device to hang for three frame periods", || {
        let hung = hung_since
            .lock()
            .unwrap()
            .is_some_and(|since| since.elapsed() > Duration::from_millis(150));
        async move { hung }
    })
    .await;
    let asked = Instant::now();
    let (code, _, message) = rovis_e2e::refusal(newest().await.unwrap_err());
    assert_eq!(code, tonic::Code::Unavailable, "{message}");
    assert!(message.contains("within 400 ms"), "{message}");
    assert!(
        asked.elapsed() < Duration::from_secs(5),
        "answered within its wait"
    );
    assert_eq!(client.list_cameras().await.unwrap().cameras.len(), 1);
    hang.store(false, Ordering::SeqCst);
    let after = newest()
        .await
        .expect("fresh frames once the device answers");
    assert!(
        after.sequence > before.sequence,
        "{} then {}",
        before.sequence,
        after.sequence
    );
    server.stop().await;
}
