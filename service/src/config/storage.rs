//! `[storage]`: where the database of what users create lives.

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
}

impl Default for StorageConfig {
    fn default() -> Self {
        Self {
            data_dir: PathBuf::from("rovis-data"),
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
        Ok(())
    }
}
