//! `[server]` and `[tls]`: where rovisd listens, its limits, how its connections are secured.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid};

/// A 14 MP frame (4608x3288, 3 bytes per pixel) is 45.5 MB; the default message limit fits it
/// with room for encoding overhead and a second eye's metadata.
pub const DEFAULT_MAX_MESSAGE_BYTES: u32 = 64 * 1024 * 1024;
/// The smallest message limit that still carries a 14 MP raw frame.
const MIN_MAX_MESSAGE_BYTES: u32 = 4608 * 3288 * 3 + 64 * 1024;

/// Default requests in flight per core.
const REQUESTS_PER_CORE: u32 = 4;

/// The cores this process may use.
fn cores() -> u32 {
    std::thread::available_parallelism().map_or(2, |count| count.get() as u32)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerConfig {
    /// gRPC listen address; port 0 picks a free port (the bound address is logged).
    pub grpc_addr: SocketAddr,
    /// HTTP listen address (health, metrics, JSON, debug).
    pub http_addr: SocketAddr,
    /// Requests in flight at once over gRPC and HTTP together; more are refused at once with
    /// RESOURCE_EXHAUSTED / HTTP 503 rather than queued. Health checks are never refused. The
    /// default is 4 per core: enough to keep every CPU worker busy with requests waiting their
    /// turn, few enough that an admitted request waits for about three others per worker
    /// (measured with rovis-load: 8 per core kept 16 clients' p99 above 1.5 x (16 / cores) x
    /// the one-client p50; 4 per core brings it within).
    pub max_concurrent_requests: u32,
    /// Addresses of the clients whose calls come first, typically the robot controller and the
    /// cell's PLC: they are admitted under `max_priority_requests` of their own (never taken by
    /// other clients) and their CPU work is served before anyone else's, so HMIs and
    /// dashboards saturating the server do not delay the robot. Empty: every client is equal.
    pub priority_clients: Vec<IpAddr>,
    /// Names of clients that are priority clients like `priority_clients`, wherever they
    /// connect from: a client (gRPC or HTTP) whose certificate, verified against
    /// `tls.client_ca_path`, carries one of them as a DNS name in its subjectAltName or as its
    /// subject's common name. An address can be shared or spoofed on a cell network; a certificate cannot be
    /// presented without its key.
    pub priority_identities: Vec<String>,
    /// Requests in flight at once from priority clients.
    pub max_priority_requests: u32,
    /// Server streams open at once (StreamFrames, tracking, monitors, centring, calibration,
    /// and their HTTP event-stream twins); each holds its slot until it ends, and one more is
    /// refused with RESOURCE_EXHAUSTED / HTTP 503. The live view has its own viewer limit.
    pub max_streams: u32,
    /// Server streams and live-view viewers one client (by address) may hold at once, so that
    /// one client cannot take every slot and lock the others (the operator's HMI) out.
    pub max_streams_per_client: u32,
    /// Largest gRPC message accepted or sent, in bytes.
    pub max_message_bytes: u32,
    /// Upper bound on any request's duration; a client's shorter grpc-timeout wins.
    pub request_timeout_ms: u64,
    /// Connections each listener (gRPC, HTTP) holds open at most; more are closed as soon as
    /// they are accepted.
    pub max_connections: u32,
    /// Connections one client address may hold open on each listener, below
    /// `max_connections` so that one address cannot take every one (the robot and the health
    /// checks still get in).
    pub max_connections_per_client: u32,
    /// How long an HTTP/1 connection may take to send a request's headers, and may stay idle
    /// between requests, before it is closed. 60 s, as nginx's `client_header_timeout`: a
    /// shorter idle time makes the server close keep-alive connections a browser is about to
    /// reuse, and a request sent into that race fails (the per-client cap bounds what silent
    /// connections can hold meanwhile).
    pub header_read_timeout_ms: u64,
    /// How long a frame request waits for a camera that has not delivered a frame yet.
    pub frame_wait_ms: u64,
    /// Threads for CPU-heavy work (encoding, vision); 0 means one per core.
    pub cpu_workers: u32,
    /// Threads OpenCV may use inside one CPU job. 1 (the default): each job's OpenCV calls run
    /// on its worker alone, since the workers already keep every core busy under load and
    /// OpenCV's own threads would only compete with them. 0: as many as OpenCV likes (all
    /// cores), which shortens a lone client's 14 MP inspection but costs throughput under load.
    pub opencv_threads: u32,
    /// Serves the simulation controls and ground truth (SimulationService, /v1/debug/...).
    pub debug_endpoints: bool,
    /// Host names (without port) browsers may reach the HTTP API by, besides the loopback
    /// names and the listen address itself. Checked against `Host` and `Origin` while no token
    /// is configured, and always once this list is not empty: a web page the operator visits
    /// cannot drive the cell by DNS rebinding or a cross-site form.
    pub allowed_hosts: Vec<String>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            grpc_addr: SocketAddr::from(([127, 0, 0, 1], 50051)),
            http_addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            max_concurrent_requests: REQUESTS_PER_CORE * cores(),
            priority_clients: Vec::new(),
            priority_identities: Vec::new(),
            max_priority_requests: 2 * cores(),
            max_streams: 32,
            max_streams_per_client: 16,
            max_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
            request_timeout_ms: 30_000,
            max_connections: 1024,
            max_connections_per_client: 256,
            header_read_timeout_ms: 60_000,
            frame_wait_ms: 2_000,
            cpu_workers: 0,
            opencv_threads: 1,
            debug_endpoints: true,
            allowed_hosts: Vec::new(),
        }
    }
}

