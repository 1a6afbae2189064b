use tower::{Layer as _, Service as _, ServiceExt as _};

use super::*;
use crate::config::Role;

/// The credentials of a config whose `[auth]` is `auth` (TOML).
fn credentials(auth: &str) -> Credentials {
    let config: crate::config::Config =
        toml::from_str(&format!("[auth]\n{auth}")).expect("a config");
    Credentials::from_config(&config).expect("credentials")
}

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
        credentials("token = \"secret\""),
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
        credentials("token = \"t0k\""),
        &limits(1),
        Metrics::new().expect("metrics"),
    );
    let identify = |headers: &HeaderMap| gate.identify(headers, None, None);
    let with = |value: &str| {
        let mut headers = HeaderMap::new();
        headers.insert(
            http::header::AUTHORIZATION,
            HeaderValue::from_str(value).expect("a header"),
        );
        identify(&headers).is_ok()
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
    assert!(identify(&HeaderMap::new()).is_err());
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
        Credentials::default(),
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

/// A config's credentials with named tokens, each in a file of its own.
fn named_tokens(tokens: &[(&str, &str, &str)], extra: &str) -> (Credentials, tempfile::TempDir) {
    let folder = tempfile::tempdir().expect("a folder");
    let mut auth = String::from(extra);
    for (name, role, secret) in tokens {
        let path = folder.path().join(name);
        std::fs::write(&path, format!("{secret}\n")).expect("a token file");
        auth.push_str(&format!(
            "\n[[auth.tokens]]\nname = \"{name}\"\nrole = \"{role}\"\ntoken_file = \"{}\"\n",
            path.display()
        ));
    }
    (credentials(&auth), folder)
}

fn bearer(token: &str) -> HeaderMap {
    let mut headers = HeaderMap::new();
    headers.insert(
        http::header::AUTHORIZATION,
        HeaderValue::from_str(&format!("Bearer {token}")).expect("a header"),
    );
    headers
}

#[test]
fn each_named_token_brings_its_role_and_a_wrong_one_is_refused() {
    let (credentials, _folder) = named_tokens(
        &[
            ("hmi", "operator", "op-secret"),
            ("qe", "engineer", "eng-secret"),
        ],
        "token = \"admin-secret\"",
    );
    let remote = Some("10.0.0.7".parse().expect("an address"));
    let caller = |token: &str| credentials.identify(&bearer(token), remote, None);
    let expect = |token: &str, who: &str, role: Role| {
        let caller = caller(token).expect("known");
        assert_eq!((caller.who.as_str(), caller.role), (who, role));
    };
    expect("op-secret", "token:hmi", Role::Operator);
    expect("eng-secret", "token:qe", Role::Engineer);
    expect("admin-secret", "token:default", Role::Admin);
    for refused in ["op-secre", "op-secret2", ""] {
        assert!(
            matches!(caller(refused), Err(ServiceError::Unauthenticated)),
            "{refused}"
        );
    }
    // Once a token exists, a caller without one is refused on loopback too.
    let loopback = Some("127.0.0.1".parse().expect("an address"));
    assert!(matches!(
        credentials.identify(&HeaderMap::new(), loopback, None),
        Err(ServiceError::Unauthenticated)
    ));
}

#[test]
fn without_credentials_loopback_is_admin_and_other_machines_are_anonymous() {
    let open = credentials("allow_unauthenticated = true\nanonymous_role = \"viewer\"");
    let loopback = open
        .identify(&HeaderMap::new(), Some("::1".parse().unwrap()), None)
        .expect("let in");
    assert_eq!(loopback.role, Role::Admin);
    let remote = open
        .identify(
            &HeaderMap::new(),
            Some("192.168.0.7".parse().unwrap()),
            None,
        )
        .expect("let in");
    assert_eq!(
        (remote.who.as_str(), remote.role),
        ("anonymous@192.168.0.7", Role::Viewer)
    );
    // A token sent where none is configured is nobody's, and changes nothing.
    let sent = open
        .identify(&bearer("stale"), Some("::1".parse().unwrap()), None)
        .expect("let in");
    assert_eq!(sent.role, Role::Admin);
}

#[test]
fn a_certificate_identity_brings_its_role_and_an_unknown_certificate_needs_a_token() {
    let folder = tempfile::tempdir().expect("a folder");
    let ca = folder.path().join("ca.pem");
    std::fs::write(&ca, "").expect("a file");
    let config: crate::config::Config = toml::from_str(&format!(
        "[[auth.identities]]\nname = \"robot.cell\"\nrole = \"operator\"\n\
         [tls]\ncert_path = \"c\"\nkey_path = \"k\"\nclient_ca_path = \"{}\"\n",
        ca.display()
    ))
    .expect("a config");
    config.validate().expect("valid");
    let credentials = Credentials::from_config(&config).expect("credentials");
    let certificate = |name: &str| {
        let mut params = rcgen::CertificateParams::new(vec![name.to_owned()]).unwrap();
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, name);
        let key = rcgen::KeyPair::generate().unwrap();
        params.self_signed(&key).unwrap().der().to_vec()
    };
    let robot = credentials
        .identify(&HeaderMap::new(), None, Some(&certificate("robot.cell")))
        .expect("known");
    assert_eq!(
        (robot.who.as_str(), robot.role),
        ("certificate:robot.cell", Role::Operator)
    );
    assert!(matches!(
        credentials.identify(&HeaderMap::new(), None, Some(&certificate("hmi.cell"))),
        Err(ServiceError::Unauthenticated)
    ));
}

