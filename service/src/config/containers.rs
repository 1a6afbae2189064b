//! `[[containers]]`: containers of the World Model written in the config file, so that a fleet
//! of cells can share them as code. Each names a model image file, the marker's printed size and
//! the container's box in the marker's frame (origin at the marker's centre, x along its image's
//! columns, y along its rows, z into it; metres, Rodrigues radians).

use std::path::PathBuf;

use nalgebra::Vector3;
use rovis_vision::container::ContainerGeometry;
use rovis_vision::container::box_roi::BoxPose;
use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid, is_safe_name};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContainerConfig {
    /// Name used in requests: lowercase letters, digits, '-' and '_'.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// The model image (PNG or JPEG): the marker as printed; a relative path is relative to the
    /// working directory.
    pub model: PathBuf,
    /// The marker's printed width and height.
    pub marker_size_m: [f64; 2],
    pub box_center_m: [f64; 3],
    pub box_size_m: [f64; 3],
    #[serde(default)]
    pub box_rotation: [f64; 3],
}

impl ContainerConfig {
    pub fn geometry(&self) -> ContainerGeometry {
        ContainerGeometry {
            marker_width_m: self.marker_size_m[0],
            marker_height_m: self.marker_size_m[1],
            box_in_marker: BoxPose {
                center_m: Vector3::from(self.box_center_m),
                rotation: Vector3::from(self.box_rotation),
                size_m: Vector3::from(self.box_size_m),
            },
        }
    }

    /// Checks the name, the geometry and that the model file exists; its content (a decodable
    /// image with enough features) is checked when the server loads it.
    pub(super) fn validate(&self, index: usize) -> Result<(), ConfigError> {
        let key = |field: &str| format!("containers[{index}].{field}");
        if !is_safe_name(&self.name) {
            return Err(invalid(
                key("name"),
                format!(
                    "'{}' must be 1..64 lowercase letters, digits, '-' or '_'",
                    self.name
                ),
            ));
        }
        self.geometry()
            .validated()
            .map_err(|error| invalid(key("marker_size_m / box_*"), error.to_string()))?;
        if !self.model.is_file() {
            return Err(invalid(
                key("model"),
                format!("{} is not a readable file", self.model.display()),
            ));
        }
        Ok(())
    }
}
