//! The object classes of the FRIEND scenes: what the shape classifier names, the feature
//! points are extracted for, and the reconstruction fits a model to.

/// The kinds of objects ROVIS recognises (and the synthetic scene holds).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectClass {
    Bottle,
    Glass,
    Handle,
}

impl ObjectClass {
    pub const ALL: [Self; 3] = [Self::Bottle, Self::Glass, Self::Handle];

    /// The lowercase name used in messages, storage and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bottle => "bottle",
            Self::Glass => "glass",
            Self::Handle => "handle",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|class| class.name() == name)
    }
}
