//! `rovis hand-eye` and `rovis calibrate-head`: a folder of the camera's views of a chessboard
//! with the robot's (or the head's) pose at each (`poses.csv`), sent to CalibrateHandEye (or
//! CalibratePanTilt) with a progress bar; the mount printed with its uncertainty and each view's
//! fit and written as a ROS static transform (or the head's axes printed).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use futures::StreamExt;
use rovis_client::{RovisClient, proto as pb};

use super::calibrate::{chessboard, image, parse_pattern, progress_bar};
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
    /// For a camera on a pan-tilt head beside the robot: the head's pan and tilt while the
    /// views were taken (degrees); required for such a camera.
    #[arg(long, value_name = "PAN,TILT", value_parser = super::parse::parse_pan_tilt, allow_hyphen_values = true)]
    pub head_pose: Option<pb::PanTiltPose>,
    /// Keep the result as the camera's mount (in the server's database, across restarts).
    #[arg(long)]
    pub store: bool,
    /// Write the result as a ROS static transform (YAML) to FILE.
    #[arg(short, long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// `poses.csv` in `folder`: per line its `image` (read) and the numbers of `columns`, in that
/// order whatever the header's.
fn read_views<const N: usize>(
    folder: &Path,
    columns: [&str; N],
) -> anyhow::Result<Vec<(String, [f64; N], pb::Image)>> {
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
                    "{}: the header has no column '{name}' (it needs image,{})",
                    list.display(),
                    columns.join(",")
                )
            })
    };
    let image_column = column("image")?;
    let numbers = columns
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
            let mut values = [0.0; N];
            for (value, &position) in values.iter_mut().zip(&numbers) {
                let text = at(position)?;
                *value = text.parse().with_context(|| {
                    format!(
                        "{} line {}: '{text}' is not a number",
                        list.display(),
                        index + 2
                    )
                })?;
            }
            let name = at(image_column)?.to_owned();
            let read = image(&folder.join(&name))?;
            Ok((name, values, read))
        })
        .collect()
}

/// The hand-eye samples of `poses.csv` in `folder`.
fn samples(folder: &Path) -> anyhow::Result<Vec<pb::HandEyeSample>> {
    Ok(read_views(folder, ["x", "y", "z", "qw", "qx", "qy", "qz"])?
        .into_iter()
        .map(|(name, values, image)| pb::HandEyeSample {
            base_t_flange: Some(super::parse::pose(values)),
            image: Some(image),
            name,
        })
        .collect())
}

/// Follows a calibration's stream with a progress bar: the verdict of each view, then the
/// result (`split` tells them apart).
async fn follow<E, R>(
    mut events: tonic::Streaming<E>,
    total: u64,
    json: bool,
    split: impl Fn(E) -> Option<Result<pb::HandEyeSampleVerdict, R>>,
) -> anyhow::Result<(Vec<pb::HandEyeSampleVerdict>, R)> {
    let progress = progress_bar(total, "views", json);
    let mut verdicts = Vec::new();
    let mut result = None;
    while let Some(event) = events.next().await {
        match split(event.map_err(rovis_client::ClientError::from)?) {
            Some(Ok(verdict)) => {
                progress.inc(1);
                verdicts.push(verdict);
            }
            Some(Err(done)) => result = Some(done),
            None => {}
        }
    }
    progress.finish_and_clear();
    let result = result.context("the server ended the stream without a result")?;
    Ok((verdicts, result))
}

/// Names the views that fit far worse than the others: a wrong pose, a blurred board.
fn report_bad_views(verdicts: &[pb::HandEyeSampleVerdict], sample_rms_px: &[f64]) {
    let mut sorted = sample_rms_px.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    for (verdict, rms) in verdicts.iter().zip(sample_rms_px) {
        if *rms > 2.0 * median && *rms > 0.5 {
            println!(
                "view {} fits worse than the others ({rms:.3} px, median {median:.3} px): check its pose",
                verdict.name
            );
        }
    }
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
        pattern: Some(chessboard(arguments.pattern, arguments.square_m)),
        samples,
        corner_sigma_px: 0.0,
        robot_sigma_mm: arguments.robot_sigma_mm,
        robot_sigma_deg: arguments.robot_sigma_deg,
        store: arguments.store,
        head_pose: arguments.head_pose,
    };
    let events = client.calibrate_hand_eye(request).await?;
    let (verdicts, result) = follow(events, total, json, |event| match event.event? {
        pb::calibrate_hand_eye_response::Event::Sample(verdict) => Some(Ok(verdict)),
        pb::calibrate_hand_eye_response::Event::Result(done) => Some(Err(done)),
    })
    .await?;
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
    report_bad_views(&verdicts, &result.sample_rms_px);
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

