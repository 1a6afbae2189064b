//! Bearer tokens, TLS (client certificates, reload on SIGHUP) and load shedding.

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

/// A test CA and certificates it signs, as PEM files in a folder of their own.
pub(super) struct Pki {
    folder: tempfile::TempDir,
    ca: rcgen::CertifiedIssuer<'static, rcgen::KeyPair>,
}

impl Pki {
    pub(super) fn new() -> Self {
        let mut params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, "rovis test CA");
        let ca = rcgen::CertifiedIssuer::self_signed(params, rcgen::KeyPair::generate().unwrap())
            .unwrap();
        let folder = tempfile::tempdir().unwrap();
        std::fs::write(folder.path().join("ca.pem"), ca.pem()).unwrap();
        Self { folder, ca }
    }

    pub(super) fn ca_path(&self) -> std::path::PathBuf {
        self.folder.path().join("ca.pem")
    }

    /// A certificate for `name` (a DNS name for a server, a common name for a client) signed by
    /// the CA, written to `{file}.pem` and `{file}.key`: their paths and the DER certificate.
    fn issue(
        &self,
        file: &str,
        name: &str,
        usage: rcgen::ExtendedKeyUsagePurpose,
    ) -> (std::path::PathBuf, std::path::PathBuf, Vec<u8>) {
        let mut params = rcgen::CertificateParams::new(vec![name.to_owned()]).unwrap();
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, name);
        params.extended_key_usages = vec![usage];
        let key = rcgen::KeyPair::generate().unwrap();
        let cert = params.signed_by(&key, &self.ca).unwrap();
        let (cert_path, key_path) = (
            self.folder.path().join(format!("{file}.pem")),
            self.folder.path().join(format!("{file}.key")),
        );
        std::fs::write(&cert_path, cert.pem()).unwrap();
        std::fs::write(&key_path, key.serialize_pem()).unwrap();
        (cert_path, key_path, cert.der().to_vec())
    }

    pub(super) fn server(&self, file: &str) -> (std::path::PathBuf, std::path::PathBuf, Vec<u8>) {
        self.issue(
            file,
            "localhost",
            rcgen::ExtendedKeyUsagePurpose::ServerAuth,
        )
    }

    pub(super) fn client(&self, file: &str) -> (std::path::PathBuf, std::path::PathBuf) {
        let (cert, key, _) = self.issue(file, file, rcgen::ExtendedKeyUsagePurpose::ClientAuth);
        (cert, key)
    }

    /// An HTTPS client trusting the CA, with `identity` (certificate, key) when given; it
    /// keeps each connection's TLS details so a test can see the server's certificate.
    fn https(
        &self,
        identity: Option<&(std::path::PathBuf, std::path::PathBuf)>,
    ) -> reqwest::Client {
        let ca = std::fs::read(self.ca_path()).unwrap();
        let mut builder = reqwest::Client::builder()
            .add_root_certificate(reqwest::Certificate::from_pem(&ca).unwrap())
            .tls_info(true)
            .timeout(Duration::from_secs(30));
        if let Some((cert, key)) = identity {
            let mut pem = std::fs::read(cert).unwrap();
            pem.extend(std::fs::read(key).unwrap());
            builder = builder.identity(reqwest::Identity::from_pem(&pem).unwrap());
        }
        builder.build().unwrap()
    }
}

fn port(url: &str) -> &str {
    url.rsplit(':').next().unwrap()
}

/// Whether a gRPC client with these options gets an answer (a refused handshake may fail the
/// connect or the first call).
async fn grpc_answers(options: ClientOptions) -> bool {
    match rovis_client::RovisClient::connect(options).await {
        Ok(client) => client.list_cameras().await.is_ok(),
        Err(_) => false,
    }
}

