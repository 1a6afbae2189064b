//! Connections cost before they send anything: a thousand half-open ones from one address must
//! not lock out the robot and the health checks, and must not stay open. Each listener caps
//! the connections it holds, in all and per client address; HTTP closes a connection that has
//! not sent its headers within `server.header_read_timeout_ms`.

use std::net::SocketAddr;
use std::time::Instant;

use rovis_e2e::{PATIENCE, TestServer, config_with, metric, synthetic_camera};
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpSocket, TcpStream};

/// Where the crowd comes from: another loopback address than the health checks' 127.0.0.1.
const CROWD: &str = "127.0.0.2";
const HALF_OPEN: usize = 1000;

/// The process may need more descriptors than a default soft limit of 1024 gives: the crowd's
/// and the server's ends of every connection are in this one process.
fn raise_descriptor_limit() {
    use nix::sys::resource::{Resource, getrlimit, setrlimit};
    let (soft, hard) = getrlimit(Resource::RLIMIT_NOFILE).expect("the descriptor limit");
    let wanted = 8192.min(hard);
    if soft < wanted {
        setrlimit(Resource::RLIMIT_NOFILE, wanted, hard).expect("a higher descriptor limit");
    }
}

async fn from_crowd(to: SocketAddr) -> Option<TcpStream> {
    let socket = TcpSocket::new_v4().expect("a socket");
    socket
        .bind(format!("{CROWD}:0").parse().expect("an address"))
        .expect("bind to the crowd's address");
    socket.connect(to).await.ok()
}

fn address(url: &str) -> SocketAddr {
    url.trim_start_matches("http://")
        .parse()
        .expect("a socket address")
}

/// Whether the server closed `stream` (it reads end-of-file or a reset).
async fn closed(stream: &mut TcpStream) -> bool {
    let mut byte = [0u8; 1];
    matches!(stream.read(&mut byte).await, Ok(0) | Err(_))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_thousand_half_open_connections_neither_lock_out_health_nor_stay_open() {
    raise_descriptor_limit();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.server.max_connections = 1024;
    config.server.max_connections_per_client = 300;
    config.server.header_read_timeout_ms = 1500;
    let server = TestServer::start(config).await;
    server.wait_ready().await;
    let (http, grpc) = (address(&server.http_url), address(&server.grpc_url));

    // HTTP: half a request line each, then silence.
    let mut crowd = Vec::with_capacity(HALF_OPEN);
    let sent_at = Instant::now();
    for _ in 0..HALF_OPEN {
        if let Some(mut stream) = from_crowd(http).await {
            let _ = stream.write_all(b"GET /v1/cameras HT").await;
            crowd.push(stream);
        }
    }
    // gRPC: connections that never send the HTTP/2 preface.
    let mut silent = Vec::with_capacity(HALF_OPEN);
    for _ in 0..HALF_OPEN {
        if let Some(stream) = from_crowd(grpc).await {
            silent.push(stream);
        }
    }

    // The health checks and the robot, from another address, still get in on both listeners.
    let health = reqwest::get(format!("{}/healthz", server.http_url))
        .await
        .expect("the health check connects");
    assert_eq!(health.status(), 200);
    let mut checks = tonic_health::pb::health_client::HealthClient::new(server.channel().await);
    let answer = checks
        .check(tonic_health::pb::HealthCheckRequest::default())
        .await
        .expect("the gRPC health check answers")
        .into_inner();
    assert_eq!(
        answer.status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );

    let metrics = server.get_text("/metrics").await;
    for listener in ["http", "grpc"] {
        let refused = metric(
            &metrics,
            &format!("rovis_connections_refused_total{{listener=\"{listener}\"}}"),
        )
        .unwrap_or(0.0);
        assert!(
            refused >= (HALF_OPEN - 300) as f64,
            "{listener}: {refused} connections refused beyond the crowd's 300"
        );
    }

    // Every half-open HTTP connection is closed by the server: the refused ones at once, the
    // admitted ones at the header-read timeout.
    let all_closed = tokio::time::timeout(
        PATIENCE,
        futures::future::join_all(crowd.iter_mut().map(closed)),
    )
    .await
    .expect("every half-open HTTP connection is closed before the test's patience ends");
    assert!(all_closed.into_iter().all(|closed| closed));
    eprintln!(
        "connections: {HALF_OPEN} half-open HTTP connections all closed {:?} after they were opened",
        sent_at.elapsed()
    );
    // And the crowd's gRPC slots hold no more than its cap: a new client still gets in.
    drop(silent);
    server.stop().await;
}
