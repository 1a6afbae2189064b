//! The end-to-end test sandbox: starts rovisd's `serve` on listeners bound to 127.0.0.1:0,
//! waits on readiness (never on time), and hands out clients for gRPC and HTTP.
//!
//! The runtime rule: the server runs on the test's own tokio runtime, so a test never blocks
//! it. The CLI is awaited as a child process (`TestServer::rovis`, `rovis_json`,
//! `rovis_status` use tokio::process), waits use [`wait_until`] rather than sleeps, and a test
//! that does any blocking work beside the server (a std::process child, a thread join) runs on
//! `#[tokio::test(flavor = "multi_thread", worker_threads = 2)]`.

// A test harness: failing loudly at the broken step is its job.
#![allow(clippy::expect_used, clippy::unwrap_used)]

use std::future::Future;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use rovis_client::{ClientOptions, RovisClient};
use rovis_service::cameras::DriverFactory;
use rovis_service::config::{CameraConfig, Config, StorageConfig};
use rovis_service::{Listeners, serve_with_drivers};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

pub mod broker;
pub mod gige;
pub use broker::MOSQUITTO;

/// Upper bound for anything the tests wait for; reached only when something is broken.
pub const PATIENCE: Duration = Duration::from_secs(60);

/// A running rovisd.
#[derive(Debug)]
pub struct TestServer {
    pub grpc_url: String,
    pub http_url: String,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<anyhow::Result<()>>>,
    /// The database directory when the test did not choose one; removed with the server.
    _data: Option<tempfile::TempDir>,
}

/// A synthetic camera config for tests: the real Bumblebee-like camera at 20 frames per second.
pub fn synthetic_camera(id: &str) -> CameraConfig {
    CameraConfig {
        frame_rate_hz: Some(20.0),
        ..CameraConfig::synthetic(id)
    }
}

