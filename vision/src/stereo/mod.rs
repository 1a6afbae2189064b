//! Stereo vision: the camera model and its calibration (computed from chessboard pairs, read and
//! written as OpenCV YAML or ROS camera_info), point matching along rectified rows, and the 3D
//! reconstruction of segmented objects from both views.
//!
//! The path of a reconstruction: [`reconstruct`] rectifies the pair with the [`camera_model`],
//! segments each view, pairs the objects, and places each in 3D from a model fitted to both
//! silhouettes at once (`silhouette`); [`matching`] is the corner matcher the calibration checks
//! and the aloe benchmark use.

pub mod calibration;
pub mod calibration_files;
pub mod camera_model;
pub mod matching;
pub mod reconstruct;
mod silhouette;
