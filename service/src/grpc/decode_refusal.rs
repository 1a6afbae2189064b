//! tonic's own codec, which the health and reflection services are generated with, answers a
//! request that does not decode with INTERNAL ("failed to decode Protobuf message: …"): the
//! server's fault in gRPC's table, where it is the client's. The contract's services decode
//! through rovis-proto's guarded codec, which says INVALID_ARGUMENT; this wrapper makes the
//! standard services say the same, by rewriting that one status on its way out (in the headers
//! of a refused unary call, in the trailers of a stream). Any other status passes untouched.

use std::convert::Infallible;
use std::task::{Context, Poll};

use axum::http::{HeaderMap, Request, Response};
use futures::future::BoxFuture;
use http_body_util::BodyExt;
use tonic::body::Body;
use tonic::server::NamedService;
use tower::Service;

/// A gRPC service whose decode failures are INVALID_ARGUMENT.
#[derive(Debug, Clone)]
pub struct DecodeErrorsRefused<S>(pub S);

impl<S: NamedService> NamedService for DecodeErrorsRefused<S> {
    const NAME: &'static str = S::NAME;
}

impl<S> Service<Request<Body>> for DecodeErrorsRefused<S>
where
    S: Service<Request<Body>, Response = Response<Body>, Error = Infallible>,
    S::Future: Send + 'static,
{
    type Response = Response<Body>;
    type Error = Infallible;
    type Future = BoxFuture<'static, Result<Response<Body>, Infallible>>;

    fn poll_ready(&mut self, context: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.0.poll_ready(context)
    }

    fn call(&mut self, request: Request<Body>) -> Self::Future {
        let answer = self.0.call(request);
        Box::pin(async move {
            let (mut parts, body) = answer.await?.into_parts();
            refuse_decode_error(&mut parts.headers);
            let body = body.map_frame(|mut frame| {
                if let Some(trailers) = frame.trailers_mut() {
                    refuse_decode_error(trailers);
                }
                frame
            });
            Ok(Response::from_parts(parts, Body::new(body)))
        })
    }
}

/// How prost's DecodeError begins; tonic passes it on as the status message.
const DECODE_ERROR: &str = "failed to decode Protobuf message";

/// Rewrites an INTERNAL decode failure in these headers (or trailers) to INVALID_ARGUMENT.
fn refuse_decode_error(headers: &mut HeaderMap) {
    let Some(status) = tonic::Status::from_header_map(headers) else {
        return;
    };
    if status.code() != tonic::Code::Internal || !status.message().starts_with(DECODE_ERROR) {
        return;
    }
    let refusal = tonic::Status::invalid_argument(format!(
        "the request does not decode as this method's message: {}",
        status.message()
    ));
    for name in ["grpc-status", "grpc-message", "grpc-status-details-bin"] {
        headers.remove(name);
    }
    // Only fails for a message that cannot be a header, which this one (ASCII from prost) is
    // not; the original status would stay then.
    let _ = refusal.add_header(headers);
}
