//! The gRPC server streams over HTTP as Server-Sent Events: one named event per message (its
//! proto3 JSON), and an `error` event with the usual error body when the stream ends on a
//! failure. A request the stream cannot start on is refused before the stream, with the same
//! status and body as any other route.

use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use futures::StreamExt;
use serde::Serialize;
use tokio::sync::mpsc;

use crate::error::ServiceError;

/// Streams `receiver`'s items as events called `name`; ends with the channel.
pub fn stream<M>(name: &'static str, receiver: mpsc::Receiver<Result<M, ServiceError>>) -> Response
where
    M: Serialize + Send + 'static,
{
    let events = tokio_stream::wrappers::ReceiverStream::new(receiver).map(move |item| {
        let event = match item {
            Ok(message) => match serde_json::to_string(&message) {
                Ok(json) => Event::default().event(name).data(json),
                Err(error) => Event::default().event("error").data(
                    ServiceError::Internal(format!("encoding a {name} event: {error}")).body_json(),
                ),
            },
            Err(error) => Event::default().event("error").data(error.body_json()),
        };
        Ok::<_, std::convert::Infallible>(event)
    });
    Sse::new(events)
        .keep_alive(KeepAlive::default())
        .into_response()
}
