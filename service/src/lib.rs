//! rovisd, the ROVIS robot-vision server, as a library: `serve` runs it on listeners the caller
//! bound, which is how the end-to-end tests start it on ephemeral ports.
//!
//! # Where things live (the rule)
//!
//! The code of an RPC is found in one guess:
//!
//! - RPC `Foo` of `proto/rovis/v1/x.proto` is a function in its **domain folder** that takes
//!   `&AppState` and the request and answers the response or a [`error::ServiceError`] (or a
//!   stream of them): cameras (camera.proto), containers (container.proto), segmentation and
//!   stereo (vision.proto), scene (scene.proto), inspection (inspection.proto), simulation
//!   (simulation.proto). Each
//!   domain owns its registry, its calls and its stream producers; its `mod.rs` lists which file
//!   holds which call.
//! - Proto ⇄ domain conversions are in `convert/` (one file per proto file, all reachable as
//!   `convert::name`), and nowhere else: outside it and the adapters no protobuf message is
//!   built, which `architecture.rs` checks.
//! - gRPC is one short method per RPC in `grpc/<service>.rs`; HTTP is one entry of the route
//!   table in `http/routes/mod.rs` with a thin handler beside it. Adapters hold no logic.
//! - OPC UA (`opcua/`, for PLCs) is a third adapter over the same domain calls: its address
//!   space in `nodes/` (its string node ids in `nodes/ids.rs`), method arguments to request
//!   messages and responses to flat arrays in `methods.rs`, results to nodes and events in
//!   `results.rs`.
//! - Errors map to gRPC, HTTP and OPC UA codes in one table (`error/`).
//!
//! # Layers
//!
//! Top-level modules, from the bottom up; each may use only those before it (checked by the
//! `architecture` test, which fails on any other dependency and so on any cycle):
//!
//! 1. `store`, `error`, `config`, `runtime` (CPU pool, admission gate, metrics, logging);
//! 2. `model`: plain values the domains exchange (frames, eyes, camera health, container
//!    entries), so that `convert` and the domains need not depend on each other;
//!    then `mqtt`: the publisher of results to an MQTT broker, below the domains that publish;
//! 3. `convert`;
//! 4. the domains, in this order: `cameras`, `containers`, `segmentation`, `scene` (the World
//!    Model's objects, which Reconstruct in `stereo` feeds), `stereo`,
//!    `inspection`, `simulation`, `audit` (reading the trail every store write leaves);
//! 5. `grpc`, `http` and `opcua` (adapters), then `server` (wiring: builds the state, serves
//!    them).
//!
//! `state` ([`state::AppState`]) is the composition root: it holds every registry, and every
//! domain call takes it, so any module may name it; it is the one exception to the order.

mod audit;
pub mod cameras;
pub mod config;
pub mod containers;
mod convert;
pub mod error;
mod grpc;
mod http;
pub mod inspection;
pub mod model;
pub mod mqtt;
mod opcua;
pub mod runtime;
pub mod scene;
pub mod segmentation;
pub mod server;
#[cfg(feature = "sim")]
mod simulation;
pub mod state;
mod stereo;
pub mod store;

#[cfg(test)]
mod architecture;
// The service-level tests run on the simulator's cameras.
#[cfg(test)]
#[cfg(feature = "sim")]
mod fuzz_tests;
#[cfg(test)]
#[cfg(feature = "sim")]
mod hardening_tests;
#[cfg(test)]
#[cfg(feature = "sim")]
mod service_tests;

pub use server::{Listeners, serve, serve_with_drivers};