impl ServerConfig {
    /// Limits that a server could not run with.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        let server = self;
        for (name, limit) in [
            (
                "server.max_concurrent_requests",
                server.max_concurrent_requests,
            ),
            ("server.max_priority_requests", server.max_priority_requests),
            ("server.max_streams", server.max_streams),
            (
                "server.max_streams_per_client",
                server.max_streams_per_client,
            ),
            ("server.max_connections", server.max_connections),
            (
                "server.max_connections_per_client",
                server.max_connections_per_client,
            ),
        ] {
            if limit == 0 {
                return Err(invalid(name, "must be at least 1"));
            }
        }
        if server.max_connections_per_client > server.max_connections {
            return Err(invalid(
                "server.max_connections_per_client",
                format!(
                    "{} is more than server.max_connections ({})",
                    server.max_connections_per_client, server.max_connections
                ),
            ));
        }
        if !(100..=600_000).contains(&server.header_read_timeout_ms) {
            return Err(invalid(
                "server.header_read_timeout_ms",
                format!("{} is not in 100..600000", server.header_read_timeout_ms),
            ));
        }
        if server.max_message_bytes < MIN_MAX_MESSAGE_BYTES {
            return Err(invalid(
                "server.max_message_bytes",
                format!(
                    "{} is too small for a 14 MP frame; use at least {MIN_MAX_MESSAGE_BYTES}",
                    server.max_message_bytes
                ),
            ));
        }
        if server.request_timeout_ms == 0 || server.frame_wait_ms == 0 {
            return Err(invalid(
                "server.request_timeout_ms / frame_wait_ms",
                "must be positive",
            ));
        }
        if server.grpc_addr == server.http_addr && server.grpc_addr.port() != 0 {
            return Err(invalid(
                "server.http_addr",
                "must differ from server.grpc_addr",
            ));
        }
        Ok(())
    }
}

/// TLS for both listeners, on when a certificate is configured.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TlsConfig {
    /// PEM certificate chain.
    pub cert_path: Option<PathBuf>,
    /// PEM private key.
    pub key_path: Option<PathBuf>,
    /// PEM CA certificate(s): when set, clients must show a certificate one of them signed
    /// (mutual TLS), on both listeners.
    pub client_ca_path: Option<PathBuf>,
    /// PEM certificate revocation list(s) of the client CA(s): a client certificate one of
    /// them revokes is refused in the handshake. Every CA in a client's chain needs its CRL
    /// here, since a certificate whose status no CRL gives is refused too. Reloaded with the
    /// certificate on SIGHUP, so a revocation takes effect without a restart.
    pub client_crl_path: Option<PathBuf>,
}

impl TlsConfig {
    /// A certificate comes with its key.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        match (&self.cert_path, &self.key_path) {
            (Some(_), None) => {
                return Err(invalid("tls.key_path", "is required with tls.cert_path"));
            }
            (None, Some(_)) => {
                return Err(invalid("tls.cert_path", "is required with tls.key_path"));
            }
            _ => {}
        }
        if self.client_ca_path.is_some() && self.cert_path.is_none() {
            return Err(invalid(
                "tls.client_ca_path",
                "needs TLS: set tls.cert_path and tls.key_path too",
            ));
        }
        if self.client_crl_path.is_some() && self.client_ca_path.is_none() {
            return Err(invalid(
                "tls.client_crl_path",
                "revokes client certificates, which only tls.client_ca_path asks for: set it too",
            ));
        }
        Ok(())
    }

    /// Identities are read from client certificates, which only a client CA makes clients show.
    pub(super) fn validate_identities(&self, server: &ServerConfig) -> Result<(), ConfigError> {
        if let Some(blank) = server
            .priority_identities
            .iter()
            .find(|identity| identity.trim().is_empty())
        {
            return Err(invalid(
                "server.priority_identities",
                format!("{blank:?} is blank: give the name the robot's certificate carries"),
            ));
        }
        if !server.priority_identities.is_empty() && self.client_ca_path.is_none() {
            return Err(invalid(
                "server.priority_identities",
                "needs client certificates: set tls.client_ca_path (with tls.cert_path and \
                 tls.key_path), or name the robot by address in server.priority_clients",
            ));
        }
        Ok(())
    }
}
