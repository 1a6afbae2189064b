//! The HTTP face of rovisd (axum): health, readiness, metrics, camera JSON and frames, and the
//! debug controls of synthetic cameras. JSON bodies use the proto3 JSON mapping, so HTTP and
//! gRPC users see the same names; errors use the same table as gRPC.

mod audit;
mod camera;
mod container;
mod events;
mod extract;
mod hmi;
mod inspection;
mod origin;
mod probes;
mod routes;
mod scene;
mod schemas;
pub(crate) mod serve;
#[cfg(feature = "sim")]
mod simulation;
mod vision;

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::{DefaultBodyLimit, MatchedPath, Request, State};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::{Extension, Router};
use http::HeaderValue;
use tracing::Instrument;

use self::extract::BodyLimit;
use crate::error::ServiceError;
use crate::runtime::contract::{SMALL_REQUEST_BYTES, request_limit};
use crate::runtime::gate::{Admission, Caller, REQUEST_ID_HEADER, request_id};
use crate::state::AppState;

#[cfg(test)]
pub(crate) use routes::Access;

/// Who may call each route, for the test that the role table covers them all.
#[cfg(test)]
pub(crate) fn route_accesses() -> Vec<Access> {
    routes::operations()
        .into_iter()
        .map(|operation| operation.access)
        .collect()
}

pub fn router(state: Arc<AppState>) -> Router {
    let mut router = Router::new();
    let max_message_bytes = state.config.server.max_message_bytes as usize;
    for operation in routes::operations() {
        if !operation.debug || state.config.server.debug_endpoints {
            let limit = body_limit(operation.body, max_message_bytes);
            let guard = Guard {
                state: state.clone(),
                access: operation.access,
            };
            let route: axum::routing::MethodRouter<Arc<AppState>> = operation
                .route
                .layer::<_, std::convert::Infallible>(DefaultBodyLimit::max(limit))
                .layer::<_, std::convert::Infallible>(Extension(BodyLimit(limit)))
                .route_layer(middleware::from_fn_with_state(guard, gate));
            router = router.route(operation.path, route);
        }
    }
    router
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(SMALL_REQUEST_BYTES))
        .with_state(state)
}

/// Each route's body limit: the message limit for a request that can carry images, a small
/// one for the rest (a task document, a pose, a name), so no route buffers 64 MiB it has no
/// use for.
fn body_limit(body: Option<routes::Payload>, max_message_bytes: usize) -> usize {
    match body {
        Some(routes::Payload::Message(name)) => {
            request_limit(&format!("rovis.v1.{name}"), max_message_bytes)
        }
        Some(routes::Payload::Media(_)) | None => SMALL_REQUEST_BYTES,
    }
}

async fn not_found(request: Request) -> Response {
    ServiceError::NoRoute {
        method: request.method().to_string(),
        path: request.uri().path().to_owned(),
    }
    .into_response()
}

/// The client's address and, over TLS with client certificates, the certificate it showed.
fn client_of(request: &Request) -> (Option<std::net::IpAddr>, Option<Arc<[u8]>>) {
    use axum::extract::ConnectInfo;
    let extensions = request.extensions();
    match extensions.get::<ConnectInfo<crate::runtime::tls::TlsPeer>>() {
        Some(ConnectInfo(tls)) => (Some(tls.address.ip()), tls.certificate.clone()),
        None => (
            extensions
                .get::<ConnectInfo<std::net::SocketAddr>>()
                .map(|info| info.0.ip()),
            None,
        ),
    }
}

/// No page of another site may frame rovisd's (clickjacking the HMI's buttons), nor sniff a
/// response into another type: on every response, the HMI's and the API's alike.
fn forbid_framing(headers: &mut http::HeaderMap) {
    headers.insert(
        http::header::X_FRAME_OPTIONS,
        HeaderValue::from_static("DENY"),
    );
    headers.insert(
        http::header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static("frame-ancestors 'none'"),
    );
    headers.insert(
        http::header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
}

/// What a route's gate knows: the server, and who may call the route.
#[derive(Clone)]
struct Guard {
    state: Arc<AppState>,
    access: routes::Access,
}

/// Request id, span, who the caller is and whether its role may call the route, load
/// shedding, timeout and metrics, for every route.
async fn gate(
    State(Guard { state, access }): State<Guard>,
    request: Request,
    next: Next,
) -> Response {
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_owned(), |path| path.as_str().to_owned());
    let id = request_id(request.headers());
    let (peer, certificate) = client_of(&request);
    let span =
        tracing::info_span!("http", method = %request.method(), route = %route, request_id = %id);
    async move {
        let started = Instant::now();
        let admitted = match access {
            routes::Access::Open => Ok((None, Caller::server())),
            routes::Access::As(operation) => origin::check(
                request.headers(),
                &state.config.server,
                state.gate.credentials_required(),
            )
            .and_then(|()| {
                let caller =
                    state
                        .gate
                        .identify(request.headers(), peer, certificate.as_deref())?;
                state.gate.permit(&caller, operation)?;
                let admission =
                    state
                        .gate
                        .admit("http", &route, peer, certificate.as_deref(), None)?;
                Ok((Some(admission), caller))
            }),
        };
        let mut response = match admitted {
            Ok((admission, caller)) => {
                let timeout = Duration::from_millis(state.config.server.request_timeout_ms);
                let handled = Admission::context_of(admission.as_ref())
                    .scope(caller.scope(next.run(request)));
                match tokio::time::timeout(timeout, handled).await {
                    Ok(response) => response,
                    Err(_) => ServiceError::DeadlineExceeded(format!(
                        "the request took longer than {} ms",
                        timeout.as_millis()
                    ))
                    .into_response(),
                }
            }
            Err(error) => {
                let unauthenticated = matches!(error, ServiceError::Unauthenticated);
                let mut response = error.into_response();
                if unauthenticated {
                    response.headers_mut().insert(
                        http::header::WWW_AUTHENTICATE,
                        HeaderValue::from_static("Bearer"),
                    );
                }
                response
            }
        };
        state.metrics.observe_http(
            &route,
            response.status().as_u16(),
            started.elapsed().as_secs_f64(),
        );
        if let Ok(value) = HeaderValue::from_str(&id) {
            response.headers_mut().insert(REQUEST_ID_HEADER, value);
        }
        forbid_framing(response.headers_mut());
        response
    }
    .instrument(span)
    .await
}
