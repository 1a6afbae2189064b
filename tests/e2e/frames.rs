//! Frames: both eyes, encodings, illumination, streaming with rate limits.

use std::time::Instant;

use futures::StreamExt;
use opencv::prelude::*;
use rovis_e2e::{TestServer, config_with, decode, mean_brightness, synthetic_camera};
use rovis_proto::rovis::v1 as pb;

fn frame_request(eye: pb::Eye, encoding: pb::ImageEncoding) -> pb::GetFrameRequest {
    pb::GetFrameRequest {
        camera_id: "bumblebee".into(),
        eye: eye as i32,
        encoding: encoding as i32,
        ..Default::default()
    }
}

#[tokio::test]
async fn png_frames_of_each_eye_have_the_right_size_and_differ_by_parallax() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let pair = client
        .get_frame(frame_request(pb::Eye::Unspecified, pb::ImageEncoding::Png))
        .await
        .unwrap();
    assert_eq!(pair.images.len(), 2, "a stereo camera sends both eyes");
    assert_eq!(pair.images[0].eye, pb::Eye::Left as i32);
    assert_eq!(pair.images[1].eye, pb::Eye::Right as i32);
    assert!(pair.capture_time.is_some() && pair.sequence >= 1);
    let left = decode(&pair.images[0].image.as_ref().unwrap().data);
    let right = decode(&pair.images[1].image.as_ref().unwrap().data);
    assert_eq!((left.cols(), left.rows()), (1024, 768));
    assert_eq!((right.cols(), right.rows()), (1024, 768));
    assert_ne!(
        left.data_bytes().unwrap(),
        right.data_bytes().unwrap(),
        "the eyes see the scene from different places"
    );

    for eye in [pb::Eye::Left, pb::Eye::Right] {
        let frame = client
            .get_frame(frame_request(eye, pb::ImageEncoding::Jpeg))
            .await
            .unwrap();
        assert_eq!(frame.images.len(), 1);
        let image = frame.images[0].image.clone().unwrap();
        assert_eq!(image.encoding, pb::ImageEncoding::Jpeg as i32);
        assert_eq!((image.width, image.height), (1024, 768));
        assert_eq!(&image.data[..2], &[0xFF, 0xD8], "a JPEG file");
    }
    let raw = client
        .get_frame(frame_request(pb::Eye::Right, pb::ImageEncoding::RawBgr8))
        .await
        .unwrap();
    assert_eq!(
        raw.images[0].image.as_ref().unwrap().data.len(),
        1024 * 768 * 3
    );

    for (eye, path) in [
        ("left", "frame.png"),
        ("right", "frame.png"),
        ("right", "frame.jpg"),
    ] {
        let response =
            reqwest::get(server.http(&format!("/v1/cameras/bumblebee/{path}?eye={eye}")))
                .await
                .unwrap();
        assert_eq!(response.status(), 200);
        assert!(
            response.headers()["x-rovis-sequence"]
                .to_str()
                .unwrap()
                .parse::<u64>()
                .unwrap()
                >= 1
        );
        let image = decode(&response.bytes().await.unwrap());
        assert_eq!((image.cols(), image.rows()), (1024, 768), "{eye} {path}");
    }
    server.stop().await;
}

#[tokio::test]
async fn frames_change_with_illumination() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let office = client
        .get_frame(frame_request(pb::Eye::Left, pb::ImageEncoding::Png))
        .await
        .unwrap();
    assert_eq!(office.metadata.clone().unwrap().illuminance_lux, 570.0);
    let bright = mean_brightness(&decode(&office.images[0].image.as_ref().unwrap().data));

    let changed = client
        .set_illumination("bumblebee", 15.0, 2800.0)
        .await
        .unwrap();
    let candle = client
        .get_frame(pb::GetFrameRequest {
            after_sequence: changed.effective_from_sequence - 1,
            ..frame_request(pb::Eye::Left, pb::ImageEncoding::Png)
        })
        .await
        .unwrap();
    let metadata = candle.metadata.clone().unwrap();
    assert_eq!(
        (metadata.illuminance_lux, metadata.color_temperature_k),
        (15.0, 2800.0)
    );
    let dark = mean_brightness(&decode(&candle.images[0].image.as_ref().unwrap().data));
    assert!(
        dark < 0.4 * bright,
        "15 lx is much darker than 570 lx: {dark} vs {bright}"
    );

    // The HTTP debug route does the same.
    let http = reqwest::Client::new();
    let response = http
        .put(server.http("/v1/debug/cameras/bumblebee/illumination"))
        .json(&serde_json::json!({"illuminanceLux": 1000, "colorTemperatureK": 6500}))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    let body: serde_json::Value = response.json().await.unwrap();
    let from: u64 = body["effectiveFromSequence"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    let lit = client
        .get_frame(pb::GetFrameRequest {
            after_sequence: from - 1,
            ..frame_request(pb::Eye::Left, pb::ImageEncoding::Png)
        })
        .await
        .unwrap();
    assert!(mean_brightness(&decode(&lit.images[0].image.as_ref().unwrap().data)) > bright);
    server.stop().await;
}

#[tokio::test]
async fn streams_are_rate_limited_skip_frames_and_stop_after_max_frames() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let started = Instant::now();
    let request = pb::StreamFramesRequest {
        camera_id: "bumblebee".into(),
        eye: pb::Eye::Left as i32,
        encoding: pb::ImageEncoding::Jpeg as i32,
        max_rate_hz: 4.0,
        max_frames: 5,
        ..Default::default()
    };
    let frames: Vec<pb::Frame> = client
        .stream_frames(request)
        .await
        .unwrap()
        .map(|item| item.unwrap().frame.unwrap())
        .collect()
        .await;
    let elapsed = started.elapsed().as_secs_f64();
    assert_eq!(frames.len(), 5, "the stream ends after max_frames");
    // Four intervals of at least 1/4 s between five frames: a lower bound, so a slow machine cannot fail it.
    assert!(
        elapsed >= 4.0 * 0.25 * 0.95,
        "5 frames at 4 Hz took only {elapsed} s"
    );
    let sequences: Vec<u64> = frames.iter().map(|frame| frame.sequence).collect();
    assert!(
        sequences.windows(2).all(|pair| pair[1] > pair[0]),
        "{sequences:?}"
    );
    // The camera runs at 20 Hz, so a 4 Hz stream skips frames rather than queueing them.
    assert!(
        sequences.windows(2).any(|pair| pair[1] - pair[0] > 1),
        "{sequences:?}"
    );
    server.stop().await;
}

#[tokio::test]
async fn a_14_megapixel_raw_frame_fits_the_message_limit() {
    let mut camera = synthetic_camera("bumblebee");
    camera.frame_rate_hz = Some(2.0);
    if let Some(synthetic) = camera.synthetic.as_mut() {
        synthetic.width = 4608;
        synthetic.height = 3288;
        synthetic.supersampling = 1;
    }
    let server = TestServer::start(config_with(vec![camera])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let frame = client
        .get_frame(frame_request(pb::Eye::Left, pb::ImageEncoding::RawBgr8))
        .await
        .unwrap();
    let image = frame.images[0].image.clone().unwrap();
    assert_eq!((image.width, image.height), (4608, 3288));
    assert_eq!(
        image.data.len(),
        4608 * 3288 * 3,
        "45 MB in one message, far above gRPC's 4 MB default"
    );
    server.stop().await;
}
