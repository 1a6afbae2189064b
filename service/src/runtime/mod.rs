//! What every domain runs on and nothing domain-specific: the bounded CPU pool, the admission
//! gate (auth, load shedding, per-method metrics), the listeners' connection caps and TLS, the
//! Prometheus registry and logging.

pub mod connections;
pub mod contract;
pub mod cpu;
pub mod gate;
pub mod metrics;
pub mod streams;
pub mod telemetry;
pub mod tls;
