//! Health, readiness, reflection and metrics.

use rovis_e2e::{TestServer, config_with, synthetic_camera};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::{CameraConfig, OpencvCameraConfig};
use tokio_stream::StreamExt;
use tonic_reflection::pb::v1::ServerReflectionRequest;
use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;

#[tokio::test]
async fn health_is_serving_over_grpc_and_http_and_readiness_follows_cameras() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    assert_eq!(
        client.health().await.unwrap(),
        tonic_health::pb::health_check_response::ServingStatus::Serving
    );
    let http = reqwest::Client::new();
    let healthz = http.get(server.http("/healthz")).send().await.unwrap();
    assert_eq!(healthz.status(), 200);
    server.wait_ready().await;
    let ready: serde_json::Value = server.get_json("/readyz").await;
    assert_eq!(ready["ready"], true);
    assert_eq!(ready["cameras"][0]["state"], "streaming");
    server.stop().await;
}

#[tokio::test]
async fn not_ready_while_a_camera_has_never_delivered_and_its_error_stays_behind_the_token() {
    let broken = |id: &str, source: &str| CameraConfig {
        opencv: Some(OpencvCameraConfig {
            source: source.into(),
            width: None,
            height: None,
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera(id)
    };
    let mut config = config_with(vec![
        synthetic_camera("bumblebee"),
        broken("gripper", "/nonexistent/camera.avi"),
        // Port 9 on loopback refuses at once; the URL's password must not come back.
        broken("door", "rtsp://operator:hunter2@127.0.0.1:9/live"),
    ]);
    config.auth.token = Some("e2e-token".into());
    let server = TestServer::start(config).await;
    let http = reqwest::Client::new();
    rovis_e2e::wait_until("the broken cameras to be reconnecting", || async {
        let body: serde_json::Value = server.get_json("/readyz").await;
        body["cameras"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|camera| camera["state"] == "reconnecting")
            .count()
            == 2
    })
    .await;
    let response = http.get(server.http("/readyz")).send().await.unwrap();
    assert_eq!(response.status(), 503);
    let body: serde_json::Value = response.json().await.unwrap();
    assert_eq!(body["ready"], false);
    let text = body.to_string();
    for secret in ["nonexistent", "hunter2", "operator", "lastError"] {
        assert!(
            !text.contains(secret),
            "the open route shows {secret}: {text}"
        );
    }

    // With the token, ListCameras says why, the password stripped.
    let mut cameras = pb::camera_service_client::CameraServiceClient::new(server.channel().await);
    let mut request = tonic::Request::new(pb::ListCamerasRequest {});
    request
        .metadata_mut()
        .insert("authorization", "Bearer e2e-token".parse().unwrap());
    let listed = cameras.list_cameras(request).await.unwrap().into_inner();
    let error_of = |id: &str| {
        listed
            .cameras
            .iter()
            .find(|camera| camera.id == id)
            .and_then(|camera| camera.health.as_ref())
            .map(|health| health.last_error.clone())
            .unwrap_or_default()
    };
    assert!(error_of("gripper").contains("nonexistent"), "{listed:?}");
    let door = error_of("door");
    assert!(
        door.contains("rtsp://<redacted>@127.0.0.1:9/live"),
        "{door}"
    );
    assert!(!format!("{listed:?}").contains("hunter2"), "{listed:?}");
    server.stop().await;
}

#[tokio::test]
async fn reflection_lists_and_describes_every_service() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let channel = server.channel().await;
    let mut reflection = ServerReflectionClient::new(channel);
    let ask = |message| ServerReflectionRequest {
        host: String::new(),
        message_request: Some(message),
    };
    let requests = tokio_stream::iter(vec![
        ask(MessageRequest::ListServices(String::new())),
        ask(MessageRequest::FileContainingSymbol(
            "rovis.v1.CameraService".into(),
        )),
    ]);
    let mut responses = reflection
        .server_reflection_info(requests)
        .await
        .unwrap()
        .into_inner();
    let Some(MessageResponse::ListServicesResponse(list)) =
        responses.next().await.unwrap().unwrap().message_response
    else {
        panic!("expected a service list")
    };
    let names: Vec<String> = list
        .service
        .into_iter()
        .map(|service| service.name)
        .collect();
    for expected in [
        "rovis.v1.CameraService",
        "rovis.v1.SimulationService",
        "grpc.health.v1.Health",
    ] {
        assert!(
            names.contains(&expected.to_owned()),
            "{expected} missing from {names:?}"
        );
    }
    let Some(MessageResponse::FileDescriptorResponse(files)) =
        responses.next().await.unwrap().unwrap().message_response
    else {
        panic!("expected file descriptors")
    };
    // Each entry is an encoded FileDescriptorProto; its name field holds the file's path.
    let holds = |needle: &str| {
        files.file_descriptor_proto.iter().any(|bytes| {
            bytes
                .windows(needle.len())
                .any(|window| window == needle.as_bytes())
        })
    };
    assert!(holds("rovis/v1/camera.proto") && holds("GetFrameRequest"));
    server.stop().await;
}

#[tokio::test]
async fn metrics_count_the_calls_per_method() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    for _ in 0..3 {
        client.list_cameras().await.unwrap();
    }
    let unknown = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "nope".into(),
            ..Default::default()
        })
        .await;
    assert!(unknown.is_err());
    server.wait_ready().await;
    let text = server.get_text("/metrics").await;
    let value = |needle: &str| -> f64 {
        text.lines()
            .find(|line| line.starts_with(needle))
            .and_then(|line| line.rsplit(' ').next())
            .and_then(|value| value.parse().ok())
            .unwrap_or_else(|| panic!("no metric line {needle} in\n{text}"))
    };
    assert_eq!(
        value(
            r#"rovis_grpc_requests_total{code="Ok",method="/rovis.v1.CameraService/ListCameras"}"#
        ),
        3.0
    );
    assert_eq!(
        value(
            r#"rovis_grpc_requests_total{code="NotFound",method="/rovis.v1.CameraService/GetFrame"}"#
        ),
        1.0
    );
    assert_eq!(
        value(
            r#"rovis_grpc_request_duration_seconds_count{method="/rovis.v1.CameraService/ListCameras"}"#
        ),
        3.0
    );
    assert!(value(r#"rovis_camera_frames_captured_total{camera="bumblebee"}"#) >= 1.0);
    assert!(text.contains(r#"rovis_camera_frames_dropped_total{camera="bumblebee"}"#));
    assert!(
        text.contains(r#"rovis_http_requests_total{route="/readyz",status="200"}"#),
        "{text}"
    );
    server.stop().await;
}
