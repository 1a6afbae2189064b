//! Service-level tests: the whole state built as `serve` builds it (a temporary database, real
//! camera actors) but no listener. HTTP requests go through the real router with
//! `Router::oneshot`, so refusals and validation are checked without sockets or a process; the
//! end-to-end suite (tests/) keeps the wiring: real sockets, the real binaries, the browser.

use axum::body::Body;
use http::{Method, Request, StatusCode};
use http_body_util::BodyExt;
use tower::ServiceExt;

use opencv::prelude::*;

use crate::cameras::Eye;
use crate::config::{CameraConfig, Config};
use crate::server::{Started, start};

/// A started state over a temporary data directory, stopped (cameras joined) when dropped.
pub(crate) struct TestState {
    pub started: Started,
    _data: tempfile::TempDir,
}

impl TestState {
    /// The state with exactly these cameras (a synthetic one renders only when asked).
    pub async fn with_cameras(cameras: Vec<CameraConfig>) -> Self {
        Self::with_config(Config {
            cameras,
            ..Config::default()
        })
        .await
    }

    /// The state of this configuration, over a temporary data directory.
    pub async fn with_config(mut config: Config) -> Self {
        let data = tempfile::tempdir().expect("a temporary data directory");
        config.storage.data_dir = data.path().to_path_buf();
        let started = start(config, None).await.expect("the state starts");
        Self {
            started,
            _data: data,
        }
    }

    /// One HTTP request through the router: the status and the body as JSON (Null when empty
    /// or not JSON).
    pub async fn http(
        &self,
        method: Method,
        path: &str,
        body: Option<&str>,
    ) -> (StatusCode, serde_json::Value) {
        let mut request = Request::builder().method(method).uri(path);
        if body.is_some() {
            request = request.header("content-type", "application/json");
        }
        let request = request
            .body(body.map_or_else(Body::empty, |text| Body::from(text.to_owned())))
            .expect("a well-formed request");
        self.send(request).await
    }

    /// A request built by the caller (its own headers) through the router, answered as
    /// [`TestState::http`] answers.
    pub async fn send(&self, request: Request<Body>) -> (StatusCode, serde_json::Value) {
        self.send_until(request, None).await
    }

    /// [`TestState::send`] that takes a body still open after `patience` for a stream that
    /// started (MJPEG, SSE), answered with its status and Null.
    pub async fn send_until(
        &self,
        request: Request<Body>,
        patience: Option<std::time::Duration>,
    ) -> (StatusCode, serde_json::Value) {
        let response = crate::http::router(self.started.state.clone())
            .oneshot(request)
            .await
            .expect("the router answers");
        let status = response.status();
        let Some(bytes) = body_within(response.into_body(), patience).await else {
            return (status, serde_json::Value::Null);
        };
        (
            status,
            serde_json::from_slice(&bytes.to_bytes()).unwrap_or(serde_json::Value::Null),
        )
    }
}

impl TestState {
    /// One unary gRPC call through the real gate and tonic router, without sockets: the
    /// encoded request in a gRPC frame; answers the grpc-status code and message.
    pub async fn grpc(&self, path: &str, encoded: Vec<u8>) -> (tonic::Code, String) {
        self.grpc_until(path, encoded, None).await
    }

