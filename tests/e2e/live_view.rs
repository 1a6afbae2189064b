//! The live view over real HTTP: `GET /v1/cameras/{id}/stream.mjpg` as a browser's `<img>`
//! reads it — one shared encoder per camera eye, viewers that fall behind skip frames.

use std::collections::BTreeMap;
use std::time::Duration;

use opencv::prelude::*;
use rovis_e2e::{TestServer, config_with, decode, metric, synthetic_camera, wait_until};

/// Reads a multipart/x-mixed-replace stream part by part.
struct Parts {
    response: reqwest::Response,
    buffer: Vec<u8>,
}

impl Parts {
    /// The next part's sequence and JPEG.
    async fn next(&mut self) -> (u64, Vec<u8>) {
        loop {
            if let Some(end) = find(&self.buffer, b"\r\n\r\n") {
                let head = String::from_utf8_lossy(&self.buffer[..end]).into_owned();
                let field = |name: &str| -> u64 {
                    head.lines()
                        .find_map(|line| line.strip_prefix(name))
                        .unwrap_or_else(|| panic!("no {name} in {head}"))
                        .trim()
                        .parse()
                        .unwrap()
                };
                assert!(head.starts_with("--rovisframe\r\n"), "{head}");
                let length = field("Content-Length:") as usize;
                let start = end + 4;
                if self.buffer.len() >= start + length + 2 {
                    let jpeg = self.buffer[start..start + length].to_vec();
                    let sequence = field("X-Rovis-Sequence:");
                    self.buffer.drain(..start + length + 2);
                    return (sequence, jpeg);
                }
            }
            let chunk = tokio::time::timeout(Duration::from_secs(10), self.response.chunk())
                .await
                .expect("a frame within 10 s")
                .unwrap()
                .expect("the stream goes on");
            self.buffer.extend_from_slice(&chunk);
        }
    }
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack
        .windows(needle.len())
        .position(|window| window == needle)
}

async fn open(server: &TestServer, path: &str) -> Parts {
    let response = reqwest::get(server.http(path)).await.unwrap();
    assert_eq!(response.status(), 200);
    assert_eq!(
        response.headers()["content-type"],
        "multipart/x-mixed-replace; boundary=rovisframe"
    );
    Parts {
        response,
        buffer: Vec::new(),
    }
}

/// A series of the live view's metrics; 0 before it is first counted.
fn live_metric(metrics: &str, series: &str) -> f64 {
    metric(metrics, series).unwrap_or(0.0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn viewers_share_one_encoder_skip_what_they_miss_and_leave_nothing_running() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    server.wait_ready().await;
    let mut first = open(&server, "/v1/cameras/bumblebee/stream.mjpg").await;
    let mut second = open(&server, "/v1/cameras/bumblebee/stream.mjpg?eye=left").await;
    let mut seen: [BTreeMap<u64, Vec<u8>>; 2] = Default::default();
    for _ in 0..6 {
        for (index, viewer) in [&mut first, &mut second].into_iter().enumerate() {
            let (sequence, jpeg) = viewer.next().await;
            seen[index].insert(sequence, jpeg);
        }
    }
    let picture = decode(seen[0].values().next().unwrap());
    assert_eq!((picture.cols(), picture.rows()), (1024, 768));
    // One encoder: a frame both viewers got is the same JPEG, byte for byte.
    let common: Vec<&u64> = seen[0]
        .keys()
        .filter(|key| seen[1].contains_key(key))
        .collect();
    assert!(
        common.len() >= 3,
        "{:?} vs {:?}",
        seen[0].keys(),
        seen[1].keys()
    );
    for sequence in common {
        assert_eq!(seen[0][sequence], seen[1][sequence], "frame {sequence}");
    }
    let metrics = server.get_text("/metrics").await;
    assert_eq!(
        live_metric(&metrics, "rovis_live_view_viewers"),
        2.0,
        "{metrics}"
    );

    // The right eye is its own stream.
    let mut right = open(&server, "/v1/cameras/bumblebee/stream.mjpg?eye=right").await;
    let (_, jpeg) = right.next().await;
    assert_ne!(&jpeg, seen[0].values().next().unwrap());
    drop(right);

    // A viewer that joins late starts at the camera's newest frame, not at a backlog (the
    // viewers share a `watch` of the newest JPEG; what the kernel's socket buffers hold for a
    // reader that pauses is beyond the server's say).
    let camera_sequence = || async {
        reqwest::get(server.http("/v1/cameras/bumblebee/frame.jpg"))
            .await
            .unwrap()
            .headers()["x-rovis-sequence"]
            .to_str()
            .unwrap()
            .parse::<u64>()
            .unwrap()
    };
    let last_seen = *seen[0].keys().last().unwrap();
    wait_until(
        "the camera to move on from what the viewers saw",
        || async { camera_sequence().await > last_seen + 5 },
    )
    .await;
    let newest = camera_sequence().await;
    let mut late = open(&server, "/v1/cameras/bumblebee/stream.mjpg").await;
    let (joined, _) = late.next().await;
    assert!(
        joined + 3 >= newest,
        "joined at {joined}, camera at {newest}"
    );
    assert!(joined > *seen[0].keys().last().unwrap() + 5);
    drop(late);

    // Everyone gone: no viewer, and the encoder stops encoding.
    drop(first);
    drop(second);
    wait_until("the viewers to be counted out", || async {
        live_metric(
            &server.get_text("/metrics").await,
            "rovis_live_view_viewers",
        ) == 0.0
    })
    .await;
    // The encoders leave with their viewers (an encoder that kept running fails here).
    wait_until("the encoders to stop", || async {
        live_metric(
            &server.get_text("/metrics").await,
            "rovis_live_view_encoders",
        ) == 0.0
    })
    .await;

    // Refusals, as JSON errors.
    for (path, status, named) in [
        ("/v1/cameras/gripper/stream.mjpg", 404, "gripper"),
        ("/v1/cameras/bumblebee/stream.mjpg?eye=middle", 400, "eye"),
        ("/v1/cameras/bumblebee/stream.mjpg?fps=5", 400, "fps"),
    ] {
        let response = reqwest::get(server.http(path)).await.unwrap();
        assert_eq!(response.status(), status, "{path}");
        let body = response.text().await.unwrap();
        assert!(body.contains(named), "{path}: {body}");
    }
    server.stop().await;
}
