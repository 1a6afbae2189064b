//! Extractors that turn malformed HTTP input into the service's own INVALID_ARGUMENT errors,
//! naming the field (JSON path or query parameter) that is wrong.

use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use bytes::Bytes;
use http::StatusCode;
use serde::de::DeserializeOwned;

use crate::error::ServiceError;

/// A JSON body in the proto3 JSON mapping; unknown fields and wrong types are refused with the
/// path of the offending field.
#[derive(Debug)]
pub struct ProtoJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ProtoJson<T> {
    type Rejection = ServiceError;

    async fn from_request(request: Request, state: &S) -> Result<Self, Self::Rejection> {
        super::origin::require_json(request.headers())?;
        let LimitedBody(body) = LimitedBody::from_request(request, state).await?;
        parse_json(&body).map(Self)
    }
}

/// The body limit of a route, set where the router is built (a request that can carry images
/// gets the message limit, any other a small one) and quoted when a body is refused.
#[derive(Debug, Clone, Copy)]
pub struct BodyLimit(pub usize);

/// The whole request body, read only up to its route's [`BodyLimit`]: a larger one is refused
/// before it is buffered, and long before anything parses it.
#[derive(Debug)]
pub struct LimitedBody(pub Bytes);

impl<S: Send + Sync> FromRequest<S> for LimitedBody {
    type Rejection = ServiceError;

    async fn from_request(request: Request, state: &S) -> Result<Self, Self::Rejection> {
        let limit = request.extensions().get::<BodyLimit>().copied();
        Bytes::from_request(request, state)
            .await
            .map(Self)
            .map_err(|rejection| match limit {
                Some(BodyLimit(bytes)) if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE => {
                    ServiceError::invalid(
                        "body",
                        format!("is larger than this route's limit of {bytes} bytes"),
                    )
                }
                _ => ServiceError::invalid("body", rejection.body_text()),
            })
    }
}

/// Most values (objects, arrays, their members) a JSON body may hold: as many as a gRPC request
/// may. Inside a route's byte limit, `[{},{},…]` still makes millions of elements, each a
/// struct far larger than its three bytes: counted before parsing, so parsing cannot be made
/// to inflate memory.
pub const MAX_JSON_VALUES: usize = rovis_proto::guard::MAX_REQUEST_VALUES;

/// A JSON body as [`ProtoJson`] reads it.
pub fn parse_json<T: DeserializeOwned>(body: &[u8]) -> Result<T, ServiceError> {
    let values = json_values(body);
    if values > MAX_JSON_VALUES {
        return Err(ServiceError::invalid(
            "body",
            format!("holds more than {MAX_JSON_VALUES} JSON values ({values})"),
        ));
    }
    let mut deserializer = serde_json::Deserializer::from_slice(body);
    let value = serde_path_to_error::deserialize(&mut deserializer).map_err(|error| {
        ServiceError::invalid(field_or(error.path(), "body"), error.inner().to_string())
    })?;
    deserializer
        .end()
        .map_err(|error| ServiceError::invalid("body", error.to_string()))?;
    Ok(value)
}

/// An upper bound of the values in a JSON text: separators and openings outside strings (an
/// image's base64 counts as one). Cheap, and exact enough to refuse inflation.
fn json_values(body: &[u8]) -> usize {
    let mut values = 0;
    let mut in_string = false;
    let mut escaped = false;
    for &byte in body {
        if in_string {
            match (escaped, byte) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
        } else {
            match byte {
                b'"' => in_string = true,
                b',' | b'[' | b'{' | b':' => values += 1,
                _ => {}
            }
        }
    }
    values
}

/// Query parameters; an unknown or malformed one is refused by name.
#[derive(Debug)]
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ServiceError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        let query = parts.uri.query().unwrap_or_default();
        let deserializer = serde_urlencoded_deserializer(query);
        serde_path_to_error::deserialize(deserializer)
            .map(Self)
            .map_err(|error| {
                ServiceError::invalid(field_or(error.path(), "query"), error.inner().to_string())
            })
    }
}

/// The path of the offending field, or `whole` when the error is not inside one
/// (serde_path_to_error writes "." for the root and "?" for an unknown position).
fn field_or(path: &serde_path_to_error::Path, whole: &str) -> String {
    let path = path.to_string();
    if path == "." || path.contains('?') {
        whole.to_owned()
    } else {
        path
    }
}

fn serde_urlencoded_deserializer(query: &str) -> serde_urlencoded::Deserializer<'_> {
    serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()))
}

/// A numeric id from the path, refused by name when it is not one.
pub fn path_id(text: &str, what: &str) -> Result<u64, ServiceError> {
    text.parse().map_err(|_| {
        ServiceError::invalid(
            "id",
            format!("'{text}' is not {what} id (a positive integer)"),
        )
    })
}

/// A body field the path also names (`POST /v1/inspect/{task}` with `task` in the body): empty
/// takes the path's value; another value is refused, since which one was meant is unclear.
pub fn from_path(field: &str, body: &mut String, path: String) -> Result<(), ServiceError> {
    if !body.is_empty() && *body != path {
        return Err(ServiceError::invalid(
            field,
            format!("'{body}' differs from the path's '{path}'; leave it out"),
        ));
    }
    *body = path;
    Ok(())
}
