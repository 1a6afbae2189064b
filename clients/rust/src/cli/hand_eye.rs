//! `rovis hand-eye`: a folder of the camera's views of a chessboard with the robot's pose at
//! each (`poses.csv`), sent to the CalibrateHandEye RPC with a progress bar; the mount printed,
//! with its uncertainty and each view's fit, and written as a ROS static transform.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use futures::StreamExt;
use rovis_client::{RovisClient, proto as pb};

use super::calibrate::{image, parse_pattern, progress_bar};
use super::print::print_json;

/// Where the camera is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MountArgument {
    /// On the robot's flange, the board fixed in the cell: finds flange_T_camera.
    EyeInHand,
    /// Beside the robot, the board on the flange: finds base_T_camera.
    EyeToHand,
}

/// Hand-eye calibration from the camera's views of a chessboard at several robot poses.
///
/// DIR holds the images and `poses.csv`: a header naming the columns `image,x,y,z,qw,qx,qy,qz`
/// (any order), then one line per view: the image's file name and the robot's base_T_flange
/// when it was taken (metres, a unit quaternion), as the controller reports it. Views of 15
/// or more poses, tilted and turned about different axes, give a good result; the server
/// refuses sets that cannot determine the mount, saying why.
#[derive(Debug, clap::Args)]
pub struct HandEyeArguments {
    /// The camera the views are from (its calibration gives the intrinsics).
    #[arg(long)]
    pub camera: String,
    #[arg(long, value_enum)]
    pub mount: MountArgument,
    /// Inner corners per row and column, like 9x6.
    #[arg(long, value_name = "COLUMNSxROWS", value_parser = parse_pattern)]
    pub pattern: (u32, u32),
    /// Side of a square in metres.
    #[arg(long = "square", value_name = "METRES")]
    pub square_m: f64,
    /// The folder of images and poses.csv.
    #[arg(long, value_name = "DIR")]
    pub samples: PathBuf,
    /// How well the robot knows its flange's pose, per axis (0: the server's 0.1 mm, 0.02°).
    #[arg(long, default_value_t = 0.0, value_name = "MM")]
    pub robot_sigma_mm: f64,
    #[arg(long, default_value_t = 0.0, value_name = "DEGREES")]
    pub robot_sigma_deg: f64,
    /// Keep the result as the camera's mount (in the server's database, across restarts).
    #[arg(long)]
    pub store: bool,
    /// Write the result as a ROS static transform (YAML) to FILE.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// The samples of `poses.csv` in `folder`, images read.
fn samples(folder: &Path) -> anyhow::Result<Vec<pb::HandEyeSample>> {
    let list = folder.join("poses.csv");
    let text = std::fs::read_to_string(&list)
        .with_context(|| format!("cannot read {}", list.display()))?;
    let mut lines = text.lines().filter(|line| !line.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .with_context(|| format!("{} is empty", list.display()))?
        .split(',')
        .map(str::trim)
        .collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|column| *column == name)
            .with_context(|| {
                format!(
                    "{}: the header has no column '{name}' (it needs image,x,y,z,qw,qx,qy,qz)",
                    list.display()
                )
            })
    };
    let image_column = column("image")?;
    let numbers = ["x", "y", "z", "qw", "qx", "qy", "qz"]
        .map(column)
        .into_iter()
        .collect::<anyhow::Result<Vec<usize>>>()?;
    lines
        .enumerate()
        .map(|(index, line)| {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let at = |position: usize| {
                fields.get(position).copied().with_context(|| {
                    format!("{} line {}: too few columns", list.display(), index + 2)
                })
            };
            let value = |position: usize| -> anyhow::Result<f64> {
                let text = at(position)?;
                text.parse().with_context(|| {
                    format!(
                        "{} line {}: '{text}' is not a number",
                        list.display(),
                        index + 2
                    )
                })
            };
            let mut values = [0.0; 7];
            for (value_of, &position) in values.iter_mut().zip(&numbers) {
                *value_of = value(position)?;
            }
            let name = at(image_column)?.to_owned();
            let path = folder.join(&name);
            Ok(pb::HandEyeSample {
                base_t_flange: Some(super::parse::pose(values)),
                image: Some(image(&path)?),
                name,
            })
        })
        .collect()
}

/// `rovis hand-eye`.
pub async fn hand_eye(
    client: &RovisClient,
    arguments: HandEyeArguments,
    json: bool,
) -> anyhow::Result<()> {
    let samples = samples(&arguments.samples)?;
    if samples.is_empty() {
        bail!("{}/poses.csv lists no views", arguments.samples.display());
    }
    let total = samples.len() as u64;
    let request = pb::CalibrateHandEyeRequest {
        camera_id: arguments.camera,
        mount: match arguments.mount {
            MountArgument::EyeInHand => pb::HandEyeMount::EyeInHand,
            MountArgument::EyeToHand => pb::HandEyeMount::EyeToHand,
        } as i32,
        pattern: Some(pb::ChessboardPattern {
            columns: arguments.pattern.0,
            rows: arguments.pattern.1,
            square_m: arguments.square_m,
        }),
        samples,
        corner_sigma_px: 0.0,
        robot_sigma_mm: arguments.robot_sigma_mm,
        robot_sigma_deg: arguments.robot_sigma_deg,
        store: arguments.store,
    };
    let mut events = client.calibrate_hand_eye(request).await?;
    let progress = progress_bar(total, "views", json);
    let mut verdicts = Vec::new();
    let mut result = None;
    while let Some(event) = events.next().await {
        let event = event.map_err(rovis_client::ClientError::from)?;
        match event.event {
            Some(pb::calibrate_hand_eye_response::Event::Sample(verdict)) => {
                progress.inc(1);
                verdicts.push(verdict);
            }
            Some(pb::calibrate_hand_eye_response::Event::Result(done)) => result = Some(done),
            None => {}
        }
    }
    progress.finish_and_clear();
    let result = result.context("the server ended the stream without a result")?;
    if let Some(path) = &arguments.output {
        std::fs::write(path, &result.ros_yaml)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if json {
        return print_json(&serde_json::json!({ "samples": verdicts, "result": result }));
    }
    let transform = result.transform.unwrap_or_default();
    let (t, q) = (
        transform.translation.unwrap_or_default(),
        transform.rotation.unwrap_or_default(),
    );
    println!(
        "{}_T_{}: translation ({:.2}, {:.2}, {:.2}) mm, rotation (w {:.6}, x {:.6}, y {:.6}, z {:.6})",
        result.parent_frame,
        result.child_frame,
        t.x * 1e3,
        t.y * 1e3,
        t.z * 1e3,
        q.w,
        q.x,
        q.y,
        q.z
    );
    println!(
        "1σ: {:.4}° rotation, {:.3} mm translation; RMS reprojection error {:.3} px over {} views",
        result.sigma_rotation_deg,
        result.sigma_translation_mm,
        result.rms_px,
        verdicts.len()
    );
    // A view far above the others is a bad sample: a wrong pose, a blurred board.
    let mut sorted = result.sample_rms_px.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    for (verdict, rms) in verdicts.iter().zip(&result.sample_rms_px) {
        if *rms > 2.0 * median && *rms > 0.5 {
            println!(
                "view {} fits worse than the others ({rms:.3} px, median {median:.3} px): check its pose",
                verdict.name
            );
        }
    }
    println!(
        "ROS: static_transform_publisher {}",
        result.ros_static_transform
    );
    if result.stored {
        println!("stored as the camera's mount");
    }
    if let Some(path) = &arguments.output {
        println!("wrote {}", path.display());
    }
    Ok(())
}
