//! The segmentation domain: VisionService's calls but Reconstruct.
//!
//! - `segment`: SegmentAndRecognize (the closed-loop hue sweep, recognition, feature points)
//!   and the uncertainty plot;
//! - `roi`: DefineRoi, from a click or from a container of the World Model;
//! - `tracking`: TrackSegmentation;
//! - `teaching`: TeachObjectClass, ListObjectExamples, ForgetObjectExample;
//! - `object_classes`: the recogniser's references, built in and taught.

pub mod object_classes;
pub mod roi;
pub mod segment;
pub mod teaching;
pub mod tracking;
