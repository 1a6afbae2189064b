//! Results to the cell's historian over MQTT, against a real broker (mosquitto) and a foreign
//! subscriber (mosquitto_sub): the JSON a subscriber gets, the retained status with its last
//! will, and results that wait for an absent broker, within a bound.

use std::time::Duration;

use rovis_e2e::broker::{Broker, Subscriber, free_port};
use rovis_e2e::{TestServer, config_with, wait_until};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::{CameraConfig, Config};

/// A workcell camera (the inspection tasks' own) and MQTT on, to the broker at `port`.
fn mqtt_config(port: u16, cell: &str, buffer: usize) -> Config {
    let mut camera = CameraConfig::workcell("workcell");
    camera.frame_rate_hz = Some(2.0);
    let mut config = config_with(vec![camera]);
    config.mqtt.enabled = true;
    config.mqtt.broker = format!("127.0.0.1:{port}");
    config.mqtt.cell = cell.into();
    config.mqtt.buffer = buffer;
    config
}

fn inspect_screw() -> pb::InspectRequest {
    pb::InspectRequest {
        task: "screw".into(),
        source: Some(rovis_e2e::camera_source("workcell")),
        ..Default::default()
    }
}

/// What /readyz says of the broker: (connected, last error).
async fn broker_readiness(server: &TestServer) -> (bool, String) {
    let readiness: serde_json::Value = reqwest::get(server.http("/readyz"))
        .await
        .expect("readyz answers")
        .json()
        .await
        .expect("readyz is JSON");
    let mqtt = &readiness["mqtt"];
    (
        mqtt["connected"].as_bool().expect("mqtt.connected"),
        mqtt["lastError"].as_str().unwrap_or_default().to_owned(),
    )
}

