//! `rovis calibrate`: chessboard pairs from a folder (paired by name or by an OpenCV image
//! list) or from a camera, sent to the Calibrate RPC with a progress bar; the result printed
//! and written as OpenCV YAML.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use rovis_client::{RovisClient, proto as pb};

use super::files::encoding_for;
use super::print::print_json;

/// `9x6` as inner corners per row and per column.
/// The board of `pattern` (inner corners per row and column) and `square_m` squares.
pub fn chessboard(pattern: (u32, u32), square_m: f64) -> pb::ChessboardPattern {
    pb::ChessboardPattern {
        columns: pattern.0,
        rows: pattern.1,
        square_m,
    }
}

pub fn parse_pattern(text: &str) -> Result<(u32, u32), String> {
    let (columns, rows) = text
        .split_once(['x', 'X'])
        .ok_or("expected COLUMNSxROWS of inner corners, like 9x6")?;
    match (columns.trim().parse(), rows.trim().parse()) {
        (Ok(columns), Ok(rows)) => Ok((columns, rows)),
        _ => Err("expected COLUMNSxROWS of inner corners, like 9x6".into()),
    }
}

/// A bar counting `total` `items` (hidden when the output is JSON).
pub fn progress_bar(total: u64, items: &str, json: bool) -> ProgressBar {
    let progress = if json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    progress.set_style(
        ProgressStyle::with_template(&format!("{{bar:40}} {{pos}}/{{len}} {items} {{msg}}"))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress
}

/// Pairs of a folder: `left*` and `right*` files with the same rest of the name.
fn pairs_by_name(folder: &Path) -> anyhow::Result<Vec<(String, PathBuf, PathBuf)>> {
    let mut lefts = Vec::new();
    let mut rights = std::collections::BTreeMap::new();
    for entry in
        std::fs::read_dir(folder).with_context(|| format!("cannot read {}", folder.display()))?
    {
        let path = entry?.path();
        let Some(name) = path
            .file_name()
            .and_then(|name| name.to_str())
            .map(str::to_owned)
        else {
            continue;
        };
        if encoding_for(&path).is_err() {
            continue;
        }
        if let Some(rest) = name.strip_prefix("left") {
            lefts.push((rest.to_owned(), path));
        } else if let Some(rest) = name.strip_prefix("right") {
            rights.insert(rest.to_owned(), path);
        }
    }
    lefts.sort();
    let mut pairs = Vec::new();
    for (rest, left) in lefts {
        match rights.remove(&rest) {
            Some(right) => pairs.push((rest, left, right)),
            None => bail!("{} has no right{rest} to pair with", left.display()),
        }
    }
    if let Some(rest) = rights.keys().next() {
        bail!("right{rest} in {} has no left{rest}", folder.display());
    }
    Ok(pairs)
}

/// Pairs of an OpenCV image list (stereo_calib.xml): names alternate left, right, relative to
/// the list's folder.
fn pairs_from_list(list: &Path) -> anyhow::Result<Vec<(String, PathBuf, PathBuf)>> {
    let text =
        std::fs::read_to_string(list).with_context(|| format!("cannot read {}", list.display()))?;
    let body = text
        .split_once("<imagelist>")
        .and_then(|(_, rest)| rest.split_once("</imagelist>"))
        .map(|(body, _)| body)
        .with_context(|| format!("{}: no <imagelist> element", list.display()))?;
    let names: Vec<&str> = body
        .split_whitespace()
        .map(|name| name.trim_matches('"'))
        .collect();
    if !names.len().is_multiple_of(2) {
        bail!(
            "{}: {} names; a stereo list alternates left and right",
            list.display(),
            names.len()
        );
    }
    let folder = list.parent().unwrap_or(Path::new("."));
    Ok(names
        .chunks_exact(2)
        .map(|pair| {
            (
                pair[0].to_owned(),
                folder.join(pair[0]),
                folder.join(pair[1]),
            )
        })
        .collect())
}

/// An image file as an upload, its encoding from its name.
pub fn image(path: &Path) -> anyhow::Result<pb::Image> {
    Ok(pb::Image {
        encoding: encoding_for(path)? as i32,
        width: 0,
        height: 0,
        data: std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?,
    })
}

/// Stereo calibration from chessboard pairs: a folder (left*/right* pairs, or an OpenCV image
/// list such as stereo_calib.xml) or N pairs captured from a stereo camera, with a progress
/// bar; prints the RMS, epipolar and rectified-row errors.
#[derive(Debug, clap::Args)]
pub struct CalibrateArguments {
    /// Inner corners per row and column, like 9x6.
    #[arg(long, value_name = "COLUMNSxROWS", value_parser = parse_pattern)]
    pub pattern: (u32, u32),
    /// Side of a square in metres.
    #[arg(long = "square", value_name = "METRES")]
    pub square_m: f64,
    /// Folder of left*/right* image pairs...
    #[arg(long, value_name = "DIR", conflicts_with_all = ["list", "camera"])]
    pub images: Option<PathBuf>,
    /// ...or an OpenCV image list (XML) naming left and right images in turn...
    #[arg(long, value_name = "FILE", conflicts_with = "camera")]
    pub list: Option<PathBuf>,
    /// ...or capture pairs from this stereo camera (and store the result as its calibration).
    #[arg(long, requires = "pairs")]
    pub camera: Option<String>,
    /// Pairs to capture from --camera.
    #[arg(long, default_value_t = 0)]
    pub pairs: u32,
    /// Pause between captured pairs (time to move the board), in milliseconds.
    #[arg(long, default_value_t = 500)]
    pub interval_ms: u32,
    /// Store the result of uploaded pairs as this camera's calibration.
    #[arg(long, value_name = "CAMERA", conflicts_with = "camera")]
    pub store: Option<String>,
    /// Write the result as OpenCV YAML (intrinsics.yml, extrinsics.yml) into DIR.
    #[arg(short, long, value_name = "DIR")]
    pub output: Option<PathBuf>,
}

/// `rovis calibrate`.
pub async fn calibrate(
    client: &RovisClient,
    arguments: CalibrateArguments,
    json: bool,
) -> anyhow::Result<()> {
    let files = match (&arguments.list, &arguments.images) {
        (Some(list), _) => pairs_from_list(list)?,
        (None, Some(folder)) => pairs_by_name(folder)?,
        (None, None) => Vec::new(),
    };
    if arguments.camera.is_none() && files.is_empty() {
        bail!(
            "no left*/right* image pairs found; give --images DIR, --list FILE.xml or --camera CAM --pairs N"
        );
    }
    let pairs = files
        .iter()
        .map(|(name, left, right)| {
            Ok(pb::StereoImagePair {
                name: name.clone(),
                left: Some(image(left)?),
                right: Some(image(right)?),
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let total = if pairs.is_empty() {
        arguments.pairs
    } else {
        pairs.len() as u32
    };
    let request = pb::CalibrateRequest {
        pattern: Some(chessboard(arguments.pattern, arguments.square_m)),
        pairs,
        capture_pairs: if arguments.camera.is_some() {
            arguments.pairs
        } else {
            0
        },
        capture_interval_ms: arguments.interval_ms,
        camera_id: arguments.camera.or(arguments.store).unwrap_or_default(),
    };
    let mut events = client.calibrate(request).await?;
    let progress = progress_bar(u64::from(total), "pairs", json);
    let mut verdicts = Vec::new();
    let mut result = None;
    while let Some(event) = events.next().await {
        let event = event.map_err(rovis_client::ClientError::from)?;
        match event.event {
            Some(pb::calibrate_response::Event::Pair(verdict)) => {
                progress.inc(1);
                if !verdict.accepted {
                    progress.println(format!("rejected {}: {}", verdict.name, verdict.reason));
                }
                verdicts.push(verdict);
            }
            Some(pb::calibrate_response::Event::Result(done)) => result = Some(done),
            None => {}
        }
    }
    progress.finish_and_clear();
    let result = result.context("the server ended the stream without a result")?;
    let mut written = Vec::new();
    if let Some(directory) = &arguments.output {
        written = super::files::write_calibration(
            &pb::GetCalibrationResponse {
                calibration: None,
                intrinsics_yml: result.intrinsics_yml.clone(),
                extrinsics_yml: result.extrinsics_yml.clone(),
                hand_eye: None,
                head: None,
            },
            directory,
        )?;
    }
    if json {
        return print_json(&serde_json::json!({ "pairs": verdicts, "result": result }));
    }
    println!(
        "{} of {} pairs used: RMS reprojection error {:.3} px, epipolar error {:.3} px, rectified rows {:.3} px",
        result.pairs_used,
        verdicts.len(),
        result.rms_px,
        result.epipolar_error_px,
        result.rectified_row_error_px
    );
    if let Some(calibration) = &result.calibration {
        super::print::print_calibration(calibration);
    }
    if result.stored {
        println!("stored as the camera's calibration");
    }
    for path in written {
        println!("wrote {}", path.display());
    }
    Ok(())
}
