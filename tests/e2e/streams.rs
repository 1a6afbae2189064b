//! The gRPC server streams over HTTP as Server-Sent Events (TrackSegmentation, CenterContainer,
//! Calibrate): the same messages as events, and bad requests refused before any stream starts.

use rovis_e2e::{TestServer, config_with, synthetic_camera};
use serde_json::{Value, json};

/// POSTs `body` and answers the status, and for a stream its events (name, data) until it ends.
async fn post_events(server: &TestServer, path: &str, body: Value) -> (u16, Vec<(String, Value)>) {
    let response = reqwest::Client::new()
        .post(server.http(path))
        .json(&body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    let streaming = response.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/event-stream");
    let text = response.text().await.unwrap();
    if !streaming {
        return (
            status,
            vec![("body".into(), serde_json::from_str(&text).unwrap())],
        );
    }
    let events = text
        .split("\n\n")
        .filter_map(|block| {
            let name = block
                .lines()
                .find_map(|line| line.strip_prefix("event: "))?;
            let data = block.lines().find_map(|line| line.strip_prefix("data: "))?;
            Some((name.to_owned(), serde_json::from_str(data).unwrap()))
        })
        .collect();
    (status, events)
}

const ROI: &str = r#"{"x": 351, "y": 92, "width": 112, "height": 271}"#;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tracking_over_http_follows_the_bottle_with_one_id() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    server.wait_ready().await;
    let roi: Value = serde_json::from_str(ROI).unwrap();
    let (status, events) = post_events(
        &server,
        "/v1/track",
        json!({"camera": {"cameraId": "bumblebee"}, "roi": roi, "maxFrames": 3}),
    )
    .await;
    assert_eq!(status, 200);
    assert_eq!(events.len(), 3, "{events:?}");
    let mut ids = Vec::new();
    let mut sequences = Vec::new();
    for (name, frame) in &events {
        assert_eq!(name, "frame", "{frame}");
        let objects = frame["objects"].as_array().unwrap();
        let bottle = objects
            .iter()
            .find(|tracked| tracked["object"]["className"] == "bottle")
            .unwrap_or_else(|| panic!("no bottle in {frame}"));
        ids.push(bottle["id"].clone());
        sequences.push(
            frame["frameSequence"]
                .as_str()
                .unwrap()
                .parse::<u64>()
                .unwrap(),
        );
    }
    assert!(ids.iter().all(|id| *id == ids[0]), "{ids:?}");
    assert!(
        sequences.windows(2).all(|pair| pair[0] < pair[1]),
        "{sequences:?}"
    );

    // Refused before the stream, with the usual error body.
    let (status, body) = post_events(
        &server,
        "/v1/track",
        json!({"camera": {"cameraId": "bumblebee"}}),
    )
    .await;
    assert_eq!(status, 400);
    assert_eq!(body[0].1["code"], "INVALID_ARGUMENT");
    assert_eq!(body[0].1["violations"][0]["field"], "roi", "{body:?}");
    let (status, body) = post_events(
        &server,
        "/v1/track",
        json!({"camera": {"cameraId": "nope"}, "roi": roi}),
    )
    .await;
    assert_eq!(status, 404, "{body:?}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn centring_over_http_turns_the_head_until_the_fridge_is_centred() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    server.wait_ready().await;
    let turned = reqwest::Client::new()
        .put(server.http("/v1/cameras/bumblebee/pan-tilt"))
        .json(&json!({"panDeg": -24, "tiltDeg": 18}))
        .send()
        .await
        .unwrap();
    assert_eq!(turned.status(), 200);
    let (status, events) = post_events(
        &server,
        "/v1/containers/fridge/center",
        json!({"cameraId": "bumblebee", "tolerancePx": 5}),
    )
    .await;
    assert_eq!(status, 200);
    assert!(events.iter().all(|(name, _)| name == "step"), "{events:?}");
    let (_, last) = events.last().unwrap();
    assert_eq!(last["done"], true, "{last}");
    assert_eq!(last["action"], "CENTERING_ACTION_CENTRED", "{last}");
    assert_eq!(events[0].1["action"], "CENTERING_ACTION_TURN");

    let (status, body) = post_events(
        &server,
        "/v1/containers/garage/center",
        json!({"cameraId": "bumblebee"}),
    )
    .await;
    assert_eq!(status, 404);
    assert!(
        body[0].1["message"]
            .as_str()
            .unwrap()
            .contains("unknown container 'garage'"),
        "{body:?}"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn calibration_over_http_refuses_what_it_cannot_calibrate_before_streaming() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let (status, body) = post_events(
        &server,
        "/v1/calibrate",
        json!({"cameraId": "bumblebee", "capturePairs": 5, "pattern": {"columns": 9, "rows": 6, "squareM": 0.025}}),
    )
    .await;
    assert_eq!(status, 409, "{body:?}");
    assert_eq!(body[0].1["code"], "FAILED_PRECONDITION");
    assert!(
        body[0].1["message"].as_str().unwrap().contains("synthetic"),
        "{body:?}"
    );
    let (status, body) = post_events(&server, "/v1/calibrate", json!({})).await;
    assert_eq!(status, 400, "{body:?}");
    assert_eq!(body[0].1["code"], "INVALID_ARGUMENT");
    server.stop().await;
}
