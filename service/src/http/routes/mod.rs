//! Every HTTP operation in one table (each service's part in its file, as `http/` has one
//! handler file per service): the router is built from it and the OpenAPI description
//! (`GET /v1/openapi.json`) is written from it, so the two cannot drift apart.

use std::sync::Arc;

use axum::routing::{MethodRouter, delete, get, post, put};

use crate::state::AppState;

mod audit;
mod camera;
mod container;
mod debug;
mod inspection;
mod openapi;
mod probes;
mod scene;
mod vision;

use openapi::openapi_json;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Get,
    Post,
    Put,
    Delete,
}

impl Method {
    fn name(self) -> &'static str {
        match self {
            Method::Get => "get",
            Method::Post => "post",
            Method::Put => "put",
            Method::Delete => "delete",
        }
    }
}

/// What travels in a body: a proto message in the proto3 JSON mapping, or a media type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Payload {
    Message(&'static str),
    Media(&'static str),
}

/// Who may call an operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Anyone, without credentials: probes, and the HMI's page (which then asks for a token).
    Open,
    /// Callers whose role may call this entry of the role table (`runtime::gate::roles`):
    /// the gRPC method the route mirrors.
    As(&'static str),
}

/// One HTTP operation, documented and routed from the same entry.
pub struct Operation {
    pub method: Method,
    pub path: &'static str,
    pub access: Access,
    pub summary: &'static str,
    pub body: Option<Payload>,
    pub answer: Payload,
    /// Served only with `server.debug_endpoints`.
    pub debug: bool,
    pub route: MethodRouter<Arc<AppState>>,
}

fn operation(
    method: Method,
    path: &'static str,
    access: Access,
    summary: &'static str,
    body: Option<Payload>,
    answer: Payload,
    route: MethodRouter<Arc<AppState>>,
) -> Operation {
    Operation {
        method,
        path,
        access,
        summary,
        body,
        answer,
        debug: false,
        route,
    }
}

use Access::{As, Open};
use Method::{Delete, Get, Post, Put};
use Payload::{Media, Message};

const JSON_TEXT: Payload = Media("application/json");
const PNG: Payload = Media("image/png");
const JPEG: Payload = Media("image/jpeg");

/// Every operation rovisd serves over HTTP: each service's table, then the debug endpoints.
pub fn operations() -> Vec<Operation> {
    let mut all: Vec<Operation> = [
        probes::operations(),
        camera::operations(),
        vision::operations(),
        container::operations(),
        inspection::operations(),
        audit::operations(),
        scene::operations(),
    ]
    .into_iter()
    .flatten()
    .collect();
    all.extend(debug::operations().into_iter().map(|operation| Operation {
        debug: true,
        ..operation
    }));
    all
}

#[cfg(test)]
mod tests;