    /// [`TestState::grpc`] that takes a body still open after `patience` for a server stream
    /// that started: OK. (A unary answer's body and trailers follow its headers at once.)
    pub async fn grpc_until(
        &self,
        path: &str,
        encoded: Vec<u8>,
        patience: Option<std::time::Duration>,
    ) -> (tonic::Code, String) {
        use tower::Layer as _;
        let (routes, _health) =
            crate::grpc::routes(self.started.state.clone()).expect("the gRPC routes");
        let service =
            crate::runtime::gate::GrpcGateLayer::new(self.started.state.gate.clone()).layer(routes);
        let mut frame = vec![0u8];
        frame.extend_from_slice(&(encoded.len() as u32).to_be_bytes());
        frame.extend_from_slice(&encoded);
        let request = Request::builder()
            .method(Method::POST)
            .uri(format!("http://rovisd{path}"))
            .header("content-type", "application/grpc")
            .header("te", "trailers")
            .body(Body::from(frame))
            .expect("a gRPC request");
        let response = service.oneshot(request).await.expect("an answer");
        let mut headers = response.headers().clone();
        if let Some(status) = tonic::Status::from_header_map(&headers) {
            return (status.code(), status.message().to_owned());
        }
        let Some(collected) = body_within(response.into_body(), patience).await else {
            return (tonic::Code::Ok, "a stream started".to_owned());
        };
        if let Some(trailers) = collected.trailers() {
            headers.extend(trailers.clone());
        }
        // tonic reads its own status headers (code, percent-encoded message).
        tonic::Status::from_header_map(&headers).map_or_else(
            || (tonic::Code::Unknown, "no grpc-status".to_owned()),
            |status| (status.code(), status.message().to_owned()),
        )
    }
}

/// The whole body, or `None` when it is still open after `patience`.
async fn body_within<B>(
    body: B,
    patience: Option<std::time::Duration>,
) -> Option<http_body_util::Collected<bytes::Bytes>>
where
    B: axum::body::HttpBody<Data = bytes::Bytes>,
    B::Error: std::fmt::Debug,
{
    let collect = body.collect();
    let collected = match patience {
        None => collect.await,
        Some(patience) => tokio::time::timeout(patience, collect).await.ok()?,
    };
    Some(collected.expect("the body arrives"))
}

