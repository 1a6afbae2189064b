//! Bearer tokens, TLS and load shedding.

use std::time::Duration;

use rovis_client::ClientOptions;
use rovis_e2e::{TestServer, config_with, synthetic_camera, wait_until};
use rovis_proto::rovis::v1 as pb;

#[tokio::test]
async fn a_configured_token_is_required_except_for_health() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.auth.token = Some("s3cret-token".into());
    let server = TestServer::start(config).await;

    let anonymous = server.client().await;
    let refused = anonymous.list_cameras().await.unwrap_err();
    assert_eq!(
        refused.code(),
        Some(tonic::Code::Unauthenticated),
        "{refused}"
    );
    let wrong = server
        .client_with(ClientOptions {
            token: Some("guess".into()),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await;
    assert_eq!(
        wrong.list_cameras().await.unwrap_err().code(),
        Some(tonic::Code::Unauthenticated)
    );
    assert_eq!(
        anonymous.health().await.unwrap(),
        tonic_health::pb::health_check_response::ServingStatus::Serving,
        "health stays open"
    );
    let authorised = server
        .client_with(ClientOptions {
            token: Some("s3cret-token".into()),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await;
    assert_eq!(authorised.list_cameras().await.unwrap().cameras.len(), 1);

    let http = reqwest::Client::new();
    let response = http.get(server.http("/v1/cameras")).send().await.unwrap();
    assert_eq!(response.status(), 401);
    assert_eq!(response.headers()["www-authenticate"], "Bearer");
    let body: serde_json::Value = response.json().await.unwrap();
    assert_eq!(body["code"], "UNAUTHENTICATED");
    assert_eq!(
        http.get(server.http("/v1/cameras"))
            .bearer_auth("s3cret-token")
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    assert_eq!(
        http.get(server.http("/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );
    assert_ne!(
        http.get(server.http("/readyz"))
            .send()
            .await
            .unwrap()
            .status(),
        401
    );
    assert_eq!(
        http.get(server.http("/metrics"))
            .send()
            .await
            .unwrap()
            .status(),
        401
    );
    server.stop().await;
}

#[tokio::test]
async fn requests_over_the_concurrency_limit_are_shed_not_queued() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.server.max_concurrent_requests = 1;
    config.server.frame_wait_ms = 60_000;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    server.wait_ready().await;
    // Holds the only slot: a frame that will not come before the test ends.
    let holder = {
        let client = client.clone();
        tokio::spawn(async move {
            client
                .get_frame(pb::GetFrameRequest {
                    camera_id: "bumblebee".into(),
                    after_sequence: u64::MAX - 1,
                    ..Default::default()
                })
                .await
        })
    };
    let shed = std::sync::Arc::new(std::sync::Mutex::new(None));
    wait_until("a request to be shed", || {
        let (client, shed) = (client.clone(), shed.clone());
        async move {
            match client.list_cameras().await {
                Err(error) if error.code() == Some(tonic::Code::ResourceExhausted) => {
                    *shed.lock().unwrap() = Some(error.to_string());
                    true
                }
                _ => false,
            }
        }
    })
    .await;
    assert!(
        shed.lock()
            .unwrap()
            .as_deref()
            .unwrap()
            .contains("limit of 1"),
        "says why"
    );
    let response = reqwest::get(server.http("/v1/cameras")).await.unwrap();
    assert_eq!(response.status(), 503);
    assert_eq!(response.headers()["retry-after"], "1");
    assert_eq!(
        client.health().await.unwrap(),
        tonic_health::pb::health_check_response::ServingStatus::Serving,
        "health is never shed"
    );
    assert_eq!(
        reqwest::get(server.http("/healthz"))
            .await
            .unwrap()
            .status(),
        200
    );

    // Cancelling the holder frees the slot: the server drops work whose caller went away.
    holder.abort();
    wait_until("the slot to free up", || async {
        client.list_cameras().await.is_ok()
    })
    .await;
    let metrics = server.get_text("/metrics").await;
    assert!(
        metrics.contains(r#"rovis_requests_shed_total{protocol="grpc"}"#),
        "{metrics}"
    );
    server.stop().await;
}

#[tokio::test]
async fn tls_protects_both_listeners() {
    let certified = rcgen::generate_simple_self_signed(vec!["localhost".to_owned()]).unwrap();
    let folder = tempfile::tempdir().unwrap();
    let (cert_path, key_path) = (
        folder.path().join("server.crt"),
        folder.path().join("server.key"),
    );
    std::fs::write(&cert_path, certified.cert.pem()).unwrap();
    std::fs::write(&key_path, certified.signing_key.serialize_pem()).unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.tls.cert_path = Some(cert_path.clone());
    config.tls.key_path = Some(key_path);
    let server = TestServer::start(config).await;
    let grpc_port = server.grpc_url.rsplit(':').next().unwrap().to_owned();
    let http_port = server.http_url.rsplit(':').next().unwrap().to_owned();

    let client = server
        .client_with(ClientOptions {
            ca_certificate: Some(cert_path.clone()),
            ..ClientOptions::new(format!("https://localhost:{grpc_port}"))
        })
        .await;
    assert_eq!(
        client.list_cameras().await.unwrap().cameras[0].id,
        "bumblebee"
    );

    let https = reqwest::Client::builder()
        .add_root_certificate(
            reqwest::Certificate::from_pem(certified.cert.pem().as_bytes()).unwrap(),
        )
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap();
    let response = https
        .get(format!("https://localhost:{http_port}/healthz"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    // Plain HTTP to the TLS port does not get through.
    assert!(
        reqwest::get(format!("http://127.0.0.1:{http_port}/v1/cameras"))
            .await
            .map_or(true, |response| !response.status().is_success())
    );
    server.stop().await;
}
