//! rovisd, the ROVIS robot-vision server, as a library: `serve` runs it on listeners the caller
//! bound, which is how the end-to-end tests start it on ephemeral ports.
//!
//! Layout: `config` (typed, layered settings), `camera` (actors and drivers), `cpu` (the
//! bounded pool all CPU work runs on), `frames`/`camera_ops`/`simulation` (operations shared
//! by both protocols), `segmentation`/`tracking`/`teaching` (the vision operations),
//! `containers`/`container_ops`/`centering` (the World Model's containers, their detection and
//! the pan-tilt feedback), `inspection` (templates, task documents, Inspect), `store` (the SQLite database) and `object_classes` (the recogniser's
//! references), `convert` (the only proto <-> domain conversions), `error` (the one
//! error-to-status table), `gate` (auth, load shedding, metrics), `grpc` and `http` (adapters).

mod calibrating;
pub mod calibration_source;
pub mod camera;
mod camera_ops;
mod centering;
pub mod config;
mod container_ops;
mod containers;
mod convert;
pub mod cpu;
pub mod error;
mod frames;
pub mod gate;
mod grpc;
mod http;
pub mod inspection;
mod live_view;
pub mod metrics;
mod object_classes;
mod reconstruction;
mod segmentation;
pub mod server;
mod simulation;
mod sources;
pub mod state;
pub mod store;
mod teaching;
pub mod telemetry;
mod tracking;

pub use server::{Listeners, serve, serve_with_drivers};