impl Drop for TestState {
    fn drop(&mut self) {
        let _ = self.started.stop.send(true);
        self.started.state.cameras.shutdown();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn http_refuses_bad_json_unknown_fields_wrong_types_and_unknown_routes() {
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let check =
        |(status, body): (StatusCode, serde_json::Value), expected: StatusCode, field: &str| {
            assert_eq!(status, expected, "{body}");
            let code = if expected == StatusCode::BAD_REQUEST {
                "INVALID_ARGUMENT"
            } else {
                "NOT_FOUND"
            };
            assert_eq!(body["code"], code, "{body}");
            if !field.is_empty() {
                assert_eq!(body["violations"][0]["field"], field, "{body}");
            }
            body
        };
    let put =
        |body: &'static str| test.http(Method::PUT, "/v1/cameras/bumblebee/pan-tilt", Some(body));
    check(put("{").await, StatusCode::BAD_REQUEST, "body");
    let unknown = check(
        put(r#"{"panDeg": 1, "yaw": 2}"#).await,
        StatusCode::BAD_REQUEST,
        "",
    );
    assert!(unknown.to_string().contains("yaw"), "{unknown}");
    check(
        put(r#"{"panDeg": "left"}"#).await,
        StatusCode::BAD_REQUEST,
        "panDeg",
    );
    check(
        put(r#"{"panDeg": 500, "tiltDeg": 0}"#).await,
        StatusCode::BAD_REQUEST,
        "pose.pan_deg",
    );
    for (path, status, field) in [
        (
            "/v1/cameras/bumblebee/frame.png?colour=red",
            StatusCode::BAD_REQUEST,
            "",
        ),
        (
            "/v1/cameras/bumblebee/frame.jpg?quality=500",
            StatusCode::BAD_REQUEST,
            "jpeg_quality",
        ),
        ("/v1/cameras/nope/frame.png", StatusCode::NOT_FOUND, ""),
        ("/v2/everything", StatusCode::NOT_FOUND, ""),
    ] {
        check(test.http(Method::GET, path, None).await, status, field);
    }
    let (status, pose) = test
        .http(Method::GET, "/v1/cameras/bumblebee/pan-tilt", None)
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(pose["pose"]["panDeg"], 0.0, "nothing changed: {pose}");
}

/// A server with the one synthetic camera `bumblebee`, warm for `keep_warm` after its last
/// reader, and that camera's handle (valid while the server lives).
async fn synthetic_camera_keeping_warm(
    keep_warm: std::time::Duration,
) -> (TestState, crate::cameras::CameraHandle) {
    let mut config = CameraConfig::synthetic("bumblebee");
    config.keep_warm_ms = keep_warm.as_millis() as u64;
    let test = TestState::with_cameras(vec![config]).await;
    let camera = test
        .started
        .state
        .cameras
        .get("bumblebee")
        .expect("configured")
        .clone();
    (test, camera)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_synthetic_camera_renders_nothing_until_a_frame_is_asked_for() {
    let keep_warm = std::time::Duration::from_millis(400);
    let (_test, camera) = synthetic_camera_keeping_warm(keep_warm).await;
    let captured = || camera.health().frames_captured;
    // The first frame (readiness needs it), then nothing while nobody asks.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while captured() == 0 {
        assert!(std::time::Instant::now() < deadline, "no first frame");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    // Then it parks: it captures nothing while parked (not parking fails the test).
    until_idle(&camera).await;
    // A request for a frame newer than the newest gets one, captured for it…
    let newest = camera.newest_sequence();
    let frame = camera
        .frame_after(newest, std::time::Duration::from_secs(30), Eye::Left)
        .await
        .expect("a fresh frame");
    assert!(frame.sequence > newest);
    // …and the camera stays warm for the next request of a client calling in a loop, which
    // then finds a fresh frame without waiting for a render…
    let answered = captured();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while captured() == answered {
        assert!(std::time::Instant::now() < deadline, "not kept warm");
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    // …until the keep-warm time has passed: then it parks (not parking fails the test).
    until_idle(&camera).await;
    // A subscription keeps it capturing; dropping it lets it idle again.
    let mut subscription = camera.subscribe(Eye::Left);
    for _ in 0..3 {
        subscription
            .changed()
            .await
            .expect("frames while subscribed");
    }
    drop(subscription);
    until_idle(&camera).await;
}

/// Waits until the camera parks (it captures nothing while parked); fails after 30 s.
async fn until_idle(camera: &crate::cameras::CameraHandle) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while !camera.health().idle {
        assert!(
            std::time::Instant::now() < deadline,
            "the camera kept capturing with nobody asking"
        );
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
}

/// The right eye costs as much as the left: a synthetic camera exposes it only while someone
/// reads it, and a reader of both eyes never gets a frame without it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_synthetic_camera_exposes_the_right_eye_only_for_its_readers() {
    let keep_warm = std::time::Duration::from_millis(300);
    let (_test, camera) = synthetic_camera_keeping_warm(keep_warm).await;
    let wait = std::time::Duration::from_secs(30);
    let next_left = || async {
        camera
            .frame_after(camera.newest_sequence(), wait, Eye::Left)
            .await
            .expect("a left frame")
    };
    let left = next_left().await;
    assert_eq!(
        left.eyes.len(),
        1,
        "a left-eye reader made the camera expose both"
    );
    // Asked for both while the camera is warm with left-only frames: the next pair, never a
    // fresh left-only frame.
    let pair = camera
        .frame_after(0, wait, Eye::Right)
        .await
        .expect("a pair");
    assert!(pair.sequence > left.sequence);
    assert_eq!(pair.eyes.len(), 2);
    assert_eq!(
        pair.eye(Eye::Right).expect("right").size().expect("size"),
        pair.eye(Eye::Left).expect("left").size().expect("size")
    );
    let mut subscription = camera.subscribe(Eye::Right);
    let mut last = pair.sequence;
    for _ in 0..3 {
        let frame = subscription.newer_than(last).await.expect("frames");
        last = frame.sequence;
        assert_eq!(
            frame.eyes.len(),
            2,
            "a stereo subscription got a left-only frame"
        );
    }
    drop(subscription);
    // Once the pair's readers have gone (and the keep-warm time with them: the camera parks),
    // a left-eye reader gets left-only frames again.
    until_idle(&camera).await;
    let later = next_left().await;
    assert_eq!(
        later.eyes.len(),
        1,
        "kept exposing the right eye after its readers left"
    );
}

/// A tiny rate's reciprocal overflowed `Duration` and panicked the handler (the connection
/// dropped with no answer); now it is a refusal naming the field, and the slowest accepted rate
/// still streams.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn absurd_stream_rates_are_refused_by_name_not_panicked_on() {
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    for rate in ["1e-30", "1e-19", "0.0009", "-1"] {
        let body = format!(
            r#"{{"camera": {{"cameraId": "bumblebee"}}, "roi": {{"x": 351, "y": 92, "width": 112, "height": 271}}, "maxRateHz": {rate}}}"#
        );
        let (status, answer) = test.http(Method::POST, "/v1/track", Some(&body)).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{rate}: {answer}");
        assert_eq!(answer["violations"][0]["field"], "max_rate_hz", "{answer}");
    }
    assert_eq!(
        crate::cameras::frames::min_interval(crate::cameras::frames::MIN_STREAM_RATE_HZ)
            .expect("the slowest rate is accepted"),
        std::time::Duration::from_secs(1000)
    );
    assert_eq!(
        crate::cameras::frames::min_interval(0.0).expect("0 is the camera's rate"),
        std::time::Duration::ZERO
    );
}

/// Each route reads only as much body as its purpose needs: a task document or a pose is
/// refused at the small limit before anything parses it (it used to be parsed whole, up to
/// 64 MiB, on an async worker), and an image route refuses JSON that would inflate into
/// millions of elements. Nothing is stored.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bodies_are_refused_at_their_route_limit_before_parsing() {
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let limit = crate::runtime::contract::SMALL_REQUEST_BYTES;
    let huge_document = format!("[{}0]", "0,".repeat(limit));
    for (method, path) in [
        (Method::PUT, "/v1/tasks/flood"),
        (Method::PUT, "/v1/cameras/bumblebee/pan-tilt"),
        (Method::POST, "/v1/cameras/bumblebee/trigger"),
    ] {
        let (status, body) = test.http(method, path, Some(&huge_document)).await;
        assert_eq!(status, StatusCode::BAD_REQUEST, "{path}: {body}");
        assert_eq!(body["violations"][0]["field"], "body", "{body}");
        let reason = body["violations"][0]["description"].to_string();
        assert!(
            reason.contains(&format!("limit of {limit} bytes")),
            "{reason}"
        );
    }
    let pairs = format!(r#"{{"pairs": [{}{{}}]}}"#, "{},".repeat(150_000));
    let (status, body) = test.http(Method::POST, "/v1/calibrate", Some(&pairs)).await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "{body}");
    assert!(body.to_string().contains("JSON values"), "{body}");
    let (status, _) = test.http(Method::GET, "/v1/tasks/flood", None).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "nothing was stored");
}

/// A store that cannot be written (SQLite's own "database or disk is full", made real with
/// `max_page_count`) used to turn Inspect into INTERNAL and end every monitor; the verdict is
/// what the line waits for, so it is answered, flagged as not kept and counted.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_store_keeps_verdicts_coming_and_counts_what_it_could_not_keep() {
    use rovis_proto::rovis::v1 as pb;
    let test = TestState::with_cameras(vec![CameraConfig::workcell("workcell")]).await;
    let state = &test.started.state;
    let request = pb::InspectRequest {
        task: "screw".into(),
        source: Some(pb::FrameSource {
            source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                camera_id: "workcell".into(),
                eye: 0,
            })),
        }),
        ..Default::default()
    };
    let kept = crate::inspection::inspect(state, &request)
        .await
        .expect("an inspection");
    assert!(kept.result_id > 0 && !kept.not_kept, "{kept:?}");

    let fill = |pages: Option<i64>| {
        state.store.with(move |connection| {
            let used: i64 = connection.query_row("PRAGMA page_count", [], |row| row.get(0))?;
            connection.pragma_update(None, "max_page_count", pages.unwrap_or(used))?;
            Ok(())
        })
    };
    fill(None).expect("the store is capped at its size");
    for _ in 0..3 {
        let answered = crate::inspection::inspect(state, &request)
            .await
            .expect("the verdict is answered although the store is full");
        assert!(answered.not_kept && answered.result_id == 0, "{answered:?}");
        assert!(!answered.steps.is_empty());
    }
    let metrics = state.metrics.render().expect("metrics");
    assert!(
        metrics.contains("rovis_history_write_failures_total 3"),
        "{metrics}"
    );

    fill(Some(1 << 30)).expect("room again");
    let again = crate::inspection::inspect(state, &request)
        .await
        .expect("an inspection");
    assert!(
        again.result_id > kept.result_id && !again.not_kept,
        "{again:?}"
    );
}

