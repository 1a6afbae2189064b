//! A typed async client for rovisd.
//!
//! ```no_run
//! # async fn example() -> Result<(), rovis_client::ClientError> {
//! let client = rovis_client::RovisClient::connect(rovis_client::ClientOptions::new("http://127.0.0.1:50051")).await?;
//! for camera in client.list_cameras().await?.cameras {
//!     println!("{} ({}x{})", camera.id, camera.width, camera.height);
//! }
//! # Ok(()) }
//! ```
//!
//! Every call carries the bearer token (when given) and the deadline as `grpc-timeout`;
//! server errors come back as [`ClientError::Status`] with any field violations decoded.

use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

use tonic::Request;
use tonic::metadata::MetadataValue;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint, Identity};
use tonic_types::StatusExt;

pub use rovis_proto::rovis::v1 as proto;

#[macro_use]
mod rpcs;

mod audit;
mod cameras;
mod containers;
mod inspection;
mod scene;
mod simulation;
mod vision;

/// Default server, as documented for `--server` and ROVIS_SERVER.
pub const DEFAULT_SERVER: &str = "http://127.0.0.1:50051";
/// Matches the server's default message limit: a raw 14 MP frame fits.
const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;

/// How to reach a server.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    /// `http://host:port` or `https://host:port`.
    pub server: String,
    pub token: Option<String>,
    /// PEM CA certificate to trust for `https` (the system's web roots are trusted too).
    pub ca_certificate: Option<PathBuf>,
    /// This client's PEM certificate and key, for a server that requires client certificates
    /// (rovisd's `tls.client_ca_path`).
    pub client_certificate: Option<(PathBuf, PathBuf)>,
    /// Deadline of each call.
    pub timeout: Duration,
    /// The local address to connect from; `None` lets the system choose. A server that gives
    /// some clients priority (rovisd's `server.priority_clients`) knows them by this address.
    pub local_address: Option<std::net::IpAddr>,
    /// Why the calls of this connection change what they change: sent as `x-rovis-reason`
    /// and kept in the server's audit trail with each change.
    pub reason: Option<String>,
}

impl ClientOptions {
    pub fn new(server: impl Into<String>) -> Self {
        Self {
            server: server.into(),
            token: None,
            ca_certificate: None,
            client_certificate: None,
            timeout: Duration::from_secs(30),
            local_address: None,
            reason: None,
        }
    }
}

/// One field a server refused, from `google.rpc.BadRequest`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldViolation {
    pub field: String,
    pub description: String,
}

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("invalid server address '{server}': {reason}")]
    InvalidServer { server: String, reason: String },
    #[error(
        "cannot connect to {server}: {reason}. Is rovisd running there? (set --server or ROVIS_SERVER)"
    )]
    Connect { server: String, reason: String },
    #[error("{}", describe_status(*code, message, violations))]
    Status {
        code: tonic::Code,
        message: String,
        violations: Vec<FieldViolation>,
    },
    #[error("{0}")]
    Local(String),
}

fn describe_status(code: tonic::Code, message: &str, violations: &[FieldViolation]) -> String {
    let name = format!("{code:?}");
    let mut text = format!("{}: {message}", screaming_snake(&name));
    if code == tonic::Code::Unavailable && message.contains("transport") {
        text.push_str(" (is rovisd running?)");
    }
    if !violations.is_empty()
        && !violations
            .iter()
            .all(|violation| message.contains(&violation.description))
    {
        let details: Vec<String> = violations
            .iter()
            .map(|violation| format!("{}: {}", violation.field, violation.description))
            .collect();
        text.push_str(&format!(" [{}]", details.join("; ")));
    }
    text
}

/// "InvalidArgument" -> "INVALID_ARGUMENT", the names gRPC tools print.
fn screaming_snake(camel: &str) -> String {
    let mut out = String::new();
    for (index, character) in camel.chars().enumerate() {
        if character.is_uppercase() && index > 0 {
            out.push('_');
        }
        out.push(character.to_ascii_uppercase());
    }
    out
}

impl From<tonic::Status> for ClientError {
    fn from(status: tonic::Status) -> Self {
        let violations = status
            .get_details_bad_request()
            .map(|bad_request| {
                bad_request
                    .field_violations
                    .into_iter()
                    .map(|violation| FieldViolation {
                        field: violation.field,
                        description: violation.description,
                    })
                    .collect()
            })
            .unwrap_or_default();
        Self::Status {
            code: status.code(),
            message: status.message().to_owned(),
            violations,
        }
    }
}

