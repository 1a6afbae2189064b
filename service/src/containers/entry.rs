//! Container entries made and featured: the marker model (SIFT of the model image, up to
//! seconds for a large one) computed when an entry is created, or at its first detection for
//! one read back from the store.

use opencv::core::Mat;
use rovis_vision::container::{ContainerGeometry, MarkerModel};
use rovis_vision::encoding::{self, ImageFormat};

use crate::error::ServiceError;
use crate::model::container::{ContainerEntry, Origin};

/// A new entry with its model's features computed now (CPU work: seconds for a very large
/// model image), refusing a model with too few; the image is encoded once here for the store.
pub fn create(
    name: String,
    description: String,
    origin: Origin,
    geometry: ContainerGeometry,
    model_image: &Mat,
) -> Result<ContainerEntry, rovis_vision::VisionError> {
    let model = MarkerModel::new(model_image)?;
    Ok(ContainerEntry {
        name,
        description,
        origin,
        geometry: geometry.validated()?,
        model_size: (model.width(), model.height()),
        model_features: model.feature_count(),
        model_png: encoding::encode(model_image, ImageFormat::Png)?,
        marker: std::sync::OnceLock::from(Ok(model)),
        created_at_ms: 0,
    })
}

/// The entry's marker model, computed on first use (CPU work: call it on the pool).
/// Concurrent first uses wait for one computation. A stored model image that no longer decodes
/// is the server's fault, not the caller's: INTERNAL, with the cause in the log.
pub fn marker(entry: &ContainerEntry) -> Result<&MarkerModel, ServiceError> {
    entry
        .marker
        .get_or_init(|| {
            let model =
                encoding::decode(&entry.model_png).and_then(|image| MarkerModel::new(&image));
            if let Ok(model) = &model {
                tracing::info!(
                    container = %entry.name,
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
                entry.name
            ))
        })
}

/// Whether the marker model has been computed.
#[cfg(test)]
pub fn is_featured(entry: &ContainerEntry) -> bool {
    entry.marker.get().is_some()
}