/// PutTask checks its templates and stores the task under the same lock DeleteTemplate takes,
/// so of a task using a template and that template's deletion, racing, exactly one wins: never
/// a stored task that refers to a deleted template.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn put_task_and_delete_template_racing_never_both_succeed() {
    use rovis_proto::rovis::v1 as pb;
    let test = TestState::with_cameras(vec![CameraConfig::workcell("workcell")]).await;
    let state = &test.started.state;
    let camera = pb::FrameSource {
        source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
            camera_id: "workcell".into(),
            eye: 0,
        })),
    };
    for round in 0..12 {
        let template = format!("raced_{round}");
        crate::inspection::create_template(
            state,
            &pb::CreateTemplateRequest {
                name: template.clone(),
                description: String::new(),
                source: Some(camera.clone()),
                rect: Some(pb::Rect {
                    x: 2894,
                    y: 1074,
                    width: 220,
                    height: 140,
                }),
            },
        )
        .await
        .expect("a template");
        let task = pb::PutTaskRequest {
            document: format!(
                "name = \"race_{round}\"\n[[steps]]\nname = \"base\"\nkind = \"locate\"\n\
                 template = \"{template}\"\nradius_px = 60\nmin_score = 0.6\n"
            ),
            format: pb::TaskFormat::Toml as i32,
        };
        // The deletion first: its check for tasks using the template runs while the put
        // checks the template and stores (the interleaving that stored a dangling task).
        let deletion = pb::DeleteTemplateRequest {
            name: template.clone(),
        };
        let (deleted, put) = tokio::join!(
            crate::inspection::delete_template(state, &deletion),
            crate::inspection::put_task(state, &task),
        );
        assert!(
            put.is_ok() != deleted.is_ok(),
            "round {round}: put {put:?}, delete {deleted:?}"
        );
        if put.is_ok() {
            assert!(
                crate::inspection::get_template(
                    state,
                    &pb::GetTemplateRequest {
                        name: template.clone(),
                    },
                )
                .is_ok()
            );
        }
    }
}