impl ClientError {
    /// The gRPC code of a server error.
    pub fn code(&self) -> Option<tonic::Code> {
        match self {
            ClientError::Status { code, .. } => Some(*code),
            _ => None,
        }
    }
}

/// A connection to one rovisd. Cheap to clone; calls may run concurrently.
#[derive(Clone)]
pub struct RovisClient {
    channel: Channel,
    token: Option<MetadataValue<tonic::metadata::Ascii>>,
    reason: Option<MetadataValue<tonic::metadata::Ascii>>,
    timeout: Duration,
}

impl fmt::Debug for RovisClient {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        formatter
            .debug_struct("RovisClient")
            .field("timeout", &self.timeout)
            .field("token", &self.token.is_some())
            .finish()
    }
}

impl RovisClient {
    /// Connects (and fails fast if the server cannot be reached).
    pub async fn connect(options: ClientOptions) -> Result<Self, ClientError> {
        let invalid = |reason: String| ClientError::InvalidServer {
            server: options.server.clone(),
            reason,
        };
        let mut endpoint = Endpoint::from_shared(options.server.clone())
            .map_err(|error| invalid(error.to_string()))?
            .connect_timeout(Duration::from_secs(5))
            .timeout(options.timeout)
            .local_address(options.local_address);
        if options.server.starts_with("https://") {
            let mut tls = ClientTlsConfig::new().with_webpki_roots();
            if let Some(path) = &options.ca_certificate {
                let pem = std::fs::read(path).map_err(|error| {
                    ClientError::Local(format!(
                        "cannot read CA certificate {}: {error}",
                        path.display()
                    ))
                })?;
                tls = tls.ca_certificate(Certificate::from_pem(pem));
            }
            if let Some((cert, key)) = &options.client_certificate {
                let read = |path: &PathBuf, what: &str| {
                    std::fs::read(path).map_err(|error| {
                        ClientError::Local(format!(
                            "cannot read the client {what} {}: {error}",
                            path.display()
                        ))
                    })
                };
                tls = tls.identity(Identity::from_pem(
                    read(cert, "certificate")?,
                    read(key, "key")?,
                ));
            }
            endpoint = endpoint
                .tls_config(tls)
                .map_err(|error| invalid(error.to_string()))?;
        }
        let channel = endpoint
            .connect()
            .await
            .map_err(|error| ClientError::Connect {
                server: options.server.clone(),
                reason: source_chain(&error),
            })?;
        let token = options
            .token
            .as_deref()
            .map(|token| format!("Bearer {token}").parse())
            .transpose()
            .map_err(|_| {
                ClientError::Local("the token has characters that cannot go in a header".into())
            })?;
        let reason = options
            .reason
            .as_deref()
            .map(|reason| percent_encoded(reason).parse())
            .transpose()
            .map_err(|_| ClientError::Local("the reason cannot go in a header".into()))?;
        Ok(Self {
            channel,
            token,
            reason,
            timeout: options.timeout,
        })
    }

    fn request<T>(&self, message: T) -> Request<T> {
        let mut request = Request::new(message);
        request.set_timeout(self.timeout);
        if let Some(token) = &self.token {
            request
                .metadata_mut()
                .insert("authorization", token.clone());
        }
        if let Some(reason) = &self.reason {
            request.metadata_mut().insert(REASON_KEY, reason.clone());
        }
        request
    }
}

/// The metadata key of a change's reason.
const REASON_KEY: &str = "x-rovis-reason";

/// `text` with `%`, controls and every non-ASCII byte as `%XX`: what a header can carry and
/// the server decodes back to the same UTF-8.
fn percent_encoded(text: &str) -> String {
    let mut encoded = String::with_capacity(text.len());
    for byte in text.bytes() {
        if byte.is_ascii_graphic() && byte != b'%' || byte == b' ' {
            encoded.push(char::from(byte));
        } else {
            encoded.push_str(&format!("%{byte:02X}"));
        }
    }
    encoded
}

/// An error and its causes on one line: transport errors hide the useful part in the source.
fn source_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_print_like_grpc_tools_with_violations() {
        let error = ClientError::Status {
            code: tonic::Code::InvalidArgument,
            message: "invalid request".into(),
            violations: vec![FieldViolation {
                field: "pose.pan_deg".into(),
                description: "out of range".into(),
            }],
        };
        assert_eq!(
            error.to_string(),
            "INVALID_ARGUMENT: invalid request [pose.pan_deg: out of range]"
        );
    }
}
