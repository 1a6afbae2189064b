//! `[storage]`: where the database of what users create lives, and how much of it they may
//! create (what is stored is loaded again at every start; templates are decoded only when used,
//! within a pixel budget).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::{ConfigError, invalid};

/// Where what users create (taught object examples, ...) is kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StorageConfig {
    /// Directory of the SQLite database `rovis.sqlite`, created when missing; a relative path
    /// is relative to the working directory.
    pub data_dir: PathBuf,
    /// Inspection templates at most (each is held in memory as its PNG).
    pub max_templates: usize,
    /// Pixels of one template at most (a template is a part's feature, not a whole frame).
    pub max_template_pixels: u64,
    /// Pixels of the templates held decoded together at most; past it, the least recently
    /// used is dropped and decoded again when an inspection next needs it. Each decoded pixel
    /// costs 3 bytes and about as much again in the searches' derived copies. At least
    /// `max_template_pixels`.
    pub decoded_template_pixels: u64,
    /// Containers created through the API at most (built-in and configured ones not
    /// counted); each one's SIFT features are computed at its first detection after a start
    /// and then held.
    pub max_containers: usize,
    /// Taught object examples at most.
    pub max_examples: usize,
    /// Objects of the World Model's scene at most: past it, the ones seen least recently are
    /// removed (watchers are told why), since a scene nobody looks at again where it holds
    /// objects would otherwise grow for as long as rovisd runs.
    pub max_scene_objects: usize,
}

/// The largest quota any of the counts may be given.
const MAX_QUOTA: usize = 100_000;

/// The largest budget of decoded templates (about 3 GB with their derived copies).
const MAX_DECODED_TEMPLATE_PIXELS: u64 = 500_000_000;

impl Default for StorageConfig {
    fn default() -> Self {
        Self {
            data_dir: PathBuf::from("rovis-data"),
            max_templates: 64,
            max_template_pixels: 4_000_000,
            decoded_template_pixels: 16_000_000,
            max_containers: 64,
            max_examples: 1_000,
            max_scene_objects: 1_000,
        }
    }
}

impl StorageConfig {
    /// The database needs a folder.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        if self.data_dir.as_os_str().is_empty() {
            return Err(invalid(
                "storage.data_dir",
                "is empty; give a directory for the database",
            ));
        }
        for (key, value) in [
            ("storage.max_templates", self.max_templates),
            ("storage.max_containers", self.max_containers),
            ("storage.max_examples", self.max_examples),
            ("storage.max_scene_objects", self.max_scene_objects),
        ] {
            if !(1..=MAX_QUOTA).contains(&value) {
                return Err(invalid(key, format!("{value} is not in 1..{MAX_QUOTA}")));
            }
        }
        if !(1..=rovis_vision::encoding::MAX_DECODED_PIXELS).contains(&self.max_template_pixels) {
            return Err(invalid(
                "storage.max_template_pixels",
                format!(
                    "{} is not in 1..{} (the largest image rovisd decodes)",
                    self.max_template_pixels,
                    rovis_vision::encoding::MAX_DECODED_PIXELS
                ),
            ));
        }
        if !(self.max_template_pixels..=MAX_DECODED_TEMPLATE_PIXELS)
            .contains(&self.decoded_template_pixels)
        {
            return Err(invalid(
                "storage.decoded_template_pixels",
                format!(
                    "{} is not in {}..{MAX_DECODED_TEMPLATE_PIXELS}: it must hold the largest \
                     template (storage.max_template_pixels)",
                    self.decoded_template_pixels, self.max_template_pixels
                ),
            ));
        }
        Ok(())
    }
}
