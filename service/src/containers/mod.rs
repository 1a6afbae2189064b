//! The container domain: the World Model's containers (ContainerService) and finding them in
//! frames.
//!
//! - `registry`: the containers, loaded at start and changed through the API;
//! - `manage`: CreateContainer, ListContainers, GetContainer, DeleteContainer;
//! - `detect`: DetectContainer and the one detection path (`locate`) that DetectContainer,
//!   DefineRoi and CenterContainer share;
//! - `centering`: CenterContainer, the pan-tilt feedback loop.

pub mod centering;
pub mod detect;
pub mod entry;
pub mod manage;
pub mod registry;

pub use registry::Containers;
