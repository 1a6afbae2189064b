//! A container of the World Model as the service holds it: its geometry, its model image, and
//! the slot its marker model is kept in once `containers::entry` has computed it (SIFT is the
//! domain's work, not this module's).

use std::sync::OnceLock;

use rovis_vision::container::box_roi::{BoxPose, ProjectedBox};
use rovis_vision::container::{ContainerGeometry, Detection, MarkerModel, MarkerPose};
use rovis_vision::encoding;

/// Where an entry comes from; only stored ones can be deleted through the API.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    BuiltIn,
    Config,
    Stored,
}

impl Origin {
    pub fn describe(self) -> &'static str {
        match self {
            Origin::BuiltIn => "built into rovisd",
            Origin::Config => "defined in the config file",
            Origin::Stored => "stored",
        }
    }
}

/// A container ready for detection.
///
/// A container read back from the store gets its marker model (SIFT of the model image, up
/// to seconds for a large one) only when a detection first needs it: the store keeps the
/// model's size and feature count, so a start with many stored containers runs no SIFT and
/// holds none of their features until they are used.
#[derive(Debug)]
pub struct ContainerEntry {
    pub name: String,
    pub description: String,
    pub origin: Origin,
    pub geometry: ContainerGeometry,
    /// The model image's width and height, pixels.
    pub model_size: (u32, u32),
    /// The model's SIFT features, as counted when the container was created.
    pub model_features: usize,
    /// The marker model, computed at the first detection (`containers::entry::marker`).
    pub(crate) marker: OnceLock<Result<MarkerModel, String>>,
    pub model_png: Vec<u8>,
    pub created_at_ms: i64,
}

impl ContainerEntry {
    /// A container whose model was accepted when it was created: its features are computed
    /// at the first detection. The PNG's header must still give a size.
    pub fn stored(
        name: String,
        description: String,
        geometry: ContainerGeometry,
        model_png: Vec<u8>,
        model_features: usize,
        created_at_ms: i64,
    ) -> Result<Self, rovis_vision::VisionError> {
        Ok(Self {
            name,
            description,
            origin: Origin::Stored,
            geometry: geometry.validated()?,
            model_size: encoding::claimed_size(&model_png)?,
            model_features,
            marker: OnceLock::new(),
            model_png,
            created_at_ms,
        })
    }
}

/// A container found in one image, posed when the eye was calibrated.
#[derive(Debug)]
pub struct Located {
    pub detection: Detection,
    pub posed: Option<Posed>,
}

#[derive(Debug)]
pub struct Posed {
    pub marker: MarkerPose,
    /// The container's box in the eye's optical frame.
    pub box_pose: BoxPose,
    pub projected: ProjectedBox,
}
