//! Resource ceilings: the real rovisd, in its default configuration (the synthetic stereo
//! camera and the 14 MP workcell camera, no token), runs under a 3 GiB address-space limit
//! (`prlimit --as`) and takes the hardening issue's attacks one after the other. Each would
//! once have allocated gigabytes (and, under this limit, aborted the process). After each, the
//! server still answers health and the same SegmentAndRecognize as before the attacks, and its
//! resident memory is back under [`RSS_BOUND_KB`].

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use rovis_client::{ClientOptions, RovisClient};
use rovis_e2e::{FRIDGE_ROI, binary, camera_source, image_source, refusal, spawn_listening};
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::{ImageFormat, encode};
use tonic::Code;

/// The address space rovisd may map: its debug build maps about 1.2 GB under ordinary load
/// (libraries, thread stacks, malloc arenas), so 3 GiB leaves room for work but not for one
/// of the attacks' multi-gigabyte buffers.
const ADDRESS_SPACE_BYTES: u64 = 3 << 30;
/// Resident memory after each attack: idle is ~230 MB, after a 14 MP container search ~410 MB.
const RSS_BOUND_KB: u64 = 1 << 20;

/// rovisd under the address-space limit, with a data folder of its own.
struct Limited {
    server: Child,
    grpc: String,
    http: String,
    client: RovisClient,
    /// The classes SegmentAndRecognize found before any attack.
    baseline: Vec<String>,
    _data: tempfile::TempDir,
}

impl Limited {
    async fn start() -> Self {
        Self::start_with(&[]).await
    }

    /// Started with these `ROVIS_...` settings in its environment.
    async fn start_with(settings: &[(&str, &str)]) -> Self {
        let data = tempfile::tempdir().unwrap();
        let mut command = Command::new("prlimit");
        command
            .arg(format!("--as={ADDRESS_SPACE_BYTES}"))
            .arg("--")
            .arg(binary("rovisd"))
            .arg("--data-dir")
            .arg(data.path())
            .args(["--grpc-addr", "127.0.0.1:0", "--http-addr", "127.0.0.1:0"])
            .envs(settings.iter().copied());
        let (server, grpc, http) = spawn_listening(command, Stdio::null());
        let client = RovisClient::connect(ClientOptions::new(&grpc))
            .await
            .unwrap();
        let mut limited = Self {
            server,
            grpc,
            http,
            client,
            baseline: Vec::new(),
            _data: data,
        };
        limited.baseline = limited.segment().await;
        assert!(
            limited.baseline.iter().any(|class| class == "bottle"),
            "the fridge's bottles before any attack: {:?}",
            limited.baseline
        );
        limited
    }

    /// The classes SegmentAndRecognize finds in the fridge, sorted.
    async fn segment(&self) -> Vec<String> {
        let answer = self
            .client
            .segment_and_recognize(pb::SegmentAndRecognizeRequest {
                source: Some(camera_source("bumblebee")),
                roi: Some(FRIDGE_ROI),
                ..Default::default()
            })
            .await
            .unwrap();
        let mut classes: Vec<String> = answer
            .objects
            .into_iter()
            .map(|object| object.class_name)
            .collect();
        classes.sort();
        classes
    }

    fn resident_kb(&self, field: &str) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.server.id()))
            .expect("rovisd is still running");
        status
            .lines()
            .find_map(|line| line.strip_prefix(field))
            .and_then(|rest| rest.trim().trim_end_matches(" kB").trim().parse().ok())
            .unwrap_or_else(|| panic!("no {field} in {status}"))
    }

    /// After `attack`: alive, healthy, the same answer as before, and memory given back.
    async fn still_fine(&mut self, attack: &str) {
        if let Some(status) = self.server.try_wait().unwrap() {
            panic!("rovisd died after {attack}: {status}");
        }
        assert_eq!(
            self.client.health().await.unwrap(),
            tonic_health::pb::health_check_response::ServingStatus::Serving,
            "after {attack}"
        );
        assert_eq!(self.segment().await, self.baseline, "after {attack}");
        let rss = self.resident_kb("VmRSS:");
        assert!(
            rss < RSS_BOUND_KB,
            "after {attack} rovisd holds {rss} kB (bound {RSS_BOUND_KB} kB)"
        );
        eprintln!(
            "after {attack}: VmRSS {rss} kB, peak {} kB",
            self.resident_kb("VmHWM:")
        );
    }

    /// SegmentAndRecognize's refusal of an upload of `data`.
    async fn refused_upload(
        &self,
        encoding: pb::ImageEncoding,
        data: Vec<u8>,
    ) -> rovis_client::ClientError {
        self.client
            .segment_and_recognize(pb::SegmentAndRecognizeRequest {
                source: Some(image_source(pb::Image {
                    encoding: encoding as i32,
                    data,
                    ..Default::default()
                })),
                roi: Some(pb::Rect {
                    x: 0,
                    y: 0,
                    width: 16,
                    height: 16,
                }),
                ..Default::default()
            })
            .await
            .unwrap_err()
    }

    fn http(&self, path: &str) -> String {
        format!("{}{path}", self.http)
    }

    async fn get_text(&self, path: &str) -> String {
        reqwest::get(self.http(path))
            .await
            .unwrap()
            .text()
            .await
            .unwrap()
    }
}

