//! The OpenAPI 3.1 description (`GET /v1/openapi.json`), written from the operations table.

use std::sync::Arc;

use serde_json::{Value, json};

use super::Payload::{Media, Message};
use super::{Payload, operations};
use crate::state::AppState;

/// The schema reference or media type of a payload.
fn content(payload: Payload) -> Value {
    match payload {
        Message(name) => json!({
            "application/json": {"schema": {"$ref": format!("#/components/schemas/{name}")}}
        }),
        Media(media) => json!({ media: {} }),
    }
}

/// The OpenAPI 3.1 description of the operations this server serves: the debug routes when
/// they are on, the bearer scheme on every route but the open ones when a token is configured.
pub fn openapi(debug_endpoints: bool, token_required: bool) -> Value {
    let mut paths: std::collections::BTreeMap<&str, serde_json::Map<String, Value>> =
        std::collections::BTreeMap::new();
    let mut messages = std::collections::BTreeSet::new();
    for operation in operations()
        .into_iter()
        .filter(|operation| debug_endpoints || !operation.debug)
    {
        let parameters: Vec<Value> = operation
            .path
            .split('/')
            .filter_map(|segment| segment.strip_prefix('{')?.strip_suffix('}'))
            .map(|name| json!({"name": name, "in": "path", "required": true, "schema": {"type": "string"}}))
            .collect();
        let mut entry = json!({
            "summary": operation.summary,
            "parameters": parameters,
            "responses": {
                "200": {"description": "OK", "content": content(operation.answer)},
                "default": {
                    "description": "An error: the gRPC code's name, a message saying what to do, and for invalid input every offending field",
                    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}
                }
            }
        });
        if let Some(body) = operation.body {
            entry["requestBody"] = json!({"content": content(body)});
        }
        match operation.access {
            super::Access::Open => {
                if token_required {
                    entry["security"] = json!([]);
                }
            }
            // The least role that may call it, so an HMI can hide what its user may not do.
            super::Access::As(name) => {
                if let Some(role) = crate::runtime::gate::roles::required(name) {
                    entry["x-rovis-role"] = json!(role.name());
                }
            }
        }
        for payload in [Some(operation.answer), operation.body]
            .into_iter()
            .flatten()
        {
            if let Message(name) = payload {
                messages.insert(name);
            }
        }
        paths
            .entry(operation.path)
            .or_default()
            .insert(operation.method.name().to_owned(), entry);
    }
    let mut schemas = super::super::schemas::message_schemas(messages.iter().copied());
    schemas.insert(
        "Error".into(),
        json!({
            "type": "object",
            "required": ["code", "message"],
            "properties": {
                "code": {"type": "string", "description": "INVALID_ARGUMENT, NOT_FOUND, ALREADY_EXISTS, FAILED_PRECONDITION, UNAVAILABLE, RESOURCE_EXHAUSTED, DEADLINE_EXCEEDED, UNAUTHENTICATED, PERMISSION_DENIED or INTERNAL"},
                "message": {"type": "string"},
                "violations": {"type": "array", "items": {
                    "type": "object",
                    "properties": {"field": {"type": "string"}, "description": {"type": "string"}}
                }}
            }
        }),
    );
    json!({
        "openapi": "3.1.0",
        "info": {
            "title": "rovisd HTTP/JSON API",
            "version": env!("CARGO_PKG_VERSION"),
            "description": "The HTTP face of the rovis.v1 gRPC services: the same messages in the proto3 JSON mapping, the same errors."
        },
        "components": {
            "schemas": schemas,
            "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}}
        },
        "security": if token_required { json!([{"bearer": []}]) } else { json!([]) },
        "paths": paths,
    })
}

pub(super) async fn openapi_json(
    axum::extract::State(state): axum::extract::State<Arc<AppState>>,
) -> axum::Json<Value> {
    axum::Json(openapi(
        state.config.server.debug_endpoints,
        state.gate.credentials_required(),
    ))
}