/// 200 pairs of small all-black 7000x7100 PNGs (under the message limit) used to be decoded
/// all at once before any was examined, about 60 GB. The headers are now checked against the
/// request's pixel budget first, and the refusal says where the budget ran out.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn calibration_uploads_are_held_to_a_pixel_budget_before_decoding() {
    use opencv::core::{CV_8UC1, Mat, Scalar};
    use rovis_proto::rovis::v1 as pb;
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let black = Mat::new_rows_cols_with_default(7100, 7000, CV_8UC1, Scalar::all(0.0))
        .expect("a black image");
    let png = rovis_vision::encoding::encode(&black, rovis_vision::encoding::ImageFormat::Png)
        .expect("a PNG");
    assert!(png.len() < 300_000, "{} bytes", png.len());
    let image = pb::Image {
        encoding: pb::ImageEncoding::Png as i32,
        data: png,
        ..Default::default()
    };
    let pair = pb::StereoImagePair {
        name: String::new(),
        left: Some(image.clone()),
        right: Some(image),
    };
    let request = pb::CalibrateRequest {
        pairs: vec![pair; 200],
        pattern: Some(pb::ChessboardPattern {
            columns: 9,
            rows: 6,
            square_m: 0.025,
        }),
        ..Default::default()
    };
    let refused = crate::cameras::calibration::calibrate(test.started.state.clone(), request)
        .await
        .expect_err("over the budget");
    let text = format!("{refused:?}");
    assert!(
        text.contains("pairs") && text.contains("pairs[10]"),
        "{text}"
    );
}