impl Drop for Limited {
    fn drop(&mut self) {
        let _ = self.server.kill();
        let _ = self.server.wait();
    }
}

/// A small real image in `format`.
fn small(format: ImageFormat) -> Vec<u8> {
    let image = opencv::core::Mat::new_rows_cols_with_default(
        48,
        64,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(90.0),
    )
    .unwrap();
    encode(&image, format).unwrap()
}

/// A PNG whose header says 30000x30000 (2.7 GB as BGR, under OpenCV's own default ceiling of
/// 2^30 pixels) in front of a tiny picture.
fn png_bomb() -> Vec<u8> {
    let mut png = small(ImageFormat::Png);
    png[16..20].copy_from_slice(&30_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&30_000u32.to_be_bytes());
    png
}

/// The reported JPEG bypass at size: a lengthless TEM marker and a comment, 64 KiB ahead a
/// fake 16x16 frame header for a walk that reads a length after every marker, and the real
/// frame header saying 30000x30000.
fn jpeg_bomb() -> Vec<u8> {
    let mut real = small(ImageFormat::Jpeg { quality: 90 });
    let sof = real
        .windows(2)
        .position(|pair| pair == [0xFF, 0xC0])
        .expect("a baseline JPEG");
    real[sof + 5..sof + 7].copy_from_slice(&30_000u16.to_be_bytes());
    real[sof + 7..sof + 9].copy_from_slice(&30_000u16.to_be_bytes());
    let mut crafted = vec![0xFF, 0xD8, 0xFF, 0x01, 0xFF, 0xFE, 0x00, 0x04, b'h', b'i'];
    crafted.extend_from_slice(&real[2..]);
    crafted.resize(2 + 2 + 0xFFFE, 0);
    crafted.extend_from_slice(&[
        0xFF, 0xC0, 0x00, 0x0B, 0x08, 0x00, 0x10, 0x00, 0x10, 0x01, 0x01, 0x11, 0x00,
    ]);
    crafted
}

