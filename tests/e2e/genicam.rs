//! GenICam cameras against Aravis's GigE Vision emulator on real sockets: discovery, frames
//! that are the emulator's test pattern to the pixel (Mono8, RGB8, a Bayer format after
//! demosaicing), features changed and refused, frames missing packets skipped, the camera
//! killed and brought back, and software and line triggers reaching the trigger-mode monitors.
//!
//! The emulator's pattern (aravis 0.8.26, src/arvfakecamera.c, `diagonal_ramp`): pixel (x, y)
//! of frame `id` has the value `(x + y + id) % 255` (times a gain/exposure scale that is 1 at
//! the emulator's defaults), grey for Mono8 and through a jet colour map for colour formats.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use opencv::core::{CV_8UC3, Mat, Scalar, Vec3b};
use opencv::prelude::*;
use rovis_e2e::gige::{ADDRESS, Emulator};
use rovis_e2e::{
    TestServer, config_with, factory_of, fault_camera, metric, next_of, refusal, synthetic_camera,
    wait_until,
};
use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::feature_value::Value;
use rovis_service::cameras::{
    CameraDescription, CameraDriver, Capture, CaptureMetadata, DeviceFrame, Eye,
};
use rovis_service::config::CameraConfig;
use rovis_vision::encoding::{BayerPattern, RawLayout, decode, from_raw};

/// A GenICam camera `line` on the emulator, named by `device` (its serial number or address),
/// with `extra` TOML keys for its [cameras.genicam] table.
fn gige_camera(device: &str, extra: &str) -> CameraConfig {
    let genicam = toml::from_str(&format!("device = \"{device}\"\n{extra}"))
        .expect("a [cameras.genicam] table");
    CameraConfig {
        description: "Aravis's GigE Vision emulator".into(),
        frame_rate_hz: Some(25.0),
        synthetic: None,
        genicam: Some(genicam),
        ..CameraConfig::synthetic("line")
    }
}

/// The newest frame after `after` as rovisd delivers it (PNG, lossless) and what the device
/// said of it.
async fn frame_after(
    client: &rovis_client::RovisClient,
    after: u64,
) -> (Mat, pb::DeviceFrame, u64) {
    let frame = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "line".into(),
            encoding: pb::ImageEncoding::Png as i32,
            after_sequence: after,
            ..Default::default()
        })
        .await
        .unwrap();
    let image = frame.images[0].image.as_ref().unwrap();
    let device = frame
        .metadata
        .unwrap()
        .device
        .expect("a GenICam frame's device data");
    (decode(&image.data).unwrap(), device, frame.sequence)
}

/// A frame after `after` whose pixel format is `format` (the frames already in flight when a
/// format changes still have the old one).
async fn frame_in(
    client: &rovis_client::RovisClient,
    format: &str,
    mut after: u64,
) -> (Mat, pb::DeviceFrame, u64) {
    for _ in 0..100 {
        let (image, device, sequence) = frame_after(client, after).await;
        if device.pixel_format == format {
            return (image, device, sequence);
        }
        after = sequence;
    }
    panic!("no {format} frame in 100");
}

/// How many frames the device sent from frame id `from` to `to`: GigE Vision's 16-bit block
/// ids run 1..=65535 and wrap (the emulator starts at 65400 to show it soon).
fn frames_between(from: u64, to: u64) -> u64 {
    if to >= from {
        to - from
    } else {
        to + 65_535 - from
    }
}

/// The emulator's ramp index at (x, y) of frame `id`.
fn ramp(x: i32, y: i32, id: u64) -> usize {
    ((x as u64 + y as u64 + id) % 255) as usize
}

fn pixel(image: &Mat, x: i32, y: i32) -> [u8; 3] {
    let value = image.at_2d::<Vec3b>(y, x).unwrap();
    [value[0], value[1], value[2]]
}

