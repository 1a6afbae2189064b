//! Extractors that turn malformed HTTP input into the service's own INVALID_ARGUMENT errors,
//! naming the field (JSON path or query parameter) that is wrong.

use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use bytes::Bytes;
use serde::de::DeserializeOwned;

use crate::error::ServiceError;

/// A JSON body in the proto3 JSON mapping; unknown fields and wrong types are refused with the
/// path of the offending field.
#[derive(Debug)]
pub struct ProtoJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ProtoJson<T> {
    type Rejection = ServiceError;

    async fn from_request(request: Request, state: &S) -> Result<Self, Self::Rejection> {
        let body = Bytes::from_request(request, state)
            .await
            .map_err(|rejection| ServiceError::invalid("body", rejection.body_text()))?;
        parse_json(&body).map(Self)
    }
}

/// A JSON body as [`ProtoJson`] reads it.
pub fn parse_json<T: DeserializeOwned>(body: &[u8]) -> Result<T, ServiceError> {
    let mut deserializer = serde_json::Deserializer::from_slice(body);
    let value = serde_path_to_error::deserialize(&mut deserializer).map_err(|error| {
        ServiceError::invalid(field_or(error.path(), "body"), error.inner().to_string())
    })?;
    deserializer
        .end()
        .map_err(|error| ServiceError::invalid("body", error.to_string()))?;
    Ok(value)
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

/// The `eye` query parameter of frame, stream, segment and monitor routes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EyeParameter {
    #[default]
    Left,
    Right,
}

impl EyeParameter {
    pub fn eye(self) -> crate::cameras::Eye {
        match self {
            EyeParameter::Left => crate::cameras::Eye::Left,
            EyeParameter::Right => crate::cameras::Eye::Right,
        }
    }

    pub fn proto(self) -> rovis_proto::rovis::v1::Eye {
        crate::convert::eye(self.eye())
    }
}
