//! A container of the World Model as the service holds it: its geometry and its marker
//! model, whose features are computed once, when first needed.

use std::sync::OnceLock;

use opencv::core::Mat;
use rovis_vision::container::{ContainerGeometry, MarkerModel};
use rovis_vision::encoding::{self, ImageFormat};

use crate::error::ServiceError;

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
    model: OnceLock<Result<MarkerModel, String>>,
    pub model_png: Vec<u8>,
    pub created_at_ms: i64,
}

impl ContainerEntry {
    /// Computes the model's features now (CPU work: seconds for a very large model image),
    /// refusing a model with too few; the image is encoded once here for the store.
    pub fn new(
        name: String,
        description: String,
        origin: Origin,
        geometry: ContainerGeometry,
        model_image: &Mat,
    ) -> Result<Self, rovis_vision::VisionError> {
        let model = MarkerModel::new(model_image)?;
        Ok(Self {
            name,
            description,
            origin,
            geometry: geometry.validated()?,
            model_size: (model.width(), model.height()),
            model_features: model.feature_count(),
            model_png: encoding::encode(model_image, ImageFormat::Png)?,
            model: OnceLock::from(Ok(model)),
            created_at_ms: 0,
        })
    }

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
            model: OnceLock::new(),
            model_png,
            created_at_ms,
        })
    }

    /// Whether the marker model has been computed.
    #[cfg(test)]
    pub fn is_featured(&self) -> bool {
        self.model.get().is_some()
    }

    /// The marker model, computed on first use (CPU work: call it on the pool). Concurrent
    /// first uses wait for one computation. A stored model image that no longer decodes is
    /// the server's fault, not the caller's: INTERNAL, with the cause in the log.
    pub fn model(&self) -> Result<&MarkerModel, ServiceError> {
        self.model
            .get_or_init(|| {
                let model = encoding::decode(&self.model_png).and_then(|image| MarkerModel::new(&image));
                if let Ok(model) = &model {
                    tracing::info!(
                        container = %self.name,
                        features = model.feature_count(),
                        "container model featured at first use"
                    );
                }
                model.map_err(|error| error.to_string())
            })
            .as_ref()
            .map_err(|error| {
                ServiceError::Internal(format!(
                    "the stored model image of container '{}' no longer gives a marker model: {error}",
                    self.name
                ))
            })
    }
}
