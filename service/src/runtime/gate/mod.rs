//! What every request passes before a handler, for gRPC, HTTP and OPC UA alike: a request id
//! and tracing span, who the caller is (`callers`) and whether its role may call the operation
//! (`roles`), the global concurrency limit with load shedding, and per-method metrics.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::{Arc, Mutex, PoisonError};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use futures::future::BoxFuture;
use http::{HeaderMap, HeaderValue};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tracing::Instrument;

use crate::config::ServerConfig;
use crate::error::ServiceError;
use crate::runtime::contract;
use crate::runtime::cpu::{Class, JobContext};
use crate::runtime::metrics::{GaugeGuard, Metrics};

mod callers;
mod identity;
pub mod roles;

pub use callers::{Caller, Credentials, MAX_REASON_CHARS, REASON_HEADER, opcua_user_token_id};

/// The header carrying a request's id; taken from the client when it sends one.
pub const REQUEST_ID_HEADER: &str = "x-request-id";

/// Shared by both protocols' gates.
#[derive(Debug)]
pub struct Gate {
    credentials: Credentials,
    limit: u32,
    permits: Arc<Semaphore>,
    priority_clients: Vec<IpAddr>,
    priority_identities: Vec<String>,
    priority_limit: u32,
    priority_permits: Arc<Semaphore>,
    request_timeout: Duration,
    stream_limit: u32,
    streams: Arc<Semaphore>,
    client_limit: u32,
    clients: ClientCounts,
    pub metrics: Metrics,
}

/// How many long-lived slots each client holds.
type ClientCounts = Arc<Mutex<HashMap<IpAddr, u32>>>;

/// One client's share of the long-lived things (server streams, live-view viewers), given
/// back when dropped. Requests without a known address (in-process callers) hold none.
#[derive(Debug)]
pub struct ClientSlot {
    held: Option<(ClientCounts, IpAddr)>,
}

impl Drop for ClientSlot {
    fn drop(&mut self) {
        if let Some((clients, client)) = self.held.take() {
            let mut clients = clients.lock().unwrap_or_else(PoisonError::into_inner);
            if let Some(count) = clients.get_mut(&client) {
                *count -= 1;
                if *count == 0 {
                    clients.remove(&client);
                }
            }
        }
    }
}

/// An admitted request: its slot under the limit of its class, and what its CPU jobs are
/// scheduled by.
#[derive(Debug)]
pub struct Admission {
    _slot: OwnedSemaphorePermit,
    pub context: JobContext,
}

impl Admission {
    /// What a request's CPU jobs are scheduled by: its admission's, or for a request the gate
    /// lets through unadmitted (health, open routes) an ordinary request's.
    pub fn context_of(admission: Option<&Self>) -> JobContext {
        admission.map_or_else(JobContext::current, |admission| admission.context)
    }
}

/// A server stream's slot under `server.max_streams`, held by its producer until it ends (a
/// request's permit is gone once its handler returns the stream; the producer is not).
#[derive(Debug)]
pub struct StreamPermit {
    _slot: OwnedSemaphorePermit,
    _client: ClientSlot,
    _open: GaugeGuard,
}

impl Gate {
    pub fn new(credentials: Credentials, server: &ServerConfig, metrics: Metrics) -> Self {
        let semaphore = |count: u32| Arc::new(Semaphore::new(count as usize));
        Self {
            credentials,
            limit: server.max_concurrent_requests,
            permits: semaphore(server.max_concurrent_requests),
            priority_clients: server.priority_clients.clone(),
            priority_identities: server.priority_identities.clone(),
            priority_limit: server.max_priority_requests,
            priority_permits: semaphore(server.max_priority_requests),
            request_timeout: Duration::from_millis(server.request_timeout_ms),
            stream_limit: server.max_streams,
            streams: semaphore(server.max_streams),
            client_limit: server.max_streams_per_client,
            clients: Arc::default(),
            metrics,
        }
    }

    /// A slot for a new server stream, or RESOURCE_EXHAUSTED at once. Taken once the request
    /// is validated (a bad request hears what is wrong with it) and before its producer starts.
    pub fn open_stream(&self) -> Result<StreamPermit, ServiceError> {
        let client = self.client_slot()?;
        let slot = self.streams.clone().try_acquire_owned().map_err(|_| {
            self.metrics.shed("stream");
            ServiceError::TooManyStreams {
                limit: self.stream_limit,
            }
        })?;
        Ok(StreamPermit {
            _slot: slot,
            _client: client,
            _open: GaugeGuard::new(&self.metrics.streams_open),
        })
    }