/// A published result as the gRPC answer would read in proto3 JSON.
fn assert_same_result(json: &serde_json::Value, answer: &pb::InspectResponse) {
    assert_eq!(json["task"], "screw", "{json}");
    // proto3 JSON leaves out defaults: a failed verdict has no `passed`.
    assert_eq!(
        json["passed"].as_bool().unwrap_or(false),
        answer.passed,
        "{json}"
    );
    let steps = json["steps"].as_array().expect("steps");
    let names: Vec<&str> = steps
        .iter()
        .map(|step| step["name"].as_str().unwrap_or_default())
        .collect();
    let expected: Vec<&str> = answer.steps.iter().map(|step| step.name.as_str()).collect();
    assert_eq!(names, expected, "{json}");
    // 64-bit integers are strings in proto3 JSON.
    assert_eq!(
        json["resultId"].as_str(),
        Some(answer.result_id.to_string().as_str()),
        "{json}"
    );
    assert!(
        json.get("overlay").is_none(),
        "the overlay is not published"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_subscriber_gets_each_result_as_proto_json_and_the_retained_status() {
    let state = tempfile::tempdir().unwrap();
    let broker = Broker::start(free_port(), state.path());
    let server = TestServer::start(mqtt_config(broker.port, "line1", 100)).await;
    server.wait_ready().await;
    wait_until("the broker connection", || async {
        broker_readiness(&server).await.0
    })
    .await;
    // A subscriber that comes after rovisd still hears it is online (retained).
    let subscriber = Subscriber::start(broker.port, "rovis/line1/#", None);
    assert_eq!(subscriber.next_on("rovis/line1/status"), "online");

    let client = server.client().await;
    for round in 0..2 {
        // A trial first (an override, a draft): answered, never published, so the next message
        // on the topic is the production result that follows it.
        if round == 1 {
            let trial = client
                .inspect(pb::InspectRequest {
                    overrides: vec![pb::ParameterOverride {
                        step: "height".into(),
                        parameter: "max".into(),
                        value: "10000".into(),
                    }],
                    ..inspect_screw()
                })
                .await
                .unwrap();
            assert!(trial.trial, "{trial:?}");
            // A draft document (the editor's live preview) on the same camera: not published
            // either.
            let draft = client
                .inspect(pb::InspectRequest {
                    task: String::new(),
                    draft_document: rovis_service::inspection::BUILT_IN_TASKS[1].1.into(),
                    draft_format: pb::TaskFormat::Toml as i32,
                    ..inspect_screw()
                })
                .await
                .unwrap();
            assert!(draft.trial, "{draft:?}");
        }
        let answer = client.inspect(inspect_screw()).await.unwrap();
        let payload = subscriber.next_on("rovis/line1/results/screw");
        let json: serde_json::Value = serde_json::from_str(&payload).expect("JSON payload");
        assert_same_result(&json, &answer);
    }

    // A clean stop says offline, retained for whoever looks later.
    server.stop().await;
    assert_eq!(subscriber.next_on("rovis/line1/status"), "offline");
    let late = Subscriber::start(broker.port, "rovis/line1/status", None);
    assert_eq!(late.next_on("rovis/line1/status"), "offline");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn results_wait_for_an_absent_broker_up_to_the_bound_and_the_rest_are_counted() {
    let state = tempfile::tempdir().unwrap();
    let port = free_port();
    // The historian's subscription exists before (a persistent session), so what the broker
    // receives while the historian is away waits for it.
    {
        let broker = Broker::start(port, state.path());
        let subscriber = Subscriber::start(port, "rovis/line2/results/#", Some("historian"));
        // Subscribed once a message on its topic comes through (a probe sent before the
        // subscription is in place is lost, so it is sent until one arrives).
        let started = std::time::Instant::now();
        loop {
            let probe = std::process::Command::new("mosquitto_pub")
                .args(["-h", "127.0.0.1", "-p", &port.to_string()])
                .args(["-t", "rovis/line2/results/probe", "-q", "1", "-m", "probe"])
                .status()
                .expect("run mosquitto_pub");
            assert!(probe.success());
            if subscriber.next_within(Duration::from_millis(200)).is_some() {
                break;
            }
            assert!(
                started.elapsed() < rovis_e2e::PATIENCE,
                "the subscriber never subscribed"
            );
        }
        drop(subscriber);
        broker.stop();
    }

    // rovisd starts with the broker down, says so, and answers inspections all the same.
    let server = TestServer::start(mqtt_config(port, "line2", 2)).await;
    server.wait_ready().await;
    let (connected, error) = broker_readiness(&server).await;
    assert!(!connected);
    assert!(
        !error.is_empty(),
        "/readyz says why the broker is not connected"
    );
    let client = server.client().await;
    let mut answers = Vec::new();
    for _ in 0..4 {
        answers.push(client.inspect(inspect_screw()).await.unwrap());
    }
    // Two wait (the bound), two are dropped and counted.
    let metrics = server.get_text("/metrics").await;
    assert!(
        metrics.contains("rovis_mqtt_dropped_total 2"),
        "{}",
        metrics
            .lines()
            .filter(|line| line.contains("mqtt"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    assert!(metrics.contains("rovis_mqtt_connected 0"));

    // The broker comes back: rovisd reconnects by itself and the two waiting results go out.
    let broker = Broker::start(port, state.path());
    wait_until("the reconnection", || async {
        broker_readiness(&server).await.0
    })
    .await;
    let subscriber = Subscriber::start(port, "rovis/line2/results/#", Some("historian"));
    for answer in &answers[..2] {
        let payload = subscriber.next_on("rovis/line2/results/screw");
        let json: serde_json::Value = serde_json::from_str(&payload).expect("JSON payload");
        assert_same_result(&json, answer);
    }
    assert!(
        subscriber
            .next_within(Duration::from_millis(500))
            .is_none_or(|(topic, _)| topic != "rovis/line2/results/screw"),
        "the dropped results are not sent"
    );
    server.stop().await;
    drop(broker);
}

/// The broker speaks for a rovisd that vanishes (SIGKILL: no goodbye): the retained status turns
/// `offline`, the last will it left when connecting.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_rovisd_is_announced_offline_by_its_last_will() {
    let state = tempfile::tempdir().unwrap();
    let data = tempfile::tempdir().unwrap();
    let broker = Broker::start(free_port(), state.path());
    let address = format!("127.0.0.1:{}", broker.port);
    let (mut server, _, http) = rovis_e2e::spawn_rovisd_with_env(
        &[
            "--grpc-addr",
            "127.0.0.1:0",
            "--http-addr",
            "127.0.0.1:0",
            "--data-dir",
            &data.path().display().to_string(),
        ],
        &[
            ("ROVIS_MQTT__ENABLED", "true"),
            ("ROVIS_MQTT__BROKER", &address),
            ("ROVIS_MQTT__CELL", "line3"),
            ("ROVIS_LOG__FILTER", "warn"),
        ],
        std::process::Stdio::null(),
    );
    let subscriber = Subscriber::start(broker.port, "rovis/line3/status", None);
    assert_eq!(
        subscriber.next_on("rovis/line3/status"),
        "online",
        "rovisd at {http} says it is online"
    );
    server.kill().expect("SIGKILL rovisd");
    server.wait().expect("rovisd gone");
    assert_eq!(subscriber.next_on("rovis/line3/status"), "offline");
}
