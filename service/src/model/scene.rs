//! The World Model's scene as the scene keeper (`crate::scene`) hands it out.

use rovis_vision::scene::{Change, SceneObject};

/// A change and the scene's revision after it.
#[derive(Debug, Clone)]
pub struct Event {
    pub revision: u64,
    pub change: Change,
}

/// The whole scene at one revision.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub revision: u64,
    pub objects: Vec<SceneObject>,
}
