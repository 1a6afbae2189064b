use tower::{Layer as _, Service as _, ServiceExt as _};

use super::*;

fn limits(requests: u32) -> ServerConfig {
    ServerConfig {
        max_concurrent_requests: requests,
        max_streams: 1,
        ..ServerConfig::default()
    }
}

#[tokio::test]
async fn invented_grpc_paths_share_one_metric_label_and_known_methods_keep_theirs() {
    let metrics = Metrics::new().expect("metrics");
    let gate = Arc::new(Gate::new(
        Some("secret".into()),
        &limits(4),
        metrics.clone(),
    ));
    let inner = tower::service_fn(|_request: http::Request<()>| async {
        Ok::<_, std::convert::Infallible>(http::Response::new(tonic::body::Body::empty()))
    });
    let mut service = GrpcGateLayer::new(gate).layer(inner);
    let paths = (0..200)
        .map(|i| format!("/attacker.Invented/Method{i}"))
        .chain(["/rovis.v1.CameraService/ListCameras".to_owned()]);
    for path in paths {
        let request = http::Request::builder()
            .uri(path)
            .body(())
            .expect("a request");
        let ready = service.ready().await.expect("ready");
        ready.call(request).await.expect("an answer");
    }
    let text = metrics.render().expect("the exposition");
    assert!(
        !text.contains("attacker"),
        "an invented path became a label"
    );
    assert!(text.contains("method=\"/rovis.v1.CameraService/ListCameras\""));
    let unknown = text
        .lines()
        .filter(|line| {
            line.starts_with("rovis_grpc_requests_total") && line.contains("method=\"unknown\"")
        })
        .collect::<Vec<_>>();
    assert_eq!(unknown.len(), 1, "{unknown:?}");
    assert!(unknown[0].ends_with(" 200"), "{}", unknown[0]);
}

#[test]
fn the_bearer_scheme_is_matched_whatever_its_case() {
    let gate = Gate::new(
        Some("t0k".into()),
        &limits(1),
        Metrics::new().expect("metrics"),
    );
    let with = |value: &str| {
        let mut headers = HeaderMap::new();
        headers.insert(
            http::header::AUTHORIZATION,
            HeaderValue::from_str(value).expect("a header"),
        );
        gate.authorize(&headers).is_ok()
    };
    for accepted in ["Bearer t0k", "bearer t0k", "BEARER t0k", "Bearer  t0k"] {
        assert!(with(accepted), "{accepted}");
    }
    for refused in [
        "Bearer t0",
        "Basic t0k",
        "t0k",
        "Bearert0k",
        "Bearer T0K",
        "",
    ] {
        assert!(!with(refused), "{refused}");
    }
    assert!(gate.authorize(&HeaderMap::new()).is_err());
}

#[test]
fn every_served_method_is_known_and_nothing_else() {
    assert_eq!(
        method_label("/grpc.health.v1.Health/Check"),
        "/grpc.health.v1.Health/Check"
    );
    assert_eq!(
        method_label("/grpc.reflection.v1.ServerReflection/ServerReflectionInfo"),
        "/grpc.reflection.v1.ServerReflection/ServerReflectionInfo"
    );
    assert_eq!(
        method_label("/rovis.v1.VisionService/SegmentAndRecognize"),
        "/rovis.v1.VisionService/SegmentAndRecognize"
    );
    assert_eq!(method_label("/rovis.v1.VisionService/Nope"), "unknown");
    assert_eq!(method_label(""), "unknown");
}

#[tokio::test]
async fn one_client_cannot_take_every_stream_slot() {
    let gate = Gate::new(
        None,
        &ServerConfig {
            max_streams: 4,
            max_streams_per_client: 2,
            ..ServerConfig::default()
        },
        Metrics::new().expect("metrics"),
    );
    let from = |client: &str| JobContext {
        client: Some(client.parse().expect("an address")),
        ..JobContext::REQUEST
    };
    let (first, second, refused) = from("10.0.0.7")
        .scope(async { (gate.open_stream(), gate.open_stream(), gate.open_stream()) })
        .await;
    let (first, _second) = (first.expect("first"), second.expect("second"));
    let refused = refused.expect_err("a third from the same client");
    assert!(
        matches!(refused, ServiceError::TooManyClientStreams { limit: 2 }),
        "{refused:?}"
    );
    assert_eq!(refused.code(), crate::error::ErrorCode::ResourceExhausted);
    // Another client still gets one, and the first gets a slot back when one ends.
    let other = from("10.0.0.8").scope(async { gate.open_stream() }).await;
    assert!(other.is_ok());
    drop(first);
    let again = from("10.0.0.7").scope(async { gate.open_stream() }).await;
    assert!(again.is_ok());
    // The global limit still holds over all clients: three are open, one more fits.
    let (fourth, over) = from("10.0.0.9")
        .scope(async { (gate.open_stream(), gate.open_stream()) })
        .await;
    assert!(fourth.is_ok());
    assert!(
        matches!(over, Err(ServiceError::TooManyStreams { limit: 4 })),
        "{over:?}"
    );
}

#[test]
fn a_grpc_timeout_header_is_read_by_its_unit_and_a_bad_one_is_none() {
    let mut headers = HeaderMap::new();
    assert_eq!(grpc_timeout(&headers), None);
    for (value, expected) in [
        ("250m", Some(Duration::from_millis(250))),
        ("2S", Some(Duration::from_secs(2))),
        ("1H", Some(Duration::from_secs(3600))),
        ("x", None),
        ("123456789S", None),
    ] {
        headers.insert("grpc-timeout", value.parse().unwrap());
        assert_eq!(grpc_timeout(&headers), expected, "{value}");
    }
}