    /// A place under `server.max_streams_per_client` for the calling request's client, or
    /// RESOURCE_EXHAUSTED naming the limit: one dashboard left open many times, or one hostile
    /// client, cannot take every stream slot and lock the operator's HMI out.
    pub fn client_slot(&self) -> Result<ClientSlot, ServiceError> {
        let Some(client) = JobContext::current().client else {
            return Ok(ClientSlot { held: None });
        };
        let mut clients = self.clients.lock().unwrap_or_else(PoisonError::into_inner);
        let count = clients.entry(client).or_default();
        if *count >= self.client_limit {
            drop(clients);
            self.metrics.shed("stream");
            return Err(ServiceError::TooManyClientStreams {
                limit: self.client_limit,
            });
        }
        *count += 1;
        Ok(ClientSlot {
            held: Some((self.clients.clone(), client)),
        })
    }

    /// Whether gRPC and HTTP requests need credentials (some are configured).
    pub fn credentials_required(&self) -> bool {
        self.credentials.required()
    }

    /// Who sent a gRPC or HTTP request (see [`Credentials::identify`]), with the reason it
    /// gives for its change.
    pub fn identify(
        &self,
        headers: &HeaderMap,
        peer: Option<IpAddr>,
        certificate: Option<&[u8]>,
    ) -> Result<Caller, ServiceError> {
        self.credentials
            .identify(headers, peer, certificate)?
            .with_reason(headers)
    }

    /// The caller of an OPC UA session, by its user token's id.
    pub fn opcua_caller(&self, token_id: &str) -> Caller {
        self.credentials.opcua_caller(token_id)
    }

    /// PERMISSION_DENIED unless `caller` may call `operation` (by the role table). A name the
    /// table does not know is a path no service serves: any caller hears UNIMPLEMENTED.
    pub fn permit(&self, caller: &Caller, operation: &str) -> Result<(), ServiceError> {
        let needed = roles::required(operation).unwrap_or(crate::config::Role::Viewer);
        caller.may(operation, needed).inspect_err(|_| {
            self.metrics.denied(operation);
        })
    }

    /// Whether a verified client certificate carries one of `server.priority_identities`.
    fn names_a_priority_client(&self, certificate: &[u8]) -> bool {
        !self.priority_identities.is_empty()
            && identity::names(certificate)
                .iter()
                .any(|name| self.priority_identities.contains(name))
    }

    /// A slot under the concurrency limit of the caller's class, or RESOURCE_EXHAUSTED at
    /// once: queuing would only turn overload into timeouts. A priority client (the robot, by
    /// its address in `server.priority_clients` or by the name its verified client
    /// `certificate` carries, in `server.priority_identities`) has slots of its own, so a
    /// crowd of HMIs cannot take them, and its CPU jobs are served first. `timeout` is the
    /// client's own deadline if it sent one; the server's request timeout bounds it.
    pub fn admit(
        &self,
        protocol: &str,
        operation: &str,
        peer: Option<IpAddr>,
        certificate: Option<&[u8]>,
        timeout: Option<Duration>,
    ) -> Result<Admission, ServiceError> {
        let priority = peer.is_some_and(|peer| self.priority_clients.contains(&peer))
            || certificate.is_some_and(|certificate| self.names_a_priority_client(certificate));
        let (class, permits, limit) = if priority {
            (Class::Priority, &self.priority_permits, self.priority_limit)
        } else {
            (Class::Request, &self.permits, self.limit)
        };
        let slot = permits.clone().try_acquire_owned().map_err(|_| {
            self.metrics.shed(protocol);
            ServiceError::Overloaded { limit }
        })?;
        let timeout = timeout.map_or(self.request_timeout, |asked| {
            asked.min(self.request_timeout)
        });
        Ok(Admission {
            _slot: slot,
            context: JobContext {
                class,
                deadline: Some(Instant::now() + timeout),
                client: peer,
                operation: crate::runtime::cpu::operation_name(operation),
            },
        })
    }
}

/// A gRPC client's deadline from its `grpc-timeout` header: an integer of at most 8 digits
/// and a unit (H, M, S, m, u, n), as the gRPC wire protocol defines it.
fn grpc_timeout(headers: &HeaderMap) -> Option<Duration> {
    let value = headers.get("grpc-timeout")?.to_str().ok()?;
    let (digits, unit) = value.split_at(value.len().checked_sub(1)?);
    if digits.is_empty() || digits.len() > 8 {
        return None;
    }
    let amount: u64 = digits.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(amount * 3600),
        "M" => Duration::from_secs(amount * 60),
        "S" => Duration::from_secs(amount),
        "m" => Duration::from_millis(amount),
        "u" => Duration::from_micros(amount),
        "n" => Duration::from_nanos(amount),
        _ => return None,
    })
}

/// The certificate a gRPC client showed over TLS (the first of its chain: its own), which the
/// TLS layer verified against the client CA.
fn grpc_certificate<B>(
    request: &http::Request<B>,
) -> Option<Arc<Vec<rustls::pki_types::CertificateDer<'static>>>> {
    use tonic::transport::server::{TcpConnectInfo, TlsConnectInfo};
    request
        .extensions()
        .get::<TlsConnectInfo<TcpConnectInfo>>()?
        .peer_certs()
}

