//! TrackSegmentation: the closed loop over a live camera stream, through gRPC and the CLI.

use std::collections::BTreeMap;

use futures::StreamExt;
use rovis_e2e::{TestServer, config_with, refusal, scene_roi, synthetic_camera};
use rovis_proto::rovis::v1 as pb;

fn area_of_overlap(a: &pb::Rect, b: &pb::Rect) -> u32 {
    let width = (a.x + a.width)
        .min(b.x + b.width)
        .saturating_sub(a.x.max(b.x));
    let height = (a.y + a.height)
        .min(b.y + b.height)
        .saturating_sub(a.y.max(b.y));
    width * height
}

fn track_request(roi: pb::Rect, frames: u32) -> pb::TrackSegmentationRequest {
    pb::TrackSegmentationRequest {
        camera: Some(pb::CameraRef {
            camera_id: "bumblebee".into(),
            eye: pb::Eye::Left as i32,
        }),
        roi: Some(roi),
        max_frames: frames,
        max_rate_hz: 10.0,
        ..Default::default()
    }
}

/// Office light drops to candle light at once in the middle of the stream: every object stays
/// recognised, under the id it got on the first frame.
#[tokio::test]
async fn ids_and_classes_hold_while_the_light_drops_to_candle_light() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let roi = scene_roi(&truth, 30);
    let mut updates = client
        .track_segmentation(track_request(roi, 8))
        .await
        .unwrap();
    let mut ids: BTreeMap<String, u32> = BTreeMap::new();
    let mut last_sequence = 0;
    let mut messages = 0;
    // Per object, the messages in which a full sweep (re)acquired it instead of the local
    // search holding it.
    let mut reacquired: BTreeMap<String, Vec<u32>> = BTreeMap::new();
    while let Some(update) = updates.next().await {
        let update = update.unwrap();
        messages += 1;
        assert!(update.frame_sequence > last_sequence, "{update:?}");
        last_sequence = update.frame_sequence;
        assert!(update.capture_time.is_some());
        assert_eq!(update.roi, Some(roi));
        if messages == 1 {
            assert!(update.full_sweep);
        }
        for object in &truth.objects {
            let bbox = object.left_bbox.unwrap();
            let tracked = update
                .objects
                .iter()
                .find(|tracked| {
                    let found = tracked.object.as_ref().unwrap().bbox.unwrap();
                    area_of_overlap(&found, &bbox) * 2 > bbox.width * bbox.height
                })
                .unwrap_or_else(|| panic!("message {messages}: {} lost: {update:?}", object.name));
            let recognised = tracked.object.as_ref().unwrap();
            assert_eq!(
                recognised.object_class, object.object_class,
                "message {messages}: {}",
                object.name
            );
            if !tracked.locked {
                reacquired
                    .entry(object.name.clone())
                    .or_default()
                    .push(messages);
            }
            let id = *ids.entry(object.name.clone()).or_insert(tracked.id);
            assert_eq!(
                tracked.id, id,
                "message {messages}: {} changed id",
                object.name
            );
        }
        if messages == 3 {
            client
                .set_illumination("bumblebee", 15.0, 2800.0)
                .await
                .unwrap();
        }
    }
    assert_eq!(messages, 8);
    // The first frame, and at most the frame where the light dropped: the hue jumps further
    // than a local search goes, and the sweep re-acquires the objects under their ids. (Not
    // a count of full sweeps: under candle light a sweep may also pick up a thin strip of
    // noise that comes and goes, and while its track is lost every frame sweeps, with the
    // objects still held by their local searches.)
    for (name, messages) in &reacquired {
        assert!(
            messages.len() <= 2,
            "{name} re-acquired in messages {messages:?}"
        );
    }
    assert_eq!(ids.len(), truth.objects.len());
    let distinct: std::collections::BTreeSet<_> = ids.values().collect();
    assert_eq!(distinct.len(), ids.len(), "{ids:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_cli_prints_a_json_line_per_frame() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let roi = scene_roi(&truth, 30);
    let roi = format!("{},{},{},{}", roi.x, roi.y, roi.width, roi.height);
    let printed = server
        .rovis(&[
            "--json",
            "track",
            "bumblebee",
            "--frames",
            "3",
            "--roi",
            &roi,
        ])
        .await;
    let lines: Vec<serde_json::Value> = printed
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    for line in &lines {
        let objects = line["objects"].as_array().unwrap();
        let mut classes: Vec<&str> = objects
            .iter()
            .map(|tracked| tracked["object"]["className"].as_str().unwrap())
            .filter(|class| *class != "noise")
            .collect();
        classes.sort_unstable();
        assert_eq!(classes, ["bottle", "bottle", "handle"], "{line}");
        assert!(
            objects
                .iter()
                .all(|tracked| tracked["id"].as_u64().unwrap() > 0)
        );
    }
    // Human-readable: one line per frame, the first one a sweep.
    let text = server
        .rovis(&["track", "bumblebee", "--frames", "2", "--roi", &roi])
        .await;
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2, "{text}");
    assert!(
        lines[0].contains("sweep") && lines[0].contains("bottle"),
        "{text}"
    );
    assert!(lines[1].contains("locked"), "{text}");
}

#[tokio::test]
async fn bad_tracking_requests_are_refused_before_the_stream_starts() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let roi = pb::Rect {
        x: 100,
        y: 100,
        width: 200,
        height: 200,
    };
    let refused = |request: pb::TrackSegmentationRequest| {
        let client = client.clone();
        async move { refusal(client.track_segmentation(request).await.unwrap_err()) }
    };
    let (code, field, message) = refused(track_request(
        pb::Rect {
            x: 900,
            y: 0,
            width: 200,
            height: 100,
        },
        1,
    ))
    .await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("roi"))
    );
    assert!(message.contains("1024x768"), "{message}");
    let mut request = track_request(roi, 1);
    request.width = 180;
    let (code, field, _) = refused(request).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("width"))
    );
    let mut request = track_request(roi, 1);
    request.max_rate_hz = f64::NAN;
    let (code, field, _) = refused(request).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("max_rate_hz"))
    );
    let mut request = track_request(roi, 1);
    request.camera = None;
    let (code, field, _) = refused(request).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("camera"))
    );
    let mut request = track_request(roi, 1);
    request.camera.as_mut().unwrap().camera_id = "nope".into();
    let (code, _, message) = refused(request).await;
    assert_eq!(code, tonic::Code::NotFound);
    assert!(
        message.contains("bumblebee"),
        "lists the known cameras: {message}"
    );
}