/// Without a token, a page on another site must not drive the cell: a cross-site form (CSRF,
/// text/plain), a foreign Origin, or a rebound DNS name (foreign Host) is refused, and the head
/// stays where it was.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn foreign_pages_cannot_drive_the_cell_through_the_browser() {
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let pose = r#"{"panDeg": 20, "tiltDeg": 0}"#;
    let attempt = |content_type: &'static str, host: &'static str, origin: Option<&'static str>| {
        let mut request = Request::builder()
            .method(Method::PUT)
            .uri("/v1/cameras/bumblebee/pan-tilt")
            .header("content-type", content_type)
            .header("host", host);
        if let Some(origin) = origin {
            request = request.header("origin", origin);
        }
        request.body(Body::from(pose)).expect("a request")
    };
    let (status, body) = test
        .send(attempt("text/plain", "127.0.0.1:8080", None))
        .await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "{body}");
    assert_eq!(body["violations"][0]["field"], "content-type", "{body}");
    for (host, origin) in [
        ("127.0.0.1:8080", Some("https://attacker.example")),
        ("attacker.example:8080", None),
        ("127.0.0.1:8080", Some("null")),
    ] {
        let (status, body) = test.send(attempt("application/json", host, origin)).await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{host} {origin:?}: {body}");
        assert_eq!(body["code"], "PERMISSION_DENIED", "{body}");
    }
    let (_, now) = test
        .http(Method::GET, "/v1/cameras/bumblebee/pan-tilt", None)
        .await;
    assert_eq!(now["pose"]["panDeg"], 0.0, "nothing moved: {now}");
    // The HMI on rovisd's own address works.
    let (status, body) = test
        .send(attempt(
            "application/json",
            "localhost:8080",
            Some("http://localhost:8080"),
        ))
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
}

/// GETs that start work (a monitor that stores and publishes, a live view holding a stream
/// slot) refuse what a page of another site can send without an Origin: an `<img>` and a
/// `no-cors` or `cors` fetch; rovisd's own page and a typed address still work, and no page may
/// frame the HMI.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cross_site_gets_start_nothing_and_the_hmi_cannot_be_framed() {
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let get = |path: &str, headers: &[(&'static str, &'static str)]| {
        let mut request = Request::builder()
            .method(Method::GET)
            .uri(path)
            .header("host", "127.0.0.1:8080");
        for (name, value) in headers {
            request = request.header(*name, *value);
        }
        request.body(Body::empty()).expect("a request")
    };
    let image = [
        ("sec-fetch-site", "cross-site"),
        ("sec-fetch-mode", "no-cors"),
        ("sec-fetch-dest", "image"),
    ];
    let fetch = [
        ("sec-fetch-site", "cross-site"),
        ("sec-fetch-mode", "cors"),
        ("sec-fetch-dest", "empty"),
        ("origin", "https://attacker.example"),
    ];
    let other_port = [
        ("sec-fetch-site", "same-site"),
        ("sec-fetch-mode", "no-cors"),
    ];
    for headers in [&image[..], &fetch[..], &other_port[..]] {
        let (status, body) = test
            .send(get("/v1/cameras/bumblebee/stream.mjpg?fps=1", headers))
            .await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{headers:?}: {body}");
        assert_eq!(body["code"], "PERMISSION_DENIED", "{body}");
    }
    let metrics = crate::http::router(test.started.state.clone())
        .oneshot(get("/metrics", &[]))
        .await
        .expect("metrics");
    let text = metrics
        .into_body()
        .collect()
        .await
        .expect("body")
        .to_bytes();
    let text = String::from_utf8_lossy(&text);
    assert!(
        text.lines()
            .any(|line| line.starts_with("rovis_streams_open ") && line.ends_with(" 0")),
        "a refused live view holds no stream slot"
    );
    for allowed in [
        &[
            ("sec-fetch-site", "same-origin"),
            ("sec-fetch-mode", "cors"),
        ][..],
        &[("sec-fetch-site", "none"), ("sec-fetch-mode", "navigate")][..],
    ] {
        let (status, body) = test.send(get("/v1/cameras", allowed)).await;
        assert_eq!(status, StatusCode::OK, "{allowed:?}: {body}");
    }
    let page = crate::http::router(test.started.state.clone())
        .oneshot(get("/", &[("sec-fetch-site", "none")]))
        .await
        .expect("the HMI");
    assert_eq!(page.status(), StatusCode::OK);
    assert_eq!(page.headers()["x-frame-options"], "DENY");
    assert_eq!(
        page.headers()["content-security-policy"],
        "frame-ancestors 'none'"
    );
}

