//! Containers of the World Model ("the drink is in the fridge"): a planar, textured model
//! image fixed on the container is recognised with SIFT ([`marker`]), its pose measured with the
//! eye's calibration, and the container's 3D box placed in the eye frame from it ([`pose`]), so
//! that the box's projection ([`box_roi`]) gives the first region of interest; [`centering`] turns
//! a pan-tilt head until the container's marker is in the middle of the view.

pub mod box_roi;
pub mod centering;
pub mod marker;
pub mod pose;
mod refine;

pub use marker::{Detection, MIN_INLIERS, MIN_MODEL_FEATURES, MarkerModel, Rejection};
pub use pose::{ContainerGeometry, MarkerPose};

#[cfg(test)]
mod tests;
