//! Replays recorded images from a folder, in name order, looping: offline work with real data.

use rovis_vision::stereo::camera_model::CameraCalibration;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use opencv::core::Mat;
use opencv::imgcodecs;
use opencv::prelude::*;

use crate::cameras::driver::{CameraDescription, CameraDriver, Capture, CaptureMetadata, Eye};

/// File endings read as images.
const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "bmp", "tif", "tiff", "ppm", "pgm"];

#[derive(Debug)]
pub struct FilesDriver {
    folder: PathBuf,
    description: String,
    /// From the camera's `calibration` key, when configured.
    calibration: Option<CameraCalibration>,
    /// Each frame: one path per eye.
    frames: Vec<Vec<PathBuf>>,
    next: usize,
    size: (u32, u32),
}

impl FilesDriver {
    pub fn new(folder: &Path, description: &str, calibration: Option<CameraCalibration>) -> Self {
        Self {
            calibration,
            folder: folder.to_owned(),
            description: description.to_owned(),
            frames: Vec::new(),
            next: 0,
            size: (0, 0),
        }
    }
}

/// Lists the frames in a folder: `left*`/`right*` pairs with the same rest of the name make a
/// stereo recording; otherwise every image is a mono frame.
fn list_frames(folder: &Path) -> Result<Vec<Vec<PathBuf>>, String> {
    let entries = std::fs::read_dir(folder)
        .map_err(|error| format!("cannot read folder {}: {error}", folder.display()))?;
    let mut images: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| {
            path.extension()
                .and_then(|extension| extension.to_str())
                .is_some_and(|extension| {
                    IMAGE_EXTENSIONS.contains(&extension.to_ascii_lowercase().as_str())
                })
        })
        .collect();
    images.sort();
    let mut lefts = BTreeMap::new();
    let mut rights = BTreeMap::new();
    for path in &images {
        let name = path
            .file_name()
            .and_then(|name| name.to_str())
            .unwrap_or_default();
        if let Some(rest) = name.strip_prefix("left") {
            lefts.insert(rest.to_owned(), path.clone());
        } else if let Some(rest) = name.strip_prefix("right") {
            rights.insert(rest.to_owned(), path.clone());
        }
    }
    let pairs: Vec<Vec<PathBuf>> = lefts
        .iter()
        .filter_map(|(rest, left)| {
            rights
                .get(rest)
                .map(|right| vec![left.clone(), right.clone()])
        })
        .collect();
    let frames = if pairs.is_empty() {
        images.into_iter().map(|path| vec![path]).collect()
    } else {
        pairs
    };
    if frames.is_empty() {
        return Err(format!(
            "folder {} holds no images ({})",
            folder.display(),
            IMAGE_EXTENSIONS.join(", ")
        ));
    }
    Ok(frames)
}

fn read_image(path: &Path) -> Result<Mat, String> {
    let name = path
        .to_str()
        .ok_or_else(|| format!("{} is not a UTF-8 path", path.display()))?;
    let image = imgcodecs::imread(name, imgcodecs::IMREAD_COLOR)
        .map_err(|error| format!("cannot read {name}: {error}"))?;
    if image.empty() {
        return Err(format!("cannot read {name}: missing or not an image"));
    }
    Ok(image)
}

impl CameraDriver for FilesDriver {
    fn describe(&self) -> CameraDescription {
        CameraDescription {
            driver: "files",
            description: if self.description.is_empty() {
                format!("replay of {}", self.folder.display())
            } else {
                self.description.clone()
            },
            width: self.size.0,
            height: self.size.1,
            eyes: self.frames.first().map_or(1, Vec::len),
            pan_tilt: None,
            calibration: self.calibration.clone(),
        }
    }

    fn open(&mut self) -> Result<(), String> {
        self.frames = list_frames(&self.folder)?;
        self.next %= self.frames.len();
        let first = read_image(&self.frames[0][0])?;
        self.size = (first.cols() as u32, first.rows() as u32);
        Ok(())
    }

    fn capture(&mut self, _needed: Eye) -> Result<Option<Capture>, String> {
        let paths = self
            .frames
            .get(self.next)
            .ok_or("no frames listed; the folder was not opened")?
            .clone();
        self.next = (self.next + 1) % self.frames.len();
        let eyes = paths
            .iter()
            .map(|path| read_image(path))
            .collect::<Result<Vec<_>, _>>()?;
        for (path, image) in paths.iter().zip(&eyes) {
            if (image.cols() as u32, image.rows() as u32) != self.size {
                return Err(format!(
                    "{} is {}x{}, but the recording is {}x{}",
                    path.display(),
                    image.cols(),
                    image.rows(),
                    self.size.0,
                    self.size.1
                ));
            }
        }
        let source = paths
            .iter()
            .filter_map(|path| path.file_name()?.to_str())
            .collect::<Vec<_>>()
            .join(",");
        Ok(Some(Capture {
            eyes,
            metadata: CaptureMetadata {
                source: Some(source),
                ..CaptureMetadata::default()
            },
            captured_at: None,
        }))
    }

    fn close(&mut self) {
        self.frames.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_left_and_right_by_suffix_and_ignores_unpaired() {
        let folder = tempfile::tempdir().unwrap();
        for name in [
            "left01.png",
            "right01.png",
            "left02.png",
            "right02.png",
            "left03.png",
            "notes.txt",
        ] {
            std::fs::write(folder.path().join(name), b"x").unwrap();
        }
        let frames = list_frames(folder.path()).unwrap();
        assert_eq!(frames.len(), 2);
        assert!(frames[0][0].ends_with("left01.png") && frames[0][1].ends_with("right01.png"));
    }

    #[test]
    fn an_empty_folder_is_an_error_that_names_it() {
        let folder = tempfile::tempdir().unwrap();
        let error = list_frames(folder.path()).unwrap_err();
        assert!(error.contains("holds no images"), "{error}");
    }
}