/// A factory that makes a fresh test driver with `make` each time the camera (re)starts it.
pub fn factory_of<D>(mut make: impl FnMut() -> D + Send + 'static) -> DriverFactory
where
    D: rovis_service::cameras::CameraDriver + 'static,
{
    Box::new(move || Ok(Box::new(make()) as Box<dyn rovis_service::cameras::CameraDriver>))
}

/// What a fault-injecting test driver says of itself: a small mono camera with no head and no
/// calibration (the fault is in its behaviour, not its description).
pub fn fault_camera(
    driver: &'static str,
    description: &str,
) -> rovis_service::cameras::CameraDescription {
    rovis_service::cameras::CameraDescription {
        driver,
        description: description.into(),
        width: 32,
        height: 24,
        eyes: 1,
        pan_tilt: None,
        calibration: None,
    }
}

/// The frame such a driver delivers on its `count`th capture: uniform grey `count % 255`, so
/// a test can tell frames apart.
pub fn fault_frame(count: u32) -> Result<rovis_service::cameras::Capture, String> {
    use opencv::core::{CV_8UC3, Mat, Scalar};
    let image =
        Mat::new_rows_cols_with_default(24, 32, CV_8UC3, Scalar::all(f64::from(count % 255)))
            .map_err(|error| error.to_string())?;
    Ok(rovis_service::cameras::Capture {
        eyes: vec![image],
        metadata: rovis_service::cameras::CaptureMetadata::default(),
        captured_at: None,
    })
}

/// Config with the given cameras and ephemeral ports.
pub fn config_with(cameras: Vec<CameraConfig>) -> Config {
    let mut config = Config {
        cameras,
        ..Config::default()
    };
    config.server.grpc_addr = "127.0.0.1:0".parse().expect("literal address");
    config.server.http_addr = "127.0.0.1:0".parse().expect("literal address");
    config.log.filter = "warn".into();
    config
}

impl TestServer {
    pub async fn start(config: Config) -> Self {
        Self::start_with_drivers(config, None).await
    }

    /// Starts the server with caller-made drivers (for injected faults).
    /// A config that keeps the default data directory gets a fresh temporary one, so tests never
    /// share a database or write into the working directory.
    pub async fn start_with_drivers(
        mut config: Config,
        drivers: Option<Vec<(CameraConfig, DriverFactory)>>,
    ) -> Self {
        let data = (config.storage.data_dir == StorageConfig::default().data_dir).then(|| {
            let directory = tempfile::tempdir().expect("temporary data directory");
            config.storage.data_dir = directory.path().to_owned();
            directory
        });
        let _ = rovis_service::runtime::telemetry::init(&config.log);
        let listeners = Listeners::bind(&config)
            .await
            .expect("bind ephemeral ports");
        let (grpc, http) = listeners.addresses().expect("bound addresses");
        let scheme = if config.tls.cert_path.is_some() {
            "https"
        } else {
            "http"
        };
        let (stop, stopped) = oneshot::channel::<()>();
        let shutdown = async move {
            let _ = stopped.await;
        };
        let task = tokio::spawn(serve_with_drivers(config, listeners, shutdown, drivers));
        Self {
            grpc_url: format!("{scheme}://{grpc}"),
            http_url: format!("{scheme}://{http}"),
            stop: Some(stop),
            task: Some(task),
            _data: data,
        }
    }

    pub async fn client(&self) -> RovisClient {
        self.client_with(ClientOptions::new(&self.grpc_url)).await
    }

    pub async fn client_with(&self, options: ClientOptions) -> RovisClient {
        RovisClient::connect(options)
            .await
            .expect("connect to the test server")
    }

    /// A plain channel, for stubs the typed client does not wrap (reflection, raw limits).
    pub async fn channel(&self) -> tonic::transport::Channel {
        tonic::transport::Endpoint::from_shared(self.grpc_url.clone())
            .expect("test server URL")
            .connect()
            .await
            .expect("connect to the test server")
    }

    /// GET `path` over HTTP and the body as text.
    pub async fn get_text(&self, path: &str) -> String {
        reqwest::get(self.http(path))
            .await
            .expect("HTTP GET")
            .text()
            .await
            .expect("HTTP body")
    }

    /// GET `path` over HTTP and the body as JSON.
    pub async fn get_json(&self, path: &str) -> serde_json::Value {
        reqwest::get(self.http(path))
            .await
            .expect("HTTP GET")
            .json()
            .await
            .expect("JSON body")
    }

    /// POST `body` as JSON to `path` and the answer as JSON; fails the test (with the answer)
    /// unless it succeeded.
    pub async fn post_json(&self, path: &str, body: &serde_json::Value) -> serde_json::Value {
        let response = reqwest::Client::new()
            .post(self.http(path))
            .json(body)
            .send()
            .await
            .expect("HTTP POST");
        let status = response.status();
        let answer: serde_json::Value = response.json().await.expect("JSON body");
        assert!(status.is_success(), "POST {path}: {status} {answer}");
        answer
    }

    /// Runs the `rovis` CLI against this server and returns what it printed; fails the test
    /// (with its stderr) unless it succeeded.
    pub async fn rovis<S: AsRef<std::ffi::OsStr>>(&self, arguments: &[S]) -> String {
        let (status, stdout, stderr) = self.rovis_status(arguments).await;
        assert_eq!(status, 0, "rovis failed: {stderr}");
        stdout
    }

    /// Runs the `rovis` CLI against this server: its exit status, stdout and stderr. The
    /// process is awaited (tokio::process), so the async test's worker stays free for the
    /// in-process server while the CLI talks to it.
    pub async fn rovis_status<S: AsRef<std::ffi::OsStr>>(
        &self,
        arguments: &[S],
    ) -> (i32, String, String) {
        let output = tokio::process::Command::new(binary("rovis"))
            .arg("--server")
            .arg(&self.grpc_url)
            .args(arguments)
            .output()
            .await
            .expect("run rovis");
        (
            output.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&output.stdout).into_owned(),
            String::from_utf8_lossy(&output.stderr).into_owned(),
        )
    }

    /// `rovis --json ARGUMENTS`, parsed.
    pub async fn rovis_json<S: AsRef<std::ffi::OsStr>>(
        &self,
        arguments: &[S],
    ) -> serde_json::Value {
        let mut all: Vec<std::ffi::OsString> = vec!["--json".into()];
        all.extend(
            arguments
                .iter()
                .map(|argument| argument.as_ref().to_owned()),
        );
        serde_json::from_str(&self.rovis(&all).await).expect("JSON output")
    }

    pub fn http(&self, path: &str) -> String {
        format!("{}{path}", self.http_url)
    }

    /// Waits until /readyz answers 200 (every camera delivered a frame).
    pub async fn wait_ready(&self) {
        let http = reqwest::Client::new();
        wait_until("readiness", || async {
            http.get(self.http("/readyz"))
                .send()
                .await
                .is_ok_and(|response| response.status() == 200)
        })
        .await;
    }

    /// Shuts down gracefully and checks that serve returned without error.
    pub async fn stop(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(task) = self.task.take() {
            let result = tokio::time::timeout(PATIENCE, task)
                .await
                .expect("server stops in time")
                .expect("server task");
            result.expect("serve returns Ok after shutdown");
        }
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

/// The value of one series (its name with labels, as `/metrics` prints it) in a Prometheus
/// exposition; `None` when the series is not there (a labelled counter before its first count).
pub fn metric(exposition: &str, series: &str) -> Option<f64> {
    exposition
        .lines()
        .find_map(|line| line.strip_prefix(series)?.strip_prefix(' '))
        .and_then(|value| value.trim().parse().ok())
}

/// How many results of `task` its history keeps.
pub async fn kept_results(client: &rovis_client::RovisClient, task: &str) -> u32 {
    client
        .list_inspection_results(rovis_proto::rovis::v1::ListInspectionResultsRequest {
            task: task.into(),
            limit: 100,
            ..Default::default()
        })
        .await
        .expect("the task's history")
        .kept
}

/// The production verdicts of `task` counted in a `/metrics` exposition, pass and fail.
pub fn verdicts_counted(exposition: &str, task: &str) -> f64 {
    ["pass", "fail"]
        .iter()
        .filter_map(|verdict| {
            metric(
                exposition,
                &format!("rovis_inspections_total{{task=\"{task}\",verdict=\"{verdict}\"}}"),
            )
        })
        .sum()
}

/// Polls `condition` until it holds, failing the test after [`PATIENCE`].
pub async fn wait_until<F, Fut>(what: &str, mut condition: F)
where
    F: FnMut() -> Fut,
    Fut: Future<Output = bool>,
{
    let started = Instant::now();
    while !condition().await {
        assert!(started.elapsed() < PATIENCE, "gave up waiting for {what}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The next item of a stream, failing the test (naming `what`) when none comes within the
/// patience a real server is given: a stream that goes quiet is a failure, not a hang.
pub async fn next_of<S>(stream: &mut S, what: &str) -> S::Item
where
    S: futures::Stream + Unpin,
{
    tokio::time::timeout(PATIENCE, futures::StreamExt::next(stream))
        .await
        .unwrap_or_else(|_| panic!("gave up waiting for {what}"))
        .unwrap_or_else(|| panic!("the stream ended before {what}"))
}

/// Decodes PNG or JPEG bytes with OpenCV.
pub fn decode(bytes: &[u8]) -> opencv::core::Mat {
    opencv::imgcodecs::imdecode(
        &opencv::core::Vector::<u8>::from_slice(bytes),
        opencv::imgcodecs::IMREAD_COLOR,
    )
    .expect("decodable image")
}

/// Mean of all channels of an image.
pub fn mean_brightness(image: &opencv::core::Mat) -> f64 {
    let mean = opencv::core::mean(image, &opencv::core::no_array()).expect("mean");
    (mean[0] + mean[1] + mean[2]) / 3.0
}

/// OpenCV's sample images copied into the repository (tests/data/opencv-samples, see its README).
pub fn sample_data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/opencv-samples")
}

/// A path of one of the workspace's built binaries (`rovisd`, `rovis`, `rovis-load`).
///
/// `./dev.sh test` builds them with `cargo build --workspace --all-targets` before the tests,
/// so they share the tests' dependency features and nothing is compiled twice. Run on their
/// own (`cargo test -p rovis-e2e`), the tests build them the same way first when they are
/// missing or older than any source they are built from, so a test never runs a stale binary.
pub fn binary(name: &str) -> PathBuf {
    static BUILT: std::sync::Once = std::sync::Once::new();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let target = std::env::var("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join("target"));
    let path = target.join("debug").join(name);
    BUILT.call_once(|| {
        let binaries = ["rovisd", "rovis", "rovis-load"].map(|name| target.join("debug").join(name));
        let oldest_binary = binaries.iter().map(|path| modified(path)).min().flatten();
        let newest_source = ["proto", "vision", "sim", "service", "clients/rust", "load"]
            .iter()
            .filter_map(|folder| newest_modification(&root.join(folder)))
            .max();
        let fresh = matches!((oldest_binary, newest_source), (Some(built), Some(source)) if built >= source);
        if fresh {
            return;
        }
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = std::process::Command::new(cargo)
            .current_dir(&root)
            .args(["build", "--quiet", "--workspace", "--all-targets"])
            .status()
            .expect("run cargo build for the binaries");
        assert!(status.success(), "building rovisd, rovis and rovis-load failed");
    });
    path
}

fn modified(path: &std::path::Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(path)
        .and_then(|meta| meta.modified())
        .ok()
}

/// The newest modification time of a file below `folder` (skipping `target`).
fn newest_modification(folder: &std::path::Path) -> Option<std::time::SystemTime> {
    let mut newest = modified(folder);
    for entry in std::fs::read_dir(folder).ok()?.filter_map(Result::ok) {
        let path = entry.path();
        let time = if path.is_dir() {
            if path.file_name().is_some_and(|name| name == "target") {
                continue;
            }
            newest_modification(&path)
        } else {
            modified(&path)
        };
        newest = newest.max(time);
    }
    newest
}

/// The status code, first field violation (if any) and message of a failed call; panics on
/// any other kind of error.
pub fn refusal(error: rovis_client::ClientError) -> (tonic::Code, Option<String>, String) {
    match error {
        rovis_client::ClientError::Status {
            code,
            violations,
            message,
        } => (
            code,
            violations.first().map(|violation| violation.field.clone()),
            message,
        ),
        other => panic!("expected a status from the server, got: {other}"),
    }
}

/// A camera source for vision requests.
pub fn camera_source(camera_id: &str) -> rovis_proto::rovis::v1::FrameSource {
    use rovis_proto::rovis::v1 as pb;
    pb::FrameSource {
        source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
            camera_id: camera_id.into(),
            eye: pb::Eye::Left as i32,
        })),
    }
}

/// The smallest rectangle holding every object of the synthetic scene, with a margin.
pub fn scene_roi(
    truth: &rovis_proto::rovis::v1::GetGroundTruthResponse,
    margin: u32,
) -> rovis_proto::rovis::v1::Rect {
    let boxes: Vec<_> = truth
        .objects
        .iter()
        .filter_map(|object| object.left_bbox)
        .collect();
    let left = boxes
        .iter()
        .map(|bbox| bbox.x)
        .min()
        .expect("objects in view");
    let top = boxes
        .iter()
        .map(|bbox| bbox.y)
        .min()
        .expect("objects in view");
    let right = boxes
        .iter()
        .map(|bbox| bbox.x + bbox.width)
        .max()
        .expect("objects in view");
    let bottom = boxes
        .iter()
        .map(|bbox| bbox.y + bbox.height)
        .max()
        .expect("objects in view");
    rovis_proto::rovis::v1::Rect {
        x: left.saturating_sub(margin),
        y: top.saturating_sub(margin),
        width: right - left + 2 * margin,
        height: bottom - top + 2 * margin,
    }
}

/// A mono camera `recorded` replaying two real photos (no calibration, no head) from `folder`.
pub fn mono_camera(folder: &std::path::Path) -> CameraConfig {
    for name in ["a.jpg", "b.jpg"] {
        std::fs::copy(sample_data().join("left01.jpg"), folder.join(name))
            .expect("copy a sample photo");
    }
    CameraConfig {
        files: Some(rovis_service::config::FilesCameraConfig {
            path: folder.to_owned(),
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("recorded")
    }
}

/// Saves the camera's newest stereo pair as `left-1.png` and `right-1.png` in `folder` (names a
/// files camera pairs) and returns their paths.
pub async fn save_pair(
    client: &RovisClient,
    camera_id: &str,
    folder: &std::path::Path,
) -> (PathBuf, PathBuf) {
    use rovis_proto::rovis::v1 as pb;
    let frame = client
        .get_frame(pb::GetFrameRequest {
            camera_id: camera_id.into(),
            ..Default::default()
        })
        .await
        .expect("a stereo frame");
    let (left, right) = (folder.join("left-1.png"), folder.join("right-1.png"));
    for image in &frame.images {
        let path = if image.eye == pb::Eye::Right as i32 {
            &right
        } else {
            &left
        };
        std::fs::write(path, &image.image.as_ref().expect("image").data).expect("write a frame");
    }
    (left, right)
}

/// The synthetic scene's object called `name`.
pub fn object_named<'a>(
    truth: &'a rovis_proto::rovis::v1::GetGroundTruthResponse,
    name: &str,
) -> &'a rovis_proto::rovis::v1::GroundTruthObject {
    truth
        .objects
        .iter()
        .find(|object| object.name == name)
        .unwrap_or_else(|| panic!("no object {name} in the scene"))
}

/// "U,V" of a click well inside a box: centred, two thirds down (a bottle's body).
pub fn click_inside(bbox: &rovis_proto::rovis::v1::Rect) -> String {
    format!(
        "{},{}",
        bbox.x + bbox.width / 2,
        bbox.y + bbox.height * 2 / 3
    )
}

/// The real rovisd binary, started with `arguments` (which should ask for port 0), once it
/// listens: the process (stdout consumed up to its listening line; stderr as given: piped only
/// when the test reads it, since an unread pipe fills and blocks the logger) and the gRPC and
/// HTTP URLs that line gives.
pub fn spawn_rovisd<S: AsRef<std::ffi::OsStr>>(
    arguments: &[S],
    stderr: std::process::Stdio,
) -> (std::process::Child, String, String) {
    spawn_rovisd_with_env(arguments, &[], stderr)
}

/// [`spawn_rovisd`] with `environment` (`ROVIS_SECTION__KEY` settings) added to its own.
pub fn spawn_rovisd_with_env<S: AsRef<std::ffi::OsStr>>(
    arguments: &[S],
    environment: &[(&str, &str)],
    stderr: std::process::Stdio,
) -> (std::process::Child, String, String) {
    let mut command = std::process::Command::new(binary("rovisd"));
    command.args(arguments).envs(environment.iter().copied());
    spawn_listening(command, stderr)
}

/// Starts `command` (rovisd, or a wrapper that runs it, such as `prlimit`) and waits for
/// rovisd's listening line, as [`spawn_rovisd`] does.
pub fn spawn_listening(
    mut command: std::process::Command,
    stderr: std::process::Stdio,
) -> (std::process::Child, String, String) {
    use std::io::BufRead;
    let mut server = command
        .stdout(std::process::Stdio::piped())
        .stderr(stderr)
        .spawn()
        .expect("start rovisd");
    let mut line = String::new();
    std::io::BufReader::new(server.stdout.take().expect("piped stdout"))
        .read_line(&mut line)
        .expect("rovisd's listening line");
    let field = |name: &str| {
        line.split_whitespace()
            .find_map(|part| part.strip_prefix(name))
            .unwrap_or_else(|| panic!("no {name} in {line:?}"))
            .to_owned()
    };
    let (grpc, http) = (field("grpc="), field("http="));
    (server, grpc, http)
}

/// A CreateContainer request for a marker from `source`, 0.3 x 0.2 m, with a 0.3 x 0.2 x 0.4 m
/// box behind it.
pub fn container_request(
    name: &str,
    source: rovis_proto::rovis::v1::FrameSource,
) -> rovis_proto::rovis::v1::CreateContainerRequest {
    use rovis_proto::rovis::v1 as pb;
    pb::CreateContainerRequest {
        name: name.into(),
        source: Some(source),
        marker_width_m: 0.3,
        marker_height_m: 0.2,
        r#box: Some(pb::ContainerBox {
            center_m: Some(pb::Point3 {
                x: 0.0,
                y: 0.0,
                z: -0.2,
            }),
            rotation: None,
            size_m: Some(pb::Point3 {
                x: 0.3,
                y: 0.2,
                z: 0.4,
            }),
        }),
        ..Default::default()
    }
}