/// gRPC requests are checked on the wire before prost builds them: 33 million empty `pairs`
/// (64 MiB, ~3.5 GB as structs) and a small request grown past its limit are refused with
/// their own codes, and garbage is the client's fault (INVALID_ARGUMENT), not INTERNAL.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_requests_cannot_inflate_and_garbage_is_invalid_argument() {
    use prost::Message as _;
    use rovis_proto::rovis::v1 as pb;
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    // 200 000 empty pairs: 400 KB on the wire, refused by count (the same holds for 33 M).
    let many = pb::CalibrateRequest {
        pairs: vec![pb::StereoImagePair::default(); 200_000],
        ..Default::default()
    };
    let (code, message) = test
        .grpc("/rovis.v1.CameraService/Calibrate", many.encode_to_vec())
        .await;
    assert_eq!(code, tonic::Code::InvalidArgument, "{message}");
    assert!(message.contains("100000 values"), "{message}");
    // A request without images grown to 1 MiB (a huge label).
    let big = pb::TriggerRequest {
        camera_id: "bumblebee".into(),
        label: "x".repeat(1 << 20),
    };
    let (code, message) = test
        .grpc("/rovis.v1.InspectionService/Trigger", big.encode_to_vec())
        .await;
    assert_eq!(code, tonic::Code::ResourceExhausted, "{message}");
    assert!(message.contains("carries no images"), "{message}");
    // Bytes that are no protobuf at all.
    let (code, message) = test
        .grpc(
            "/rovis.v1.CameraService/ListCameras",
            vec![0x0A, 0xFF, 0xFF],
        )
        .await;
    assert_eq!(code, tonic::Code::InvalidArgument, "{message}");
    // And a good request still answers.
    let (code, message) = test
        .grpc(
            "/rovis.v1.CameraService/ListCameras",
            pb::ListCamerasRequest {}.encode_to_vec(),
        )
        .await;
    assert_eq!(code, tonic::Code::Ok, "{message}");
}

