//! Admission by class on real sockets, and the load generator against a real server.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use rovis_client::ClientOptions;
use rovis_e2e::{
    TestServer, binary, config_with, factory_of, fault_camera, refusal, synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;
use rovis_service::cameras::{CameraDescription, CameraDriver, Capture, Eye};
use rovis_service::config::CameraConfig;

use super::security::{Pki, port};

/// The robot's address in these tests: loopback, but not the crowd's 127.0.0.1.
const ROBOT: &str = "127.0.0.2";

/// A device that never delivers a frame until released: a request for its frame holds its
/// admission slot for as long as the test needs.
struct StuckDriver {
    released: Arc<AtomicBool>,
}

impl CameraDriver for StuckDriver {
    fn describe(&self) -> CameraDescription {
        fault_camera("stuck", "never delivers")
    }

    fn open(&mut self) -> Result<(), String> {
        Ok(())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        while !self.released.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_millis(20));
        }
        Err("released".into())
    }
}

/// How the crowd and the robot reach the server in one test, over both protocols.
struct Clients {
    crowd: ClientOptions,
    robot: ClientOptions,
    crowd_http: reqwest::Client,
    robot_http: reqwest::Client,
    /// The HTTP API's base URL.
    http: String,
}

/// With one slot for everyone else taken by a request that does not end, the crowd's calls
/// are shed while the robot's are admitted, over gRPC and HTTP. `clients` makes the crowd's
/// and the robot's clients from the server's gRPC and HTTP ports.
async fn the_robot_is_admitted_while_the_crowd_is_shed(
    mut config: rovis_service::config::Config,
    clients: impl Fn(&str, &str) -> Clients,
) {
    let released = Arc::new(AtomicBool::new(false));
    config.server.max_concurrent_requests = 1;
    config.server.frame_wait_ms = 30_000;
    let stuck = CameraConfig {
        frame_rate_hz: Some(10.0),
        ..CameraConfig::synthetic("stuck")
    };
    let flag = released.clone();
    let factory = factory_of(move || StuckDriver {
        released: flag.clone(),
    });
    let server = TestServer::start_with_drivers(config, Some(vec![(stuck, factory)])).await;
    let Clients {
        crowd,
        robot,
        crowd_http,
        robot_http,
        http,
    } = clients(port(&server.grpc_url), port(&server.http_url));
    let crowd = server.client_with(crowd).await;
    let robot = server.client_with(robot).await;
    // The crowd's one slot is taken by a request waiting for a frame that does not come.
    let hold = || {
        let crowd = crowd.clone();
        tokio::spawn(async move {
            crowd
                .get_frame(pb::GetFrameRequest {
                    camera_id: "stuck".into(),
                    ..Default::default()
                })
                .await
        })
    };
    let mut holder = hold();
    // Until the holder is admitted (up to 10 s on a loaded machine), the crowd's calls pass.
    let mut shed = None;
    for _ in 0..1000 {
        if holder.is_finished() {
            let ended = (&mut holder).await;
            // A probe below may have held the one slot just as the holder arrived: it was shed
            // like any crowd request, and tries again.
            let probe_had_the_slot = matches!(
                &ended,
                Ok(Err(status)) if status.code() == Some(tonic::Code::ResourceExhausted)
            );
            assert!(probe_had_the_slot, "the holder ended: {ended:?}");
            holder = hold();
        }
        match crowd.list_cameras().await {
            Ok(_) => tokio::time::sleep(Duration::from_millis(10)).await,
            Err(error) => {
                shed = Some(refusal(error));
                break;
            }
        }
    }
    let (code, _, message) = shed.expect("the crowd's second request is shed");
    assert_eq!(code, tonic::Code::ResourceExhausted, "{message}");
    assert!(message.contains("limit of 1"), "{message}");
    // The robot has slots of its own.
    let cameras = robot.list_cameras().await.expect("the robot is admitted");
    assert_eq!(cameras.cameras.len(), 1);
    let cameras = format!("{http}/v1/cameras");
    let shed = crowd_http.get(&cameras).send().await.unwrap();
    assert_eq!(shed.status(), 503, "the crowd over HTTP");
    assert!(shed.headers().contains_key("retry-after"));
    let admitted = robot_http.get(&cameras).send().await.unwrap();
    assert_eq!(admitted.status(), 200, "the robot over HTTP");
    assert!(!holder.is_finished(), "the slot was held throughout");
    released.store(true, Ordering::SeqCst);
    holder.abort();
    drop((crowd, robot));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robots_address_is_admitted_while_every_other_client_is_shed() {
    let mut config = config_with(vec![]);
    config.server.priority_clients = vec![ROBOT.parse().unwrap()];
    the_robot_is_admitted_while_the_crowd_is_shed(config, |grpc, http| {
        let url = format!("http://127.0.0.1:{grpc}");
        let robot = ClientOptions {
            local_address: Some(ROBOT.parse().unwrap()),
            ..ClientOptions::new(&url)
        };
        let robot_http = reqwest::Client::builder()
            .local_address(Some(ROBOT.parse().unwrap()))
            .build()
            .unwrap();
        Clients {
            crowd: ClientOptions::new(&url),
            robot,
            crowd_http: reqwest::Client::new(),
            robot_http,
            http: format!("http://127.0.0.1:{http}"),
        }
    })
    .await;
}

/// The robot named by its certificate is a priority client from the crowd's own address,
/// while another certificate of the same CA is not.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robots_certificate_is_admitted_while_every_other_client_is_shed() {
    let pki = Pki::new();
    let (cert, key, _) = pki.server("server");
    let (robot, hmi) = (pki.client("robot.cell"), pki.client("hmi"));
    let mut config = config_with(vec![]);
    config.tls.cert_path = Some(cert);
    config.tls.key_path = Some(key);
    config.tls.client_ca_path = Some(pki.ca_path());
    config.server.priority_identities = vec!["robot.cell".into()];
    the_robot_is_admitted_while_the_crowd_is_shed(config, |grpc, http| {
        let url = format!("https://localhost:{grpc}");
        let options = |identity| pki.grpc(&url, Some(identity));
        Clients {
            crowd: options(&hmi),
            robot: options(&robot),
            crowd_http: pki.https(Some(&hmi)),
            robot_http: pki.https(Some(&robot)),
            http: format!("https://localhost:{http}"),
        }
    })
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_load_generator_measures_a_real_server_and_refuses_a_remote_one() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.server.priority_clients = vec![ROBOT.parse().unwrap()];
    config.server.max_streams = 3;
    config.server.max_streams_per_client = 2;
    let server = TestServer::start(config).await;
    server.wait_ready().await;
    let report_path = tempfile::NamedTempFile::new().unwrap();
    let output = tokio::process::Command::new(binary("rovis-load"))
        .args(["--server", &server.grpc_url, "--operations", "segment"])
        .args(["--clients", "1,2", "--seconds", "1.5", "--max-calls", "200"])
        .args(["--idle-streams", "5", "--robot-clients", "1"])
        .args(["--robot-address", ROBOT, "--robot-interval-ms", "200"])
        .arg("--json")
        .arg(report_path.path())
        .output()
        .await
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(stdout.contains("SegmentAndRecognize"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report_path.path()).unwrap()).unwrap();
    // Two per client: the generator's 127.0.0.1 gets two of the three slots…
    assert_eq!(report["idle_streams_opened"], 2, "{report}");
    assert_eq!(report["idle_streams_refused"], 3, "{report}");
    let levels = report["levels"].as_array().unwrap();
    assert_eq!(levels.len(), 2);
    for (level, clients) in levels.iter().zip([1, 2]) {
        assert_eq!(level["clients"], clients);
        assert!(level["ok"].as_u64().unwrap() > 0, "{level}");
        assert_eq!(level["failed"], 0, "{level}");
        assert!(level["p50_ms"].as_f64().unwrap() > 0.0, "{level}");
        assert!(
            level["p99_ms"].as_f64() >= level["p50_ms"].as_f64(),
            "{level}"
        );
        let robot = &level["robot"];
        assert!(robot["ok"].as_u64().unwrap() > 0, "{level}");
        assert_eq!(robot["refused"], 0, "{level}");
    }
    // …and another client (the robot's address) the third, while the first's are open.
    let robot = server
        .client_with(ClientOptions {
            local_address: Some(ROBOT.parse().unwrap()),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await;
    let crowd = server.client().await;
    let frames = |camera: &str| pb::StreamFramesRequest {
        camera_id: camera.into(),
        max_rate_hz: 0.001,
        ..Default::default()
    };
    let held = (
        crowd.stream_frames(frames("bumblebee")).await.unwrap(),
        crowd.stream_frames(frames("bumblebee")).await.unwrap(),
    );
    let (code, _, message) = refusal(crowd.stream_frames(frames("bumblebee")).await.unwrap_err());
    assert_eq!(code, tonic::Code::ResourceExhausted, "{message}");
    assert!(message.contains("max_streams_per_client"), "{message}");
    robot
        .stream_frames(frames("bumblebee"))
        .await
        .expect("another client's stream");
    drop(held);
    // A measuring instrument, not a flood: only servers on this machine.
    let refused = tokio::process::Command::new(binary("rovis-load"))
        .args(["--server", "http://192.0.2.1:50051", "--seconds", "1"])
        .output()
        .await
        .unwrap();
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("only drives a rovisd on this machine"),
        "{stderr}"
    );
    server.stop().await;
}