/// A 64x64 raw BGR upload of noise that differs with `seed` (it compresses badly, so each
/// stored copy takes its room).
pub fn noise_upload(seed: u32) -> rovis_proto::rovis::v1::FrameSource {
    use rovis_proto::rovis::v1 as pb;
    let pixels = (0..64 * 64 * 3u32)
        .map(|index| {
            index
                .wrapping_mul(2_654_435_761)
                .wrapping_add(seed.wrapping_mul(97)) as u8
        })
        .collect();
    image_source(pb::Image {
        encoding: pb::ImageEncoding::RawBgr8 as i32,
        width: 64,
        height: 64,
        data: pixels,
    })
}

/// An uploaded image as a vision request's source.
pub fn image_source(image: rovis_proto::rovis::v1::Image) -> rovis_proto::rovis::v1::FrameSource {
    use rovis_proto::rovis::v1 as pb;
    pb::FrameSource {
        source: Some(pb::frame_source::Source::Image(image)),
    }
}

/// The fridge's region in the synthetic camera's left view: both bottles and the tray handle.
pub const FRIDGE_ROI: rovis_proto::rovis::v1::Rect = rovis_proto::rovis::v1::Rect {
    x: 345,
    y: 86,
    width: 309,
    height: 539,
};

/// OpenCV's 13 usable stereo chessboard pairs (`left01.jpg`, `right01.jpg`, … without the
/// 10th), copied into `folder` for a recorded camera to replay.
pub fn copy_chessboard_pairs(folder: &std::path::Path) {
    for index in (1..=14).filter(|index| *index != 10) {
        for eye in ["left", "right"] {
            let name = format!("{eye}{index:02}.jpg");
            std::fs::copy(sample_data().join(&name), folder.join(&name))
                .expect("copy a chessboard sample");
        }
    }
}