/// The pan-tilt head's chain from the camera's views of a fixed chessboard at several head
/// poses.
///
/// DIR holds the images and `poses.csv`: a header naming the columns `image,pan,tilt` (any
/// order), then one line per view: the image's file name and the head's pan and tilt in
/// degrees when it was taken. Views at 15 or so poses, pans and tilts each spread over the
/// range where the board stays in view, give a good result; the server refuses sets that
/// cannot show an axis, saying why.
#[derive(Debug, clap::Args)]
pub struct HeadArguments {
    /// The camera whose head turns (its calibration gives the intrinsics).
    #[arg(long)]
    pub camera: String,
    /// Inner corners per row and column, like 9x6.
    #[arg(long, value_name = "COLUMNSxROWS", value_parser = parse_pattern)]
    pub pattern: (u32, u32),
    /// Side of a square in metres.
    #[arg(long = "square", value_name = "METRES")]
    pub square_m: f64,
    /// The folder of images and poses.csv.
    #[arg(long, value_name = "DIR")]
    pub samples: PathBuf,
    /// Keep the chain as the camera's head (in the server's database, across restarts): its
    /// base frame then follows the head.
    #[arg(long)]
    pub store: bool,
}

/// `rovis calibrate-head`.
pub async fn calibrate_head(
    client: &RovisClient,
    arguments: HeadArguments,
    json: bool,
) -> anyhow::Result<()> {
    let samples: Vec<pb::PanTiltSample> = read_views(&arguments.samples, ["pan", "tilt"])?
        .into_iter()
        .map(|(name, [pan_deg, tilt_deg], image)| pb::PanTiltSample {
            pose: Some(pb::PanTiltPose { pan_deg, tilt_deg }),
            image: Some(image),
            name,
        })
        .collect();
    if samples.is_empty() {
        bail!("{}/poses.csv lists no views", arguments.samples.display());
    }
    let total = samples.len() as u64;
    let request = pb::CalibratePanTiltRequest {
        camera_id: arguments.camera,
        pattern: Some(chessboard(arguments.pattern, arguments.square_m)),
        samples,
        corner_sigma_px: 0.0,
        store: arguments.store,
    };
    let events = client.calibrate_pan_tilt(request).await?;
    let (verdicts, result) = follow(events, total, json, |event| match event.event? {
        pb::calibrate_pan_tilt_response::Event::Sample(verdict) => Some(Ok(verdict)),
        pb::calibrate_pan_tilt_response::Event::Result(done) => Some(Err(done)),
    })
    .await?;
    if json {
        return print_json(&serde_json::json!({ "samples": verdicts, "result": result }));
    }
    let axis = |name: &str, axis: Option<pb::HeadAxis>, offset_mm: f64| {
        let axis = axis.unwrap_or_default();
        let (d, p) = (
            axis.direction.unwrap_or_default(),
            axis.point_m.unwrap_or_default(),
        );
        println!(
            "{name} axis: direction ({:.5}, {:.5}, {:.5}) through ({:.2}, {:.2}, {:.2}) mm, {offset_mm:.2} mm from the optical centre",
            d.x,
            d.y,
            d.z,
            p.x * 1e3,
            p.y * 1e3,
            p.z * 1e3
        );
    };
    axis("pan", result.pan_axis, result.pan_offset_mm);
    axis("tilt", result.tilt_axis, result.tilt_offset_mm);
    println!(
        "the camera's pose at the head's worst pose: 1σ {:.4}° rotation, {:.3} mm translation; RMS reprojection error {:.3} px over {} views",
        result.worst_sigma_rotation_deg,
        result.worst_sigma_translation_mm,
        result.rms_px,
        verdicts.len()
    );
    report_bad_views(&verdicts, &result.sample_rms_px);
    if result.stored {
        println!("stored as the camera's head");
    }
    Ok(())
}
