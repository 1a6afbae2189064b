//! The vision code on the simulator's scenes: rendered FRIEND fridges and headlamp workcells with
//! exact ground truth. These tests live outside the library because the simulator is a crate
//! of its own built on it (`rovis-sim`); the library's own unit tests use no rendered scene.

// Test code: a failed step should stop the test right there.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod cancel;
mod classify;
mod container;
mod hand_eye;
mod headlamp;
mod locate;
mod pan_tilt;
mod reconstruct;
mod segment;
mod tracking;