/// A stream's producer holds a slot under server.max_streams for its whole life (the request's
/// permit is gone once the handler returns): one more stream is refused at once, and a slot
/// comes back when its client goes away.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn open_streams_are_capped_and_give_their_slot_back_when_the_client_goes() {
    use rovis_proto::rovis::v1 as pb;
    let mut config = Config {
        cameras: vec![CameraConfig::synthetic("bumblebee")],
        ..Config::default()
    };
    config.server.max_streams = 2;
    let test = TestState::with_config(config).await;
    let state = &test.started.state;
    let request = || pb::StreamFramesRequest {
        camera_id: "bumblebee".into(),
        ..Default::default()
    };
    let open = |state| crate::cameras::frames::stream_frames(state, request());
    let mut first = open(state.clone()).expect("a first stream");
    let _second = open(state.clone()).expect("a second stream");
    assert!(first.recv().await.expect("a frame").is_ok());
    let refused = open(state.clone()).expect_err("over the limit");
    assert_eq!(
        refused.code(),
        crate::error::ErrorCode::ResourceExhausted,
        "{refused}"
    );
    assert_eq!(state.metrics.streams_open.get(), 2);
    // Over HTTP the event-stream twin of tracking is refused the same way, before streaming.
    let (status, body) = test
        .http(
            Method::POST,
            "/v1/track",
            Some(r#"{"camera": {"cameraId": "bumblebee"}, "roi": {"x": 351, "y": 92, "width": 112, "height": 271}}"#),
        )
        .await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{body}");
    assert!(body.to_string().contains("max_streams"), "{body}");
    drop(first);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while state.metrics.streams_open.get() > 1 {
        assert!(
            std::time::Instant::now() < deadline,
            "the slot never came back"
        );
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    open(state.clone()).expect("a stream in the freed slot");
}

/// A centring run holds the head: a SetPanTilt or a second run meanwhile is refused, naming
/// the holder, and the head is free again once the run's client goes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_centring_run_holds_the_head_until_it_ends() {
    use rovis_proto::rovis::v1 as pb;
    let test = TestState::with_cameras(vec![CameraConfig::synthetic("bumblebee")]).await;
    let state = &test.started.state;
    let request = pb::CenterContainerRequest {
        camera_id: "bumblebee".into(),
        container: "fridge".into(),
        ..Default::default()
    };
    let run =
        crate::containers::centering::center_container(state.clone(), &request).expect("a run");
    let second =
        crate::containers::centering::center_container(state.clone(), &request).expect_err("busy");
    assert!(
        second
            .to_string()
            .contains("held by a CenterContainer of 'fridge'"),
        "{second}"
    );
    let pose = Some(r#"{"panDeg": 5, "tiltDeg": 0}"#);
    let (status, body) = test
        .http(Method::PUT, "/v1/cameras/bumblebee/pan-tilt", pose)
        .await;
    assert_eq!(status, StatusCode::CONFLICT, "{body}");
    assert_eq!(body["code"], "FAILED_PRECONDITION", "{body}");
    drop(run);
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let (status, body) = test
            .http(Method::PUT, "/v1/cameras/bumblebee/pan-tilt", pose)
            .await;
        if status == StatusCode::OK {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the head stayed held: {body}"
        );
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

/// A version runs only with the template content it was stored against: a template replaced
/// under its name behind rovisd's back (a hand edit of the database, an older tool) stops the
/// versions that name it, with the task, version and template named, and no other task.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_version_runs_only_with_the_template_content_it_was_stored_against() {
    use rovis_proto::rovis::v1 as pb;
    let data = tempfile::tempdir().unwrap();
    let config = || {
        let mut config = Config {
            cameras: vec![CameraConfig::workcell("workcell")],
            ..Config::default()
        };
        config.storage.data_dir = data.path().to_path_buf();
        config
    };
    let inspect = |task: &str| pb::InspectRequest {
        task: task.into(),
        source: Some(pb::FrameSource {
            source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                camera_id: "workcell".into(),
                eye: 0,
            })),
        }),
        ..Default::default()
    };
    let screw = pb::GetTaskRequest {
        name: "screw".into(),
        version: 0,
        ..Default::default()
    };
    {
        let started = start(config(), None).await.unwrap();
        let state = &started.state;
        let shown = crate::inspection::get_task(state, &screw).await.unwrap();
        let pinned = &shown.task.unwrap().template_sha256;
        let template = crate::inspection::get_template(
            state,
            &pb::GetTemplateRequest {
                name: "screw_base".into(),
            },
        )
        .unwrap();
        assert_eq!(
            pinned.get("screw_base"),
            Some(&template.template.unwrap().sha256)
        );
        crate::inspection::inspect(state, &inspect("screw"))
            .await
            .expect("runs with the templates it was stored against");
        let _ = started.stop.send(true);
        state.cameras.shutdown();
    }
    crate::store::Store::open(data.path())
        .unwrap()
        .with(|connection| {
            connection.execute(
                "UPDATE inspection_template SET sha256 = 'beef' WHERE name = 'screw_base'",
                [],
            )?;
            Ok(())
        })
        .unwrap();
    let started = start(config(), None).await.unwrap();
    let state = &started.state;
    let refused = crate::inspection::inspect(state, &inspect("screw"))
        .await
        .unwrap_err();
    assert_eq!(
        refused.code(),
        crate::error::ErrorCode::FailedPrecondition,
        "{refused}"
    );
    let message = refused.to_string();
    assert!(
        message.contains("'screw' version 1")
            && message.contains("'screw_base'")
            && message.contains("beef"),
        "{message}"
    );
    // The housing task names only the ring: it runs as before.
    crate::inspection::inspect(state, &inspect("housing"))
        .await
        .expect("a task that does not name the template runs");
    let _ = started.stop.send(true);
    state.cameras.shutdown();
}
