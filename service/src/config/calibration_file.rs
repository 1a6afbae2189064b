//! A camera's calibration from its `calibration` key: the YAML files of a folder, or one file,
//! read and handed to the vision crate's parsers.

use std::path::Path;

use rovis_vision::stereo::calibration_files::from_named_texts;
use rovis_vision::stereo::camera_model::CameraCalibration;

/// Reads the calibration at `path`; the error names the file or key at fault.
pub fn load(path: &Path) -> Result<CameraCalibration, String> {
    let read = |file: &Path| {
        std::fs::read_to_string(file)
            .map_err(|error| format!("cannot read {}: {error}", file.display()))
    };
    let name_of = |file: &Path| {
        file.file_name()
            .map(|name| name.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let files: Vec<(String, String)> = if path.is_dir() {
        let entries = std::fs::read_dir(path)
            .map_err(|error| format!("cannot read the folder {}: {error}", path.display()))?;
        let mut files = Vec::new();
        for entry in entries {
            let file = entry
                .map_err(|error| format!("cannot read the folder {}: {error}", path.display()))?
                .path();
            let name = name_of(&file);
            if name.ends_with(".yml") || name.ends_with(".yaml") {
                files.push((name, read(&file)?));
            }
        }
        files.sort();
        files
    } else {
        vec![(name_of(path), read(path)?)]
    };
    from_named_texts(&files, None, &path.display().to_string())
        .map_err(|error| format!("{}: {error}", path.display()))
}
