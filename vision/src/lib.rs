//! ROVIS image science: pure, synchronous, deterministic functions over images and geometry.
//!
//! Nothing here knows about async runtimes, protobuf, files or sockets: functions take OpenCV
//! `Mat`s and plain parameters and return plain Rust types, so every algorithm can be tested and
//! benchmarked on its own and called from any thread of the service's CPU pool.

pub mod calibration_files;
pub mod camera_model;
pub mod container_box;
mod corners;
pub mod encoding;
pub mod error;
pub mod evaluation;
pub mod overlay;
pub mod plot;
pub mod reconstruct;
pub mod segment;
pub mod sim;
pub mod stereo_calibration;
pub mod stereo_match;

pub use error::VisionError;