/// A CalibrateRequest of nothing but empty pairs (field 2), two bytes each on the wire.
#[derive(Clone, PartialEq, prost::Message)]
struct EmptyPairs {
    #[prost(message, repeated, tag = "2")]
    pairs: Vec<()>,
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn under_a_3_gib_limit_every_attack_is_refused_and_rovisd_stays_well() {
    let mut rovisd = Limited::start().await;
    let channel = tonic::transport::Endpoint::from_shared(rovisd.grpc.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let http = reqwest::Client::builder()
        .timeout(Duration::from_secs(120))
        .build()
        .unwrap();

    // Decompression bombs: refused from their headers, before a pixel is allocated.
    for (name, encoding, data) in [
        ("a PNG bomb", pb::ImageEncoding::Png, png_bomb()),
        (
            "a JPEG bomb behind a fake frame header",
            pb::ImageEncoding::Jpeg,
            jpeg_bomb(),
        ),
    ] {
        let (code, _, message) = refusal(rovisd.refused_upload(encoding, data).await);
        assert_eq!(code, Code::InvalidArgument, "{name}: {message}");
        assert!(message.contains("30000x30000"), "{name}: {message}");
        rovisd.still_fine(name).await;
    }

    // 30 million empty calibration pairs: 60 MB on the wire (under the 64 MiB message limit),
    // ~3 GB as decoded structs; counted on the wire and refused.
    let mut grpc = tonic::client::Grpc::new(channel);
    grpc.ready().await.unwrap();
    let pairs = EmptyPairs {
        pairs: vec![(); 30_000_000],
    };
    let answer = grpc
        .server_streaming(
            tonic::Request::new(pairs),
            tonic::codegen::http::uri::PathAndQuery::from_static(
                "/rovis.v1.CameraService/Calibrate",
            ),
            rovis_proto::guard::GuardedCodec::<EmptyPairs, pb::CalibrateResponse>::default(),
        )
        .await;
    let status = match answer {
        Err(status) => status,
        Ok(mut stream) => stream.get_mut().message().await.unwrap_err(),
    };
    assert_eq!(status.code(), Code::InvalidArgument, "{}", status.message());
    assert!(status.message().contains("values"), "{}", status.message());
    rovisd
        .still_fine("30 million empty calibration pairs")
        .await;

    // The same over HTTP: a JSON body of millions of empty objects, and a task document of 64
    // MiB on a route that takes 256 KiB.
    let mut body = String::from("{\"pairs\":[{}");
    body.push_str(&",{}".repeat(15_000_000));
    body.push_str("]}");
    let refused = http
        .post(rovisd.http("/v1/calibrate"))
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(refused.status(), 400);
    assert!(refused.text().await.unwrap().contains("JSON values"));
    rovisd.still_fine("15 million empty JSON objects").await;
    let mut task = String::from("[0");
    task.push_str(&",0".repeat(32 * 1024 * 1024 - 2));
    task.push(']');
    match http
        .put(rovisd.http("/v1/tasks/huge"))
        .header("content-type", "application/json")
        .body(task)
        .send()
        .await
    {
        Ok(refused) => {
            assert_eq!(refused.status(), 400);
            assert!(refused.text().await.unwrap().contains("limit"));
        }
        // rovisd answers from the length alone and closes the connection; a client still
        // writing the body may see that first (the answer is lost to it, not the refusal).
        Err(error) => assert!(closed_while_writing(&error), "{error:?}"),
    }
    rovisd.still_fine("a 64 MiB task document").await;

    // Random method names and routes: each is refused, and none becomes a metric of its own.
    let before = rovisd.get_text("/metrics").await.lines().count();
    for call in 0..2000 {
        grpc.ready().await.unwrap();
        let path = format!("/rovis.v1.Random{call}/Method{call}");
        let status =
            grpc
                .unary(
                    tonic::Request::new(pb::ListCamerasRequest {}),
                    path.parse().unwrap(),
                    rovis_proto::guard::GuardedCodec::<
                        pb::ListCamerasRequest,
                        pb::ListCamerasResponse,
                    >::default(),
                )
                .await
                .unwrap_err();
        assert_eq!(status.code(), Code::Unimplemented, "{path}");
    }
    for call in 0..500 {
        let answer = http
            .get(rovisd.http(&format!("/v1/random-{call}")))
            .send()
            .await
            .unwrap();
        assert_eq!(answer.status(), 404);
    }
    let metrics = rovisd.get_text("/metrics").await;
    assert!(
        !metrics.contains("Random17"),
        "a random method in the metrics"
    );
    let after = metrics.lines().count();
    assert!(
        after < before + 100,
        "2,500 random calls added {} metric lines",
        after - before
    );
    rovisd
        .still_fine("2,500 calls to random methods and routes")
        .await;

    // A thousand streams from one client: its share is open, the rest refused at once, and the
    // server keeps answering beside the open ones.
    let frames = pb::StreamFramesRequest {
        camera_id: "bumblebee".into(),
        max_rate_hz: 0.01,
        ..Default::default()
    };
    let calls = (0..1000).map(|_| rovisd.client.stream_frames(frames.clone()));
    let mut open = Vec::new();
    let mut refused = 0;
    for answer in futures::future::join_all(calls).await {
        match answer {
            Ok(stream) => open.push(stream),
            Err(error) => {
                let (code, _, message) = refusal(error);
                assert_eq!(code, Code::ResourceExhausted, "{message}");
                refused += 1;
            }
        }
    }
    assert!(
        !open.is_empty() && open.len() <= 32,
        "{} streams open",
        open.len()
    );
    assert_eq!(open.len() + refused, 1000);
    rovisd
        .still_fine("a thousand streams (while its share is open)")
        .await;
    drop(open);

    // SIFT on the 14 MP workcell frame (3.5 GB and 15 s before its input was scaled down).
    let detected = http
        .post(rovisd.http("/v1/containers/fridge/detect"))
        .header("content-type", "application/json")
        .body(r#"{"source":{"camera":{"cameraId":"workcell"}}}"#)
        .send()
        .await
        .unwrap();
    let status = detected.status();
    let text = detected.text().await.unwrap();
    assert_eq!(status, 200, "{text}");
    let answer: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(answer["imageWidth"], 4608, "{answer}");
    rovisd
        .still_fine("a container search on the 14 MP frame")
        .await;
}

/// Whether a request failed because the server closed the connection while the body was
/// still being written (broken pipe or reset), as it does after refusing a body by its length.
fn closed_while_writing(error: &reqwest::Error) -> bool {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(error);
    while let Some(cause) = source {
        if let Some(io) = cause.downcast_ref::<std::io::Error>() {
            return matches!(
                io.kind(),
                std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset
            );
        }
        source = cause.source();
    }
    false
}

/// A seeded generator of the overrides a curious or hostile client sends: the shipped tasks'
/// own steps and parameters, with values inside the contract's ranges and now and then far
/// outside them (a radius range of millions, a region to the end of `i32`, hundreds of
/// angles).
struct Overrides(u64);

impl Overrides {
    fn next(&mut self) -> u64 {
        // xorshift64*: enough to spread the cases; seeded, so a failure names its case.
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, bound: u64) -> u64 {
        self.next() % bound.max(1)
    }

    fn number(&mut self, most: u64) -> String {
        match self.below(8) {
            0 => format!("{}", self.next() >> self.below(64)),
            1 => format!("-{}", self.below(1000)),
            _ => format!("{}", self.below(most + 1)),
        }
    }

    fn case(&mut self) -> (&'static str, Vec<pb::ParameterOverride>) {
        let (task, steps): (&str, &[(&str, &[&str])]) = match self.below(3) {
            0 => (
                "housing",
                &[
                    ("ring", &["radius_px", "rotation", "min_score"]),
                    (
                        "ring_intact",
                        &[
                            "min_radius_px",
                            "max_radius_px",
                            "votes",
                            "edge_threshold",
                            "median",
                        ],
                    ),
                ],
            ),
            1 => (
                "screw",
                &[
                    ("base", &["radius_px", "rotation"]),
                    ("height", &["region", "min", "max"]),
                ],
            ),
            _ => (
                "lwr_drive",
                &[
                    ("ring", &["radius_px", "rotation"]),
                    (
                        "lwr_position",
                        &["radius_px", "rotation", "tolerance_px", "tolerance_deg"],
                    ),
                ],
            ),
        };
        let mut overrides = Vec::new();
        for _ in 0..1 + self.below(4) {
            let (step, parameters) = steps[self.below(steps.len() as u64) as usize];
            let parameter = parameters[self.below(parameters.len() as u64) as usize];
            let value = match parameter {
                "rotation" => format!(
                    "{{ max_deg = {}.0, step_deg = {} }}",
                    self.below(31),
                    ["0.1", "0.2", "0.5", "1.0", "2.0"][self.below(5) as usize]
                ),
                "region" => format!(
                    "[{}, {}, {}, {}]",
                    self.number(4608),
                    self.number(3288),
                    self.number(4608),
                    self.number(3288)
                ),
                "min_score" => format!("0.{}", self.below(100)),
                "radius_px" => self.number(2000),
                _ => self.number(3000),
            };
            overrides.push(pb::ParameterOverride {
                step: step.into(),
                parameter: parameter.into(),
                value,
            });
        }
        (task, overrides)
    }
}

impl Overrides {
    /// A random task document over the workcell's templates: a located ring, then up to three
    /// steps of the kinds that take its region or a region of their own, with random
    /// parameters.
    fn document(&mut self, name: &str) -> String {
        let mut document = format!(
            "name = \"{name}\"\n[[steps]]\nname = \"ring\"\nkind = \"locate\"\ntemplate = \"ring\"\nradius_px = {}\n",
            self.number(2000)
        );
        if self.below(2) == 0 {
            document.push_str(&format!(
                "rotation = {{ max_deg = {}.0, step_deg = {} }}\n",
                self.below(31),
                ["0.1", "0.5", "2.0"][self.below(3) as usize]
            ));
        }
        for index in 0..self.below(4) {
            let region = format!(
                "[{}, {}, {}, {}]",
                self.number(4608),
                self.number(3288),
                self.number(4608),
                self.number(3288)
            );
            let step = match self.below(4) {
                0 => format!(
                    "kind = \"circle\"\nlocate = \"ring\"\nmin_radius_px = {}\nmax_radius_px = {}\n",
                    1 + self.below(400),
                    self.number(3000)
                ),
                1 => format!(
                    "kind = \"height_range\"\nfixture = \"ring\"\nregion = {region}\nmin = 0\nmax = {}\n",
                    self.number(3000)
                ),
                2 => format!(
                    "kind = \"blob_count\"\nregion = {region}\nmin_count = 0\nmax_count = {}\n",
                    self.number(100)
                ),
                _ => format!(
                    "kind = \"hue_segment\"\nregion = {region}\nmin_count = 0\nmax_count = {}\n",
                    self.number(100)
                ),
            };
            document.push_str(&format!("[[steps]]\nname = \"step_{index}\"\n{step}"));
        }
        document
    }
}

/// Whether a call was answered; a refusal must be INVALID_ARGUMENT (a parameter out of range
/// or too costly), never a failure inside, a timeout or a shed call.
fn answered_call<T>(outcome: Result<T, rovis_client::ClientError>, case: &str) -> bool {
    match outcome {
        Ok(_) => true,
        Err(error) => {
            let (code, _, message) = refusal(error);
            assert_eq!(code, Code::InvalidArgument, "{case}\n{message}");
            false
        }
    }
}

/// Random overrides of the shipped tasks and random task documents, within the contract's
/// limits and beyond them: each is answered (a verdict, or INVALID_ARGUMENT naming what is too
/// costly or out of range) within the request's deadline, nothing fails inside, and rovisd,
/// under its address-space limit, stays well with its memory back under the bound. Before the
/// cost bound, one such request held a worker for minutes, another took gigabytes. The budget
/// is lowered to a tenth here, so that the accepted cases stay quick in a debug build.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_overrides_and_documents_are_answered_within_the_budget_under_a_3_gib_limit() {
    let mut rovisd = Limited::start_with(&[("ROVIS_INSPECTION__MAX_WORK_MPX", "400")]).await;
    let mut options = ClientOptions::new(&rovisd.grpc);
    options.timeout = Duration::from_secs(60);
    let client = RovisClient::connect(options).await.unwrap();
    let mut random = Overrides(0x05ee_d0fc_0575);
    let (mut answered, mut refused) = (0, 0);
    for case in 0..30 {
        let (task, overrides) = random.case();
        let described = format!("case {case}: {task} {overrides:?}");
        let outcome = client
            .inspect(pb::InspectRequest {
                task: task.into(),
                source: Some(camera_source("workcell")),
                overrides,
                ..Default::default()
            })
            .await;
        if answered_call(outcome, &described) {
            answered += 1;
        } else {
            refused += 1;
        }
    }
    eprintln!("random overrides: {answered} answered, {refused} refused");
    assert!(
        answered > 0 && refused > 0,
        "{answered} answered, {refused} refused"
    );
    rovisd.still_fine("30 random override sets").await;

    // Random task documents: stored or refused by field, and a stored one inspected or
    // refused by its cost, never failed inside.
    let (mut stored, mut inspected) = (0, 0);
    for case in 0..12 {
        let document = random.document(&format!("random_{case}"));
        let put = client
            .put_task(pb::PutTaskRequest {
                document: document.clone(),
                ..Default::default()
            })
            .await;
        let described = format!("case {case}: {document}");
        if !answered_call(put, &described) {
            continue;
        }
        stored += 1;
        let outcome = client
            .inspect(pb::InspectRequest {
                task: format!("random_{case}"),
                source: Some(camera_source("workcell")),
                ..Default::default()
            })
            .await;
        if answered_call(outcome, &described) {
            inspected += 1;
        }
    }
    eprintln!("random documents: {stored} of 12 stored, {inspected} inspected");
    assert!(
        stored > 0 && inspected > 0,
        "{stored} stored, {inspected} inspected"
    );
    rovisd.still_fine("12 random task documents").await;
}
