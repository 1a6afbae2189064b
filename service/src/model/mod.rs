//! Plain values the domains exchange and the conversions translate: a camera's frames, eyes
//! and health, a container entry. No registries and no I/O live here, so `convert` and every
//! domain can depend on this module without depending on each other.

pub mod camera;
pub mod container;
pub mod scene;