fn text(value: &str) -> Value {
    Value::Text(value.into())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_emulator_is_discovered_and_its_mono8_frames_are_its_test_pattern_exactly() {
    let emulator = Emulator::start("E2EMONO", 0).await;
    // Named by serial number: found through discovery.
    let server = TestServer::start(config_with(vec![gige_camera(&emulator.serial, "")])).await;
    server.wait_ready().await;
    let client = server.client().await;

    let devices = client.discover_devices().await.unwrap().devices;
    let device = devices
        .iter()
        .find(|device| device.serial == "E2EMONO")
        .unwrap_or_else(|| panic!("discovery finds the emulator: {devices:?}"));
    assert_eq!(
        (
            device.vendor.as_str(),
            device.model.as_str(),
            device.address.as_str(),
            device.protocol.as_str()
        ),
        ("Aravis", "Fake", ADDRESS, "GigEVision")
    );
    let camera = client.list_cameras().await.unwrap().cameras.remove(0);
    assert_eq!(
        (camera.driver.as_str(), camera.width, camera.height),
        ("genicam", 512, 512)
    );

    let (image, first, sequence) = frame_after(&client, 0).await;
    assert_eq!(first.pixel_format, "Mono8");
    assert_eq!((image.cols(), image.rows()), (512, 512));
    for y in 0..512 {
        for x in 0..512 {
            let value = ramp(x, y, first.frame_id) as u8;
            assert_eq!(
                pixel(&image, x, y),
                [value; 3],
                "({x}, {y}) of frame {}",
                first.frame_id
            );
        }
    }
    // The next frame is the device's next one, with its own ramp and a later device clock.
    let (image, second, _) = frame_after(&client, sequence).await;
    let later = frames_between(first.frame_id, second.frame_id);
    assert!(
        (1..100).contains(&later),
        "frame {} after {}",
        second.frame_id,
        first.frame_id
    );
    assert!(second.timestamp_ns > first.timestamp_ns);
    let value = ramp(100, 7, second.frame_id) as u8;
    assert_eq!(pixel(&image, 100, 7), [value; 3]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn features_change_the_next_frames_and_bad_values_are_refused_changing_nothing() {
    let emulator = Emulator::start("E2EFEAT", 0).await;
    let server = TestServer::start(config_with(vec![gige_camera(ADDRESS, "")])).await;
    server.wait_ready().await;
    let client = server.client().await;

    let width = client.get_feature("line", "Width").await.unwrap();
    assert_eq!(width.r#type, pb::FeatureType::Integer as i32);
    assert_eq!(width.access, pb::FeatureAccess::ReadWrite as i32);
    assert_eq!(width.value.unwrap().value, Some(Value::Integer(512)));
    let Some(pb::camera_feature::Range::IntegerRange(range)) = width.range else {
        panic!("Width has an integer range: {:?}", width.range);
    };
    let exposure = client.get_feature("line", "ExposureTimeAbs").await.unwrap();
    assert_eq!(exposure.r#type, pb::FeatureType::Float as i32);
    let format = client.get_feature("line", "PixelFormat").await.unwrap();
    assert!(
        format.entries.iter().any(|entry| entry == "BayerRG8"),
        "{format:?}"
    );
    let listed = client.list_features("line").await.unwrap().features;
    for name in [
        "Width",
        "Height",
        "PixelFormat",
        "ExposureTimeAbs",
        "TriggerMode",
        "TriggerSoftware",
    ] {
        assert!(
            listed.iter().any(|feature| feature.name == name),
            "ListFeatures has {name}"
        );
    }

    // Refused, each naming the feature and what it allows; nothing written.
    let cases = [
        (
            "Width",
            Value::Integer(range.max + 1),
            "value",
            format!("outside {}..={}", range.min, range.max),
        ),
        ("Width", text("wide"), "value", "is an integer".to_owned()),
        (
            "PixelFormat",
            text("Mono99"),
            "value",
            "not one of".to_owned(),
        ),
        (
            "SensorWidth",
            Value::Integer(256),
            "value",
            "read-only".to_owned(),
        ),
        (
            "NoSuchFeature",
            Value::Integer(1),
            "name",
            "no feature 'NoSuchFeature'".to_owned(),
        ),
    ];
    for (name, value, field, message) in cases {
        let error = client
            .set_feature("line", name, value.clone())
            .await
            .unwrap_err();
        let (code, violated, text) = refusal(error);
        assert_eq!(
            code,
            tonic::Code::InvalidArgument,
            "{name} = {value:?}: {text}"
        );
        assert_eq!(violated.as_deref(), Some(field), "{name}: {text}");
        assert!(
            text.contains(name) && text.contains(&message),
            "{name}: {text}"
        );
    }
    let width = client.get_feature("line", "Width").await.unwrap();
    assert_eq!(width.value.unwrap().value, Some(Value::Integer(512)));
    // Over HTTP the same refusal, 400.
    let response = reqwest::Client::new()
        .put(server.http("/v1/cameras/line/features/Width"))
        .json(&serde_json::json!({ "text": "wide" }))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 400);

    // The CLI: discovery, one feature set (typed from the feature's declaration), a refusal.
    let discovered = server.rovis(&["cameras", "--discover"]).await;
    assert!(
        discovered.contains("E2EFEAT") && discovered.contains(ADDRESS),
        "{discovered}"
    );
    let set = server
        .rovis_json(&["feature", "line", "ExposureTimeAbs", "20000"])
        .await;
    assert_eq!(set["value"]["float"], 20000.0, "{set}");
    let listed = server.rovis(&["feature", "line"]).await;
    assert!(
        listed.contains("PixelFormat") && listed.contains("Mono8"),
        "{listed}"
    );
    let (status, _, stderr) = server
        .rovis_status(&["feature", "line", "Width", "wide"])
        .await;
    assert_ne!(status, 0);
    assert!(stderr.contains("'Width' is an integer"), "{stderr}");
    client
        .set_feature("line", "ExposureTimeAbs", Value::Float(10_000.0))
        .await
        .unwrap();

    // A new width reaches the next frames (the stream is rebuilt for the smaller payload).
    let (_, _, sequence) = frame_after(&client, 0).await;
    let set = client
        .set_feature("line", "Width", Value::Integer(256))
        .await
        .unwrap();
    assert_eq!(set.value.unwrap().value, Some(Value::Integer(256)));
    let mut after = sequence;
    let narrow = loop {
        let (image, _, sequence) = frame_after(&client, after).await;
        if image.cols() == 256 {
            break image;
        }
        after = sequence;
    };
    assert_eq!(narrow.rows(), 512);
    let camera = client.list_cameras().await.unwrap().cameras.remove(0);
    assert_eq!(camera.width, 256);

    // Colour: RGB8 is the jet colour map of the ramp; learn the map from it (every pixel of
    // one ramp index must agree), then a BayerRG8 frame must be, to the pixel, the emulator's
    // mosaic of that map demosaiced by rovisd's one path.
    client
        .set_feature("line", "PixelFormat", text("RGB8"))
        .await
        .unwrap();
    let (rgb, device, sequence) = frame_in(&client, "RGB8", 0).await;
    let mut jet: Vec<Option<[u8; 3]>> = vec![None; 255];
    for y in 0..rgb.rows() {
        for x in 0..rgb.cols() {
            let [b, g, r] = pixel(&rgb, x, y);
            let seen = jet[ramp(x, y, device.frame_id)].get_or_insert([r, g, b]);
            assert_eq!(
                *seen,
                [r, g, b],
                "RGB8 ({x}, {y}) is its ramp index's colour"
            );
        }
    }
    client
        .set_feature("line", "PixelFormat", text("BayerRG8"))
        .await
        .unwrap();
    let (bayer, device, _) = frame_in(&client, "BayerRG8", sequence).await;
    let (width, height) = (bayer.cols(), bayer.rows());
    let mut mosaic = Vec::with_capacity((width * height) as usize);
    for y in 0..height {
        for x in 0..width {
            let [r, g, b] = jet[ramp(x, y, device.frame_id)].expect("each index seen in RGB8");
            // As the emulator writes BayerRG8: blue at (even, even), red at (odd, odd) (its
            // comment says RG; its code puts blue first). rovisd reads it as PFNC's RG says.
            mosaic.push(match (x % 2, y % 2) {
                (0, 0) => b,
                (1, 1) => r,
                _ => g,
            });
        }
    }
    let expected = from_raw(
        &mosaic,
        width as u32,
        height as u32,
        RawLayout::Bayer(BayerPattern::Rggb),
    )
    .unwrap();
    let mut differing = Mat::default();
    opencv::core::absdiff(&bayer, &expected, &mut differing).unwrap();
    let differing = differing.reshape(1, 0).unwrap();
    assert_eq!(
        opencv::core::count_non_zero(&differing).unwrap(),
        0,
        "BayerRG8 frame differs"
    );
    drop(emulator);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_missing_packets_are_counted_and_skipped_never_published() {
    // 2 packets in a thousand lost: about one frame in three (188 packets each) misses one.
    // Aravis asks for each again; the emulator (aravis 0.8.26, and to its latest version)
    // does not implement resends, so those frames stay incomplete.
    let _emulator = Emulator::start("E2ELOSS", 2).await;
    let server = TestServer::start(config_with(vec![gige_camera(ADDRESS, "")])).await;
    server.wait_ready().await;
    let client = server.client().await;
    let (_, first, mut sequence) = frame_after(&client, 0).await;
    let (mut last, mut published) = (first.frame_id, 1u64);
    // About 100 of the device's frames (4 s at its 25 fps); each published one is whole.
    while frames_between(first.frame_id, last) < 100 {
        let (image, device, next) = frame_after(&client, sequence).await;
        for (x, y) in [(0, 0), (511, 511), (200, 300)] {
            let value = ramp(x, y, device.frame_id) as u8;
            assert_eq!(
                pixel(&image, x, y),
                [value; 3],
                "frame {} is whole",
                device.frame_id
            );
        }
        (last, sequence, published) = (device.frame_id, next, published + 1);
    }
    let exposition = server.get_text("/metrics").await;
    let series = |name: &str| metric(&exposition, name).unwrap_or(0.0);
    let incomplete = series("rovis_camera_incomplete_frames_total{camera=\"line\"}");
    let requested =
        series("rovis_camera_packets_total{camera=\"line\",event=\"resend_requested\"}");
    let missing = series("rovis_camera_packets_total{camera=\"line\",event=\"missing\"}");
    assert!(
        incomplete >= 1.0,
        "some of ~100 frames miss a packet at 0.2 % loss"
    );
    assert!(
        requested > 0.0 && missing > 0.0,
        "requested {requested}, missing {missing}"
    );
    let sent = frames_between(first.frame_id, last) + 1;
    assert!(published < sent, "{published} published of {sent} sent");
    let health = client.list_cameras().await.unwrap().cameras[0]
        .health
        .clone()
        .unwrap();
    assert!(health.frames_incomplete as f64 >= incomplete, "{health:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_camera_killed_and_restarted_comes_back_without_restarting_rovisd() {
    let mut emulator = Emulator::start("E2EGONE", 0).await;
    let server = TestServer::start(config_with(vec![gige_camera(
        ADDRESS,
        "frame_timeout_ms = 500",
    )]))
    .await;
    server.wait_ready().await;
    let client = server.client().await;
    let (_, _, before) = frame_after(&client, 0).await;

    emulator.kill();
    let state = |client: rovis_client::RovisClient| async move {
        client.list_cameras().await.unwrap().cameras[0]
            .health
            .clone()
            .unwrap()
    };
    wait_until("the camera's outage shows in its health", || {
        let client = client.clone();
        async move { state(client).await.state == pb::CameraState::Reconnecting as i32 }
    })
    .await;
    let health = state(client.clone()).await;
    assert!(
        health.last_error.contains("no complete frame"),
        "{}",
        health.last_error
    );
    // A feature request meanwhile is refused as unavailable, not left hanging.
    let (code, _, message) = refusal(client.get_feature("line", "Width").await.unwrap_err());
    assert_eq!(code, tonic::Code::Unavailable, "{message}");

    emulator.restart();
    wait_until("the camera streams again", || {
        let client = client.clone();
        async move { state(client).await.state == pb::CameraState::Streaming as i32 }
    })
    .await;
    let (image, _, after) = frame_after(&client, before).await;
    assert!(after > before && image.cols() == 512);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_software_trigger_gives_one_inspection_of_exactly_the_exposure_it_fired() {
    let _emulator = Emulator::start("E2ETRIG", 0).await;
    let server = TestServer::start(config_with(vec![gige_camera(
        ADDRESS,
        "trigger = \"software\"",
    )]))
    .await;
    // Armed and answering is ready, though no frame comes before a trigger.
    server.wait_ready().await;
    let client = server.client().await;
    let mode = client.get_feature("line", "TriggerMode").await.unwrap();
    assert_eq!(mode.value.unwrap().value, Some(text("On")));
    let source = client.get_feature("line", "TriggerSource").await.unwrap();
    assert_eq!(source.value.unwrap().value, Some(text("Software")));
    client
        .put_task(pb::PutTaskRequest {
            document: rovis_e2e::blob_task("ramp", "any frame of the emulator passes"),
            format: pb::TaskFormat::Toml as i32,
        })
        .await
        .unwrap();
    let mut results = client
        .monitor_inspections(pb::MonitorInspectionsRequest {
            task: "ramp".into(),
            camera: Some(pb::CameraRef {
                camera_id: "line".into(),
                eye: 0,
            }),
            on_trigger: true,
            ..Default::default()
        })
        .await
        .unwrap();
    for part in 1..=3u64 {
        let label = format!("part-{part}");
        let fired = client
            .trigger(pb::TriggerRequest {
                camera_id: "line".into(),
                label: label.clone(),
            })
            .await
            .unwrap();
        assert_eq!((fired.trigger_id, fired.monitors), (part, 1));
        // One exposure per trigger: the camera published exactly that frame.
        assert_eq!(fired.frame_sequence, part, "{fired:?}");
        let result = futures::StreamExt::next(&mut results)
            .await
            .unwrap()
            .unwrap();
        assert_eq!(
            (
                result.trigger_id,
                result.trigger_label.as_str(),
                result.frame_sequence
            ),
            (part, label.as_str(), fired.frame_sequence)
        );
        assert!(result.passed, "{result:?}");
    }
    let health = client.list_cameras().await.unwrap().cameras[0]
        .health
        .clone()
        .unwrap();
    assert_eq!(health.frames_captured, 3);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_config_feature_the_device_refuses_keeps_the_camera_closed_saying_why() {
    let _emulator = Emulator::start("E2ECONF", 0).await;
    let server = TestServer::start(config_with(vec![gige_camera(
        ADDRESS,
        "features = [{ name = \"Width\", value = 100000 }]",
    )]))
    .await;
    let client = server.client().await;
    wait_until("the refused feature shows in the camera's health", || {
        let client = client.clone();
        async move {
            let health = client.list_cameras().await.unwrap().cameras[0]
                .health
                .clone()
                .unwrap();
            health
                .last_error
                .contains("the config's feature Width was refused")
        }
    })
    .await;
    let health = client.list_cameras().await.unwrap().cameras[0]
        .health
        .clone()
        .unwrap();
    assert!(
        health.last_error.contains("100000 is outside"),
        "{}",
        health.last_error
    );
    assert_eq!(health.frames_captured, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_line_triggered_camera_is_armed_on_its_line_and_refuses_a_software_trigger() {
    let _emulator = Emulator::start("E2ELINE", 0).await;
    let server = TestServer::start(config_with(vec![gige_camera(
        ADDRESS,
        "trigger = \"Line0\"\ntrigger_activation = \"RisingEdge\"",
    )]))
    .await;
    server.wait_ready().await;
    let client = server.client().await;
    let source = client.get_feature("line", "TriggerSource").await.unwrap();
    assert_eq!(source.value.unwrap().value, Some(text("Line0")));
    let mode = client.get_feature("line", "TriggerMode").await.unwrap();
    assert_eq!(mode.value.unwrap().value, Some(text("On")));
    let error = client
        .trigger(pb::TriggerRequest {
            camera_id: "line".into(),
            label: "part".into(),
        })
        .await
        .unwrap_err();
    let (code, _, message) = refusal(error);
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    assert!(message.contains("input line Line0"), "{message}");
    let health = client.list_cameras().await.unwrap().cameras[0]
        .health
        .clone()
        .unwrap();
    assert_eq!(health.frames_captured, 0, "{health:?}");
}

/// A camera whose input line the test pulses: one frame per pulse, marked as the GenICam driver
/// marks a hardware-triggered frame. The emulator has no input line to pulse (with
/// TriggerSource Line0 it sends nothing), so the pulse is what this driver stands in for.
struct PulsedLine {
    pulses: Arc<AtomicU64>,
    sent: u64,
}

impl CameraDriver for PulsedLine {
    fn describe(&self) -> CameraDescription {
        CameraDescription {
            width: 128,
            height: 96,
            ..fault_camera("pulsed", "a camera triggered by its Line1")
        }
    }

    fn open(&mut self) -> Result<(), String> {
        Ok(())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        if self.sent >= self.pulses.load(Ordering::SeqCst) {
            return Ok(None);
        }
        self.sent += 1;
        let grey = Scalar::all((self.sent * 40 % 255) as f64);
        let image = Mat::new_rows_cols_with_default(96, 128, CV_8UC3, grey)
            .map_err(|error| error.to_string())?;
        Ok(Some(Capture {
            eyes: vec![image],
            metadata: CaptureMetadata {
                device: Some(DeviceFrame {
                    frame_id: self.sent,
                    trigger_line: Some("Line1".into()),
                    ..DeviceFrame::default()
                }),
                ..CaptureMetadata::default()
            },
            captured_at: None,
        }))
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_frame_a_line_triggers_is_one_trigger_mode_inspection_none_skipped() {
    let pulses = Arc::new(AtomicU64::new(0));
    let driver_pulses = pulses.clone();
    let camera = synthetic_camera("line");
    let factory = factory_of(move || PulsedLine {
        pulses: driver_pulses.clone(),
        sent: 0,
    });
    let server = TestServer::start_with_drivers(
        config_with(vec![camera.clone()]),
        Some(vec![(camera, factory)]),
    )
    .await;
    let client = server.client().await;
    client
        .put_task(pb::PutTaskRequest {
            document: rovis_e2e::blob_task("part", "any frame passes"),
            format: pb::TaskFormat::Toml as i32,
        })
        .await
        .unwrap();
    let monitor = || {
        client.monitor_inspections(pb::MonitorInspectionsRequest {
            task: "part".into(),
            camera: Some(pb::CameraRef {
                camera_id: "line".into(),
                eye: 0,
            }),
            on_trigger: true,
            ..Default::default()
        })
    };
    // Two monitors: each sees every part. Both are subscribed once their streams are answered.
    let (mut first, mut second) = (monitor().await.unwrap(), monitor().await.unwrap());
    // Five parts at once: faster than a monitor inspects, so they queue and none is lost.
    pulses.fetch_add(5, Ordering::SeqCst);
    for results in [&mut first, &mut second] {
        for part in 1..=5u64 {
            let result = next_of(results, &format!("part {part}")).await.unwrap();
            assert_eq!(
                (
                    result.trigger_id,
                    result.trigger_label.as_str(),
                    result.frame_sequence,
                    result.origin
                ),
                (part, "Line1", part, pb::InspectionOrigin::Trigger as i32),
                "{result:?}"
            );
        }
    }
    // The next part is the sixth frame, not a repeat of one already inspected.
    pulses.fetch_add(1, Ordering::SeqCst);
    let result = next_of(&mut first, "part 6").await.unwrap();
    assert_eq!((result.trigger_id, result.frame_sequence), (6, 6));
    let frame = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "line".into(),
            after_sequence: 5,
            ..Default::default()
        })
        .await
        .unwrap();
    let device = frame.metadata.unwrap().device.unwrap();
    assert_eq!(
        (device.frame_id, device.trigger_line.as_str()),
        (6, "Line1")
    );
}
