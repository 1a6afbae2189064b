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
    /// The serial number of each certificate issued, by file name, so that it can be revoked.
    serials: std::cell::RefCell<std::collections::BTreeMap<String, u64>>,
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
        Self {
            folder,
            ca,
            serials: Default::default(),
        }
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
        let serial = {
            let mut serials = self.serials.borrow_mut();
            let serial = serials.len() as u64 + 1;
            serials.insert(file.to_owned(), serial);
            serial
        };
        params.serial_number = Some(rcgen::SerialNumber::from(serial));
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

    /// Writes the CA's revocation list, revoking the certificates issued as `revoked` (file
    /// names), to `crl.pem`: its path.
    fn revocation_list(&self, revoked: &[&str]) -> std::path::PathBuf {
        let serials = self.serials.borrow();
        let params = rcgen::CertificateRevocationListParams {
            this_update: rcgen::date_time_ymd(2026, 1, 1),
            next_update: rcgen::date_time_ymd(2099, 1, 1),
            crl_number: rcgen::SerialNumber::from(serials.len() as u64),
            issuing_distribution_point: None,
            revoked_certs: revoked
                .iter()
                .map(|file| rcgen::RevokedCertParams {
                    serial_number: rcgen::SerialNumber::from(serials[*file]),
                    revocation_time: rcgen::date_time_ymd(2026, 1, 2),
                    reason_code: Some(rcgen::RevocationReason::KeyCompromise),
                    invalidity_date: None,
                })
                .collect(),
            key_identifier_method: rcgen::KeyIdMethod::Sha256,
        };
        let path = self.folder.path().join("crl.pem");
        std::fs::write(&path, params.signed_by(&self.ca).unwrap().pem().unwrap()).unwrap();
        path
    }

    pub(super) fn client(&self, file: &str) -> (std::path::PathBuf, std::path::PathBuf) {
        let (cert, key, _) = self.issue(file, file, rcgen::ExtendedKeyUsagePurpose::ClientAuth);
        (cert, key)
    }

    /// gRPC client options for `url` trusting the CA, with `identity` (certificate, key) when
    /// given: the gRPC twin of [`Pki::https`].
    pub(super) fn grpc(
        &self,
        url: &str,
        identity: Option<&(std::path::PathBuf, std::path::PathBuf)>,
    ) -> ClientOptions {
        ClientOptions {
            ca_certificate: Some(self.ca_path()),
            client_certificate: identity.cloned(),
            ..ClientOptions::new(url)
        }
    }

    /// An HTTPS client trusting the CA, with `identity` (certificate, key) when given; it
    /// keeps each connection's TLS details so a test can see the server's certificate.
    pub(super) fn https(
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

/// The port of a URL or `host:port` address.
pub(super) fn port(url: &str) -> &str {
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
    let options = |identity| pki.grpc(&grpc, identity);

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

/// The rovisd binary on free loopback ports with `data` as its data directory and the TLS
/// files named in `tls` (environment pairs), so that a test can send it SIGHUP: the child and
/// its gRPC and HTTP addresses.
fn spawn_rovisd_with_tls(
    data: &tempfile::TempDir,
    tls: &[(&str, &str)],
) -> (std::process::Child, String, String) {
    let environment: Vec<(&str, &str)> = tls
        .iter()
        .copied()
        .chain([("ROVIS_LOG__FILTER", "warn")])
        .collect();
    rovis_e2e::spawn_rovisd_with_env(
        &[
            "--grpc-addr",
            "127.0.0.1:0",
            "--http-addr",
            "127.0.0.1:0",
            "--data-dir",
            data.path().to_str().unwrap(),
        ],
        &environment,
        std::process::Stdio::null(),
    )
}

/// Sends rovisd SIGHUP: reload the TLS files.
fn hang_up(server: &std::process::Child) {
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(server.id() as i32),
        nix::sys::signal::Signal::SIGHUP,
    )
    .unwrap();
}

/// A certificate on the CA's revocation list is refused in the handshake, on both listeners; a
/// revocation added to the file takes effect at SIGHUP, without a restart.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn revoked_client_certificates_are_refused_and_a_new_revocation_needs_only_a_sighup() {
    let pki = Pki::new();
    let (cert, key, _) = pki.server("server");
    let (robot, hmi, lost) = (pki.client("robot"), pki.client("hmi"), pki.client("lost"));
    let crl = pki.revocation_list(&["lost"]);
    let data = tempfile::tempdir().unwrap();
    let paths = [&cert, &key, &pki.ca_path(), &crl].map(|path| path.display().to_string());
    let (mut server, grpc, http) = spawn_rovisd_with_tls(
        &data,
        &[
            ("ROVIS_TLS__CERT_PATH", paths[0].as_str()),
            ("ROVIS_TLS__KEY_PATH", paths[1].as_str()),
            ("ROVIS_TLS__CLIENT_CA_PATH", paths[2].as_str()),
            ("ROVIS_TLS__CLIENT_CRL_PATH", paths[3].as_str()),
        ],
    );
    let grpc = format!("https://localhost:{}", port(&grpc));
    let healthz = format!("https://localhost:{}/healthz", port(&http));
    let options = |identity| pki.grpc(&grpc, Some(identity));
    let https_answers = |identity| {
        let request = pki.https(Some(identity)).get(&healthz).send();
        async move { request.await.is_ok_and(|response| response.status() == 200) }
    };
    wait_until("rovisd to answer the robot", || {
        grpc_answers(options(&robot))
    })
    .await;
    assert!(grpc_answers(options(&hmi)).await);
    assert!(https_answers(&hmi).await);
    assert!(!grpc_answers(options(&lost)).await, "revoked: gRPC");
    assert!(!https_answers(&lost).await, "revoked: HTTP");

    pki.revocation_list(&["lost", "hmi"]);
    hang_up(&server);
    wait_until("the new revocation to take effect", || async {
        !grpc_answers(options(&hmi)).await
    })
    .await;
    assert!(!https_answers(&hmi).await);
    assert!(
        grpc_answers(options(&robot)).await,
        "the robot is not revoked"
    );
    assert!(https_answers(&robot).await);
    server.kill().unwrap();
    server.wait().unwrap();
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
    let (mut server, grpc, http) = spawn_rovisd_with_tls(
        &data,
        &[
            ("ROVIS_TLS__CERT_PATH", cert_text.as_str()),
            ("ROVIS_TLS__KEY_PATH", key_text.as_str()),
        ],
    );
    let healthz = format!("https://localhost:{}/healthz", port(&http));
    assert_eq!(served_certificate(&pki, &healthz).await, first);
    let connected = rovis_client::RovisClient::connect(
        pki.grpc(&format!("https://localhost:{}", port(&grpc)), None),
    )
    .await
    .unwrap();
    assert!(connected.list_cameras().await.is_ok());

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
    hang_up(&server);
    wait_until("the failed reload to be counted", || reloads("failed")).await;
    assert_eq!(served_certificate(&pki, &healthz).await, first);

    // The renewed certificate, written where the old one was.
    let (renewed_cert, renewed_key, renewed) = pki.server("renewed");
    std::fs::copy(&renewed_cert, &cert).unwrap();
    std::fs::copy(&renewed_key, &key).unwrap();
    hang_up(&server);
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