#[test]
fn opcua_users_have_their_roles_and_anonymous_sessions_the_anonymous_one() {
    let folder = tempfile::tempdir().expect("a folder");
    let password = folder.path().join("password");
    std::fs::write(&password, "pw").expect("a file");
    let config: crate::config::Config = toml::from_str(&format!(
        "[auth]\ntoken = \"t\"\nanonymous_role = \"viewer\"\n\
         [[opcua.users]]\nname = \"plc\"\npassword_file = \"{0}\"\n\
         [[opcua.users]]\nname = \"qe\"\nrole = \"engineer\"\npassword_file = \"{0}\"\n",
        password.display()
    ))
    .expect("a config");
    let credentials = Credentials::from_config(&config).expect("credentials");
    let caller = |id: &str| {
        let caller = credentials.opcua_caller(id);
        (caller.who, caller.role)
    };
    assert_eq!(
        caller(&opcua_user_token_id(0)),
        ("opcua:plc".into(), Role::Operator)
    );
    assert_eq!(
        caller(&opcua_user_token_id(1)),
        ("opcua:qe".into(), Role::Engineer)
    );
    assert_eq!(
        caller(opcua::server::ANONYMOUS_USER_TOKEN_ID),
        ("opcua:anonymous".into(), Role::Viewer)
    );
    assert_eq!(caller(&opcua_user_token_id(7)).1, Role::Viewer);
}

#[test]
fn a_role_below_the_tables_refuses_with_permission_denied_and_says_what_is_needed() {
    let gate = Gate::new(
        Credentials::default(),
        &limits(1),
        Metrics::new().expect("metrics"),
    );
    let viewer = Caller {
        who: "token:board".into(),
        role: Role::Viewer,
        reason: String::new(),
    };
    gate.permit(&viewer, "ListTasks")
        .expect("a viewer reads tasks");
    let refused = gate.permit(&viewer, "PutTask").expect_err("not a viewer's");
    assert_eq!(refused.code(), crate::error::ErrorCode::PermissionDenied);
    let message = refused.public_message();
    assert!(
        message.contains("PutTask needs the engineer role")
            && message.contains("token:board has viewer"),
        "{message}"
    );
    let engineer = Caller {
        role: Role::Engineer,
        ..viewer
    };
    gate.permit(&engineer, "ActivateTask")
        .expect("an engineer's");
    assert!(gate.permit(&engineer, "DeleteTask").is_err());
    let text = gate.metrics.render().expect("the exposition");
    assert!(
        text.contains("rovis_permission_denied_total{operation=\"DeleteTask\"} 1"),
        "{text}"
    );
}

#[test]
fn the_role_table_covers_every_method_route_and_opcua_method() {
    for path in contract::contract_methods() {
        assert!(
            roles::required(roles::grpc_operation(path)).is_some(),
            "{path} has no role"
        );
    }
    for operation in crate::http::route_accesses() {
        if let crate::http::Access::As(name) = operation {
            assert!(roles::required(name).is_some(), "route names {name}");
        }
    }
    for method in crate::opcua::method_names() {
        assert!(roles::required(method).is_some(), "OPC UA {method}");
    }
    let mut names: Vec<_> = roles::TABLE.iter().map(|(name, _)| *name).collect();
    names.sort_unstable();
    names.dedup();
    assert_eq!(names.len(), roles::TABLE.len(), "a name twice");
}

#[test]
fn security_md_shows_the_role_table_as_it_is() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../SECURITY.md"))
        .expect("SECURITY.md");
    for role in Role::ALL {
        let listed: Vec<&str> = roles::TABLE
            .iter()
            .filter(|(_, needed)| *needed == role)
            .map(|(name, _)| *name)
            .collect();
        let line = format!("| {role} | {} |", listed.join(", "));
        assert!(text.contains(&line), "SECURITY.md lacks the line\n{line}");
    }
}

#[test]
fn a_reason_is_percent_decoded_and_a_bad_one_refused() {
    let with = |value: &[u8]| {
        let mut headers = HeaderMap::new();
        headers.insert(
            REASON_HEADER,
            HeaderValue::from_bytes(value).expect("a header"),
        );
        Caller::server().with_reason(&headers)
    };
    assert_eq!(
        with(b"Toleranz%20ge%C3%A4ndert ").unwrap().reason,
        "Toleranz ge\u{e4}ndert"
    );
    assert_eq!(with(b"ticket 42").unwrap().reason, "ticket 42");
    for bad in [
        &b"%zz"[..],
        b"%C3",
        b"%0Aline",
        b"%+f",
        "x".repeat(MAX_REASON_CHARS + 1).as_bytes(),
    ] {
        let error = with(bad).expect_err("refused");
        assert_eq!(error.code(), crate::error::ErrorCode::InvalidArgument);
    }
    assert_eq!(
        Caller::server()
            .with_reason(&HeaderMap::new())
            .unwrap()
            .reason,
        ""
    );
}