#[tokio::test]
async fn with_a_client_ca_only_clients_with_its_certificates_get_through() {
    let pki = Pki::new();
    let (cert, key, _) = pki.server("server");
    let robot = pki.client("robot");
    let outsider = Pki::new();
    let stranger = outsider.client("stranger");
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.tls.cert_path = Some(cert);
    config.tls.key_path = Some(key);
    config.tls.client_ca_path = Some(pki.ca_path());
    let server = TestServer::start(config).await;
    let grpc = format!("https://localhost:{}", port(&server.grpc_url));
    let http = format!("https://localhost:{}/healthz", port(&server.http_url));
    let options = |identity: Option<&(std::path::PathBuf, std::path::PathBuf)>| ClientOptions {
        ca_certificate: Some(pki.ca_path()),
        client_certificate: identity.map(|(cert, key)| (cert.clone(), key.clone())),
        ..ClientOptions::new(&grpc)
    };

    assert!(grpc_answers(options(Some(&robot))).await);
    assert!(!grpc_answers(options(None)).await, "no client certificate");
    assert!(
        !grpc_answers(options(Some(&stranger))).await,
        "another CA's certificate"
    );

    let answered = pki.https(Some(&robot)).get(&http).send().await.unwrap();
    assert_eq!(answered.status(), 200);
    assert!(pki.https(None).get(&http).send().await.is_err());
    assert!(pki.https(Some(&stranger)).get(&http).send().await.is_err());
    server.stop().await;
}

/// The certificate a fresh HTTPS connection is served.
async fn served_certificate(pki: &Pki, url: &str) -> Vec<u8> {
    let response = pki.https(None).get(url).send().await.unwrap();
    response
        .extensions()
        .get::<reqwest::tls::TlsInfo>()
        .and_then(|info| info.peer_certificate())
        .expect("the server's certificate")
        .to_vec()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sighup_reloads_the_certificate_without_dropping_connections() {
    let pki = Pki::new();
    let (cert, key, first) = pki.server("server");
    let data = tempfile::tempdir().unwrap();
    let (cert_text, key_text) = (cert.display().to_string(), key.display().to_string());
    let (mut server, grpc, http) = rovis_e2e::spawn_rovisd_with_env(
        &[
            "--grpc-addr",
            "127.0.0.1:0",
            "--http-addr",
            "127.0.0.1:0",
            "--data-dir",
            data.path().to_str().unwrap(),
        ],
        &[
            ("ROVIS_TLS__CERT_PATH", cert_text.as_str()),
            ("ROVIS_TLS__KEY_PATH", key_text.as_str()),
            ("ROVIS_LOG__FILTER", "warn"),
        ],
        std::process::Stdio::null(),
    );
    let healthz = format!("https://localhost:{}/healthz", port(&http));
    assert_eq!(served_certificate(&pki, &healthz).await, first);
    let connected = rovis_client::RovisClient::connect(ClientOptions {
        ca_certificate: Some(pki.ca_path()),
        ..ClientOptions::new(format!("https://localhost:{}", port(&grpc)))
    })
    .await
    .unwrap();
    assert!(connected.list_cameras().await.is_ok());
    let hangup = || {
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(server.id() as i32),
            nix::sys::signal::Signal::SIGHUP,
        )
        .unwrap();
    };

    let metrics = format!("https://localhost:{}/metrics", port(&http));
    let reloads = |result: &'static str| {
        let (pki, metrics) = (&pki, &metrics);
        async move {
            let text = pki
                .https(None)
                .get(metrics)
                .send()
                .await
                .unwrap()
                .text()
                .await
                .unwrap();
            text.contains(&format!("rovis_tls_reloads_total{{result=\"{result}\"}} 1"))
        }
    };

    // A broken certificate file: the reload fails and the one in force stays.
    std::fs::write(&cert, "not a certificate").unwrap();
    hangup();
    wait_until("the failed reload to be counted", || reloads("failed")).await;
    assert_eq!(served_certificate(&pki, &healthz).await, first);

    // The renewed certificate, written where the old one was.
    let (renewed_cert, renewed_key, renewed) = pki.server("renewed");
    std::fs::copy(&renewed_cert, &cert).unwrap();
    std::fs::copy(&renewed_key, &key).unwrap();
    hangup();
    wait_until("the renewed certificate to be served", || async {
        served_certificate(&pki, &healthz).await == renewed
    })
    .await;
    assert!(reloads("ok").await);
    // The connection made before the reload goes on.
    assert!(connected.list_cameras().await.is_ok());
    server.kill().unwrap();
    server.wait().unwrap();
}