/// A task document named `name` of one blob count over the top-left 64x64 pixels that any
/// image of at least that size passes.
pub fn blob_task(name: &str, description: &str) -> String {
    format!(
        "name = \"{name}\"\ndescription = \"{description}\"\n[[steps]]\nname = \"blobs\"\nkind = \"blob_count\"\nregion = [0, 0, 64, 64]\nmin_area_px = 10\nmin_count = 0\nmax_count = 100000\n"
    )
}

/// Named bearer tokens for `[auth]`, each `{name}-secret` in a file of its own in `folder`.
pub fn named_tokens(
    folder: &std::path::Path,
    holders: &[(&str, rovis_service::config::Role)],
) -> Vec<rovis_service::config::TokenConfig> {
    holders
        .iter()
        .map(|(name, role)| {
            let token_file = folder.join(format!("{name}.token"));
            std::fs::write(&token_file, format!("{name}-secret\n")).expect("a token file");
            rovis_service::config::TokenConfig {
                name: (*name).into(),
                role: *role,
                token_file,
            }
        })
        .collect()
}

/// A light 128x128 plate with `squares` dark 12x12 squares on it, raw BGR. `variant` 0 is the
/// plain plate; any other moves each square by up to 3 px, shades it and the plate, and adds
/// noise, all drawn from the variant: parts of one kind as a line sees them.
pub fn plate(squares: u32, variant: u64) -> rovis_proto::rovis::v1::Image {
    let (width, height) = (128u32, 128u32);
    // SplitMix64: a different, repeatable stream per variant.
    let mut state = variant;
    let mut next = move |below: u32| -> u32 {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) % u64::from(below.max(1))) as u32
    };
    let varied = variant != 0;
    let light = if varied { 200 + next(40) as u8 } else { 220 };
    let mut pixels = vec![light; (width * height * 3) as usize];
    if varied {
        for value in &mut pixels {
            *value = value.saturating_sub(next(12) as u8);
        }
    }
    for square in 0..squares {
        let (dx, dy) = if varied { (next(7), next(7)) } else { (3, 3) };
        let (left, top) = (5 + dx + (square % 4) * 28, 5 + dy + (square / 4) * 28);
        let dark = if varied { 20 + next(30) as u8 } else { 30 };
        for y in top..top + 12 {
            for x in left..left + 12 {
                let at = ((y * width + x) * 3) as usize;
                pixels[at..at + 3].copy_from_slice(&[dark, dark, dark]);
            }
        }
    }
    rovis_proto::rovis::v1::Image {
        encoding: rovis_proto::rovis::v1::ImageEncoding::RawBgr8 as i32,
        width,
        height,
        data: pixels,
    }
}
