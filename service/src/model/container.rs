//! A container of the World Model as the service holds it: its geometry and its marker
//! model's features, computed once.

use opencv::core::Mat;
use rovis_vision::container::{ContainerGeometry, MarkerModel};
use rovis_vision::encoding::{self, ImageFormat};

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
#[derive(Debug)]
pub struct ContainerEntry {
    pub name: String,
    pub description: String,
    pub origin: Origin,
    pub geometry: ContainerGeometry,
    pub model: MarkerModel,
    pub model_png: Vec<u8>,
    pub created_at_ms: i64,
}

impl ContainerEntry {
    /// Computes the model's features (CPU work: seconds for a very large model image).
    /// `model_png` is the image as stored, when it was read from the store; otherwise the
    /// image is encoded once here.
    pub fn new(
        name: String,
        description: String,
        origin: Origin,
        geometry: ContainerGeometry,
        model_image: &Mat,
        model_png: Option<Vec<u8>>,
        created_at_ms: i64,
    ) -> Result<Self, rovis_vision::VisionError> {
        let model = MarkerModel::new(model_image)?;
        let model_png = match model_png {
            Some(png) => png,
            None => encoding::encode(model_image, ImageFormat::Png)?,
        };
        Ok(Self {
            name,
            description,
            origin,
            geometry: geometry.validated()?,
            model,
            model_png,
            created_at_ms,
        })
    }
}