/// The address a gRPC request came from (plain TCP or TLS).
fn grpc_peer<B>(request: &http::Request<B>) -> Option<IpAddr> {
    use tonic::transport::server::{TcpConnectInfo, TlsConnectInfo};
    let extensions = request.extensions();
    extensions
        .get::<TcpConnectInfo>()
        .or_else(|| {
            extensions
                .get::<TlsConnectInfo<TcpConnectInfo>>()
                .map(TlsConnectInfo::get_ref)
        })
        .and_then(TcpConnectInfo::remote_addr)
        .map(|address| address.ip())
}

/// The client's request id, or a new one.
pub fn request_id(headers: &HeaderMap) -> String {
    headers
        .get(REQUEST_ID_HEADER)
        .and_then(|value| value.to_str().ok())
        .filter(|value| !value.is_empty() && value.len() <= 128)
        .map_or_else(|| uuid::Uuid::new_v4().to_string(), str::to_owned)
}

/// gRPC methods that are never refused: orchestrators must always be able to probe health.
fn is_health_method(path: &str) -> bool {
    path.starts_with("/grpc.health.v1.Health/")
}

/// The metric label of a gRPC path: the path itself for a method rovisd serves, `unknown` for
/// anything else. Every label is a counter and a histogram kept for the life of the process,
/// so a client inventing paths must not be able to grow them; the contract's methods are a
/// fixed set.
fn method_label(path: &str) -> &str {
    if contract::is_method(path) {
        path
    } else {
        "unknown"
    }
}

/// Tower layer putting the gate in front of the tonic router.
#[derive(Debug, Clone)]
pub struct GrpcGateLayer {
    gate: Arc<Gate>,
}

impl GrpcGateLayer {
    pub fn new(gate: Arc<Gate>) -> Self {
        Self { gate }
    }
}

impl<S> tower::Layer<S> for GrpcGateLayer {
    type Service = GrpcGate<S>;

    fn layer(&self, inner: S) -> Self::Service {
        GrpcGate {
            inner,
            gate: self.gate.clone(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct GrpcGate<S> {
    inner: S,
    gate: Arc<Gate>,
}

impl<S, RequestBody> tower::Service<http::Request<RequestBody>> for GrpcGate<S>
where
    S: tower::Service<http::Request<RequestBody>, Response = http::Response<tonic::body::Body>>
        + Clone
        + Send
        + 'static,
    S::Future: Send + 'static,
    RequestBody: Send + 'static,
{
    type Response = http::Response<tonic::body::Body>;
    type Error = S::Error;
    type Future = BoxFuture<'static, Result<Self::Response, Self::Error>>;

    fn poll_ready(&mut self, context: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(context)
    }

    fn call(&mut self, request: http::Request<RequestBody>) -> Self::Future {
        // The ready service is the one polled; leave a fresh clone in its place.
        let clone = self.inner.clone();
        let mut inner = std::mem::replace(&mut self.inner, clone);
        let gate = self.gate.clone();
        let method = method_label(request.uri().path()).to_owned();
        let id = request_id(request.headers());
        let span = tracing::info_span!("grpc", method = %method, request_id = %id);
        Box::pin(
            async move {
                let started = Instant::now();
                let exempt = is_health_method(&method);
                let admitted = if exempt {
                    Ok((None, Caller::server()))
                } else {
                    let chain = grpc_certificate(&request);
                    let certificate = chain
                        .as_ref()
                        .and_then(|chain| chain.first())
                        .map(|certificate| certificate.as_ref());
                    let peer = grpc_peer(&request);
                    gate.identify(request.headers(), peer, certificate)
                        .and_then(|caller| {
                            gate.permit(&caller, roles::grpc_operation(&method))?;
                            let admission = gate.admit(
                                "grpc",
                                &method,
                                peer,
                                certificate,
                                grpc_timeout(request.headers()),
                            )?;
                            Ok((Some(admission), caller))
                        })
                };
                let mut response = match admitted {
                    Ok((admission, caller)) => {
                        Admission::context_of(admission.as_ref())
                            .scope(caller.scope(inner.call(request)))
                            .await?
                    }
                    Err(error) => error.to_status().into_http(),
                };
                // Errors travel in the headers (trailers-only); success codes come in trailers.
                let code = response
                    .headers()
                    .get("grpc-status")
                    .and_then(|value| value.to_str().ok())
                    .and_then(|value| value.parse::<i32>().ok())
                    .map_or(tonic::Code::Ok, tonic::Code::from);
                gate.metrics.observe_grpc(&method, &format!("{code:?}"), started.elapsed().as_secs_f64());
                if let Ok(value) = HeaderValue::from_str(&id) {
                    response.headers_mut().insert(REQUEST_ID_HEADER, value);
                }
                tracing::debug!(code = ?code, elapsed_ms = started.elapsed().as_millis() as u64, "grpc request done");
                Ok(response)
            }
            .instrument(span),
        )
    }
}

#[cfg(test)]
mod tests;
