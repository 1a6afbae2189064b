//! End-to-end tests: rovisd on real sockets, driven through the typed client, the CLI and raw HTTP.

// Test code: a failed step should stop the test right there.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod archive;
mod audit;
mod bad_input;
mod binaries;
mod browsers;
mod calibration;
mod cameras;
mod ceilings;
mod connections;
mod container_roi;
mod containers;
mod crash;
mod deploy;
mod disk_full;
mod docs;
mod drafts;
mod faults;
mod frames;
mod gate;
mod genicam;
mod health;
mod hmi;
mod inspection;
mod live_view;
mod load;
mod mqtt;
mod openapi;
mod quotas;
mod reconstruction;
mod roles;
mod scene;
mod security;
mod segmentation;
mod setup;
mod step_kinds;
mod streams;
mod teaching;
mod tracking;
mod workcell;
