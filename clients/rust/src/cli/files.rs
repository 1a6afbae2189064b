//! Frames, calibrations and uploads to and from files.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use rovis_client::proto as pb;

/// Frames in JSON output leave out the pixels, which went to files.
pub fn strip_image_data(frame: &mut pb::Frame) {
    for eye_image in &mut frame.images {
        if let Some(image) = &mut eye_image.image {
            image.data.clear();
        }
    }
}

/// Writes an answer's image to `path` (when both are there) and drops its bytes from the
/// answer, which is printed next and should not carry megabytes of base64.
pub fn save_image(image: Option<&mut pb::Image>, path: Option<&Path>) -> anyhow::Result<()> {
    let Some(image) = image else {
        return Ok(());
    };
    if let Some(path) = path {
        std::fs::write(path, &image.data)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    image.data.clear();
    Ok(())
}

pub fn encoding_for(path: &Path) -> anyhow::Result<pb::ImageEncoding> {
    match path
        .extension()
        .and_then(|extension| extension.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(pb::ImageEncoding::Png),
        Some("jpg" | "jpeg") => Ok(pb::ImageEncoding::Jpeg),
        _ => bail!(
            "{}: the file name must end in .png, .jpg or .jpeg",
            path.display()
        ),
    }
}

fn eye_name(eye: i32) -> &'static str {
    match pb::Eye::try_from(eye) {
        Ok(pb::Eye::Right) => "right",
        _ => "left",
    }
}

/// Writes each eye's image; with `per_eye_names`, FILE-left.EXT and FILE-right.EXT.
pub fn write_frame<'a>(
    frame: &'a pb::Frame,
    output: &Path,
    per_eye_names: bool,
) -> anyhow::Result<Vec<(PathBuf, &'a pb::Image)>> {
    let mut written = Vec::new();
    for eye_image in &frame.images {
        let Some(image) = &eye_image.image else {
            continue;
        };
        let path = if per_eye_names {
            with_suffix(output, eye_name(eye_image.eye))
        } else {
            output.to_owned()
        };
        std::fs::write(&path, &image.data)
            .with_context(|| format!("cannot write {}", path.display()))?;
        written.push((path, image));
    }
    if written.is_empty() {
        bail!("the server sent a frame without images");
    }
    Ok(written)
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .and_then(|stem| stem.to_str())
        .unwrap_or("frame");
    let extension = path
        .extension()
        .and_then(|extension| extension.to_str())
        .unwrap_or("png");
    path.with_file_name(format!("{stem}-{suffix}.{extension}"))
}

/// Writes a calibration's OpenCV YAML files into `directory` (created when missing).
pub fn write_calibration(
    response: &pb::GetCalibrationResponse,
    directory: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(directory)
        .with_context(|| format!("cannot create {}", directory.display()))?;
    let mut written = Vec::new();
    for (name, text) in [
        ("intrinsics.yml", &response.intrinsics_yml),
        ("extrinsics.yml", &response.extrinsics_yml),
    ] {
        if text.is_empty() {
            continue;
        }
        let path = directory.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// A stereo pair of image files with its calibration files (a folder's *.yml/*.yaml, or one file).
pub fn uploaded_pair(
    left: &Path,
    right: &Path,
    calibration: &Path,
) -> anyhow::Result<pb::UploadedStereoPair> {
    let image = |path: &Path| -> anyhow::Result<pb::Image> {
        Ok(pb::Image {
            encoding: encoding_for(path)? as i32,
            width: 0,
            height: 0,
            data: std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?,
        })
    };
    let paths: Vec<PathBuf> = if calibration.is_dir() {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(calibration)
            .with_context(|| format!("cannot read {}", calibration.display()))?
            .filter_map(|entry| entry.ok().map(|entry| entry.path()))
            .filter(|path| {
                path.extension()
                    .is_some_and(|extension| extension == "yml" || extension == "yaml")
            })
            .collect();
        paths.sort();
        paths
    } else {
        vec![calibration.to_owned()]
    };
    if paths.is_empty() {
        bail!(
            "{} holds no .yml or .yaml calibration file",
            calibration.display()
        );
    }
    let files = paths
        .iter()
        .map(|path| {
            Ok(pb::CalibrationFile {
                name: path
                    .file_name()
                    .map(|name| name.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                text: std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read {}", path.display()))?,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(pb::UploadedStereoPair {
        left: Some(image(left)?),
        right: Some(image(right)?),
        calibration: files,
    })
}
