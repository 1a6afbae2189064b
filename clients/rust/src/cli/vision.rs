//! The vision commands: the ROI from a click or a container, segmentation with its pictures,
//! reconstruction, tracking, and teaching the recogniser.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use futures::StreamExt;
use rovis_client::{RovisClient, proto as pb};

use super::parse::{
    ClassArgument, EyeArgument, SourceArguments, ThresholdArguments, frame_source, parse_interval,
    parse_point, parse_point3, parse_rect,
};
use super::print::{print_json, print_segmentation, show};

/// Writes the overlay and masks the response carries to files (and drops their bytes from
/// the printed response), then prints it.
fn show_segmentation(
    mut response: pb::SegmentAndRecognizeResponse,
    overlay: Option<&Path>,
    masks: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    super::files::save_image(response.overlay.as_mut(), overlay)?;
    let mut written = 0;
    if let Some(directory) = masks {
        std::fs::create_dir_all(directory)
            .with_context(|| format!("cannot create {}", directory.display()))?;
        for (index, object) in response.objects.iter_mut().enumerate() {
            if let Some(mask) = object.mask.as_mut() {
                let path =
                    directory.join(format!("object-{}-{}.png", index + 1, object.class_name));
                std::fs::write(&path, &mask.data)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                mask.data.clear();
                written += 1;
            }
        }
    }
    if json {
        print_json(&response)?;
    } else {
        print_segmentation(&response, overlay);
        if let Some(directory) = masks {
            println!("{written} mask(s) written to {}", directory.display());
        }
    }
    Ok(())
}

/// Prints the tracking stream as it comes: a line per frame, or a JSON object per line.
async fn follow_track(
    client: &RovisClient,
    request: pb::TrackSegmentationRequest,
    json: bool,
) -> anyhow::Result<()> {
    let mut updates = client.track_segmentation(request).await?;
    while let Some(update) = updates.next().await {
        let update = update.map_err(rovis_client::ClientError::from)?;
        if json {
            println!("{}", serde_json::to_string(&update)?);
            continue;
        }
        let objects: Vec<String> = update
            .objects
            .iter()
            .map(|tracked| {
                let object = tracked.object.clone().unwrap_or_default();
                let interval = object.hue_interval.unwrap_or_default();
                format!(
                    "#{} {} {}..{} I={} {}",
                    tracked.id,
                    object.class_name,
                    interval.lo,
                    interval.hi,
                    object
                        .uncertainty
                        .map_or("-".to_owned(), |value| format!("{value:.3}")),
                    if tracked.locked {
                        format!("locked, {} moves", tracked.iterations)
                    } else {
                        "acquired".to_owned()
                    }
                )
            })
            .collect();
        println!(
            "frame {:>6} {:>6.1} ms{} {}{}",
            update.frame_sequence,
            update.processing_ms,
            match (update.full_sweep, update.dim_light) {
                (true, true) => " sweep, dim light",
                (true, false) => " sweep",
                (false, true) => " dim light",
                (false, false) => "      ",
            },
            if objects.is_empty() {
                "no objects".to_owned()
            } else {
                objects.join(" | ")
            },
            if update.retired_ids.is_empty() {
                String::new()
            } else {
                format!(" (retired {:?})", update.retired_ids)
            }
        );
    }
    Ok(())
}

/// The region of interest around the object under a click on the image ("I want this
/// drink"), or of a container's 3D box projected into the image.
#[derive(Debug, clap::Args)]
pub struct RoiArguments {
    /// Where the user clicked, in image pixels.
    #[arg(long, value_name = "U,V", value_parser = parse_point, required_unless_present_any = ["box_center", "container"])]
    click: Option<pb::Point2>,
    /// Or a container of the World Model (see `rovis container list`), detected in the frame.
    #[arg(long, value_name = "NAME", conflicts_with_all = ["click", "box_center"])]
    container: Option<String>,
    /// Or a container's box: its centre in the left eye's frame (metres; x right, y down, z forward).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point3, conflicts_with = "click", requires = "box_size", allow_hyphen_values = true)]
    box_center: Option<pb::Point3>,
    /// The box's edge lengths along its axes, in metres.
    #[arg(long, value_name = "W,H,D", value_parser = parse_point3, requires = "box_center")]
    box_size: Option<pb::Point3>,
    /// The box's orientation as a Rodrigues vector in radians (default: aligned with the camera).
    #[arg(long, value_name = "RX,RY,RZ", value_parser = parse_point3, requires = "box_center", allow_hyphen_values = true)]
    box_rotation: Option<pb::Point3>,
    #[command(flatten)]
    source: SourceArguments,
    /// Margin around the object (or box) in pixels.
    #[arg(long, default_value_t = 25)]
    margin: u32,
}

/// `rovis roi`.
pub async fn roi(client: &RovisClient, arguments: RoiArguments, json: bool) -> anyhow::Result<()> {
    let RoiArguments {
        click,
        container: container_name,
        box_center,
        box_size,
        box_rotation,
        source,
        margin,
    } = arguments;
    let request = pb::DefineRoiRequest {
        source: Some(frame_source(source)?),
        click,
        margin_px: margin,
        container: box_center.map(|center| pb::ContainerBox {
            center_m: Some(center),
            rotation: box_rotation,
            size_m: box_size,
        }),
        container_name: container_name.unwrap_or_default(),
        ..Default::default()
    };
    let response = client.define_roi(request).await?;
    show(json, &response, super::print::print_roi)
}

/// Find and recognise uniformly coloured objects in a region of interest (ROVIS closed loop).
#[derive(Debug, clap::Args)]
pub struct SegmentArguments {
    #[command(flatten)]
    source: SourceArguments,
    /// Region of interest in image pixels.
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
    roi: pb::Rect,
    #[command(flatten)]
    thresholds: ThresholdArguments,
    /// Refine each interval's width too (a quarter to twice --width), for objects whose
    /// hues spread wider or narrower than the width.
    #[arg(long)]
    refine_width: bool,
    /// Open loop: segment with this fixed hue interval instead.
    #[arg(long, value_name = "LO,HI", value_parser = parse_interval)]
    open_loop: Option<pb::HueInterval>,
    /// Also print the uncertainty curve I(i).
    #[arg(long)]
    curve: bool,
    /// Write a PNG of the ROI with the results drawn on it.
    #[arg(long, value_name = "FILE")]
    overlay: Option<PathBuf>,
    /// Write each object's silhouette as DIR/object-N-CLASS.png (its bounding box, 255 inside).
    #[arg(long, value_name = "DIR")]
    masks: Option<PathBuf>,
}

/// `rovis segment`.
pub async fn segment(
    client: &RovisClient,
    arguments: SegmentArguments,
    json: bool,
) -> anyhow::Result<()> {
    let SegmentArguments {
        source,
        roi,
        thresholds,
        refine_width,
        open_loop,
        curve,
        overlay,
        masks,
    } = arguments;
    let request = pb::SegmentAndRecognizeRequest {
        source: Some(frame_source(source)?),
        roi: Some(roi),
        width: thresholds.width,
        open_loop,
        s_min: thresholds.s_min,
        v_min: thresholds.v_min,
        return_curve: curve,
        return_overlay: overlay.is_some(),
        refine_width,
        return_masks: masks.is_some(),
    };
    let response = client.segment_and_recognize(request).await?;
    show_segmentation(response, overlay.as_deref(), masks.as_deref(), json)
}

/// Recognised objects in 3D from a stereo pair: a stereo camera's newest pair, or two image
/// files with their calibration. Positions in the left camera's frame, millimetres.
#[derive(Debug, clap::Args)]
pub struct ReconstructArguments {
    /// A stereo camera...
    #[arg(long, required_unless_present = "left", conflicts_with_all = ["left", "right", "calibration"])]
    camera: Option<String>,
    /// ...or a left image file...
    #[arg(long, value_name = "FILE", requires_all = ["right", "calibration"])]
    left: Option<PathBuf>,
    /// ...its right image...
    #[arg(long, value_name = "FILE")]
    right: Option<PathBuf>,
    /// ...and their calibration: a folder with intrinsics.yml + extrinsics.yml (or ROS
    /// left.yaml + right.yaml), or one YAML file.
    #[arg(long, value_name = "PATH")]
    calibration: Option<PathBuf>,
    /// Region of interest in the left image...
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect, required_unless_present = "click")]
    roi: Option<pb::Rect>,
    /// ...or the ROI around the object under this click.
    #[arg(long, value_name = "U,V", value_parser = parse_point, conflicts_with = "roi")]
    click: Option<pb::Point2>,
    #[command(flatten)]
    thresholds: ThresholdArguments,
    /// Open loop: segment with this fixed hue interval instead.
    #[arg(long, value_name = "LO,HI", value_parser = parse_interval)]
    open_loop: Option<pb::HueInterval>,
    /// For a camera on the robot's arm: the flange's pose (base_T_flange) when the pair was
    /// taken, metres and a unit quaternion; the answer then has base-frame positions too.
    #[arg(long, value_name = "X,Y,Z,QW,QX,QY,QZ", value_parser = super::parse::parse_pose, allow_hyphen_values = true)]
    robot_pose: Option<pb::Transform>,
    /// How well the robot knows that pose, per axis (0: the server's 0.1 mm, 0.02°).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "MM",
        requires = "robot_pose"
    )]
    robot_sigma_mm: f64,
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "DEGREES",
        requires = "robot_pose"
    )]
    robot_sigma_deg: f64,
    /// Leave the World Model's scene as it is (`rovis scene`): a look that neither merges into
    /// it nor counts as a view that missed what it did not find.
    #[arg(long)]
    leave_scene: bool,
}

/// `rovis reconstruct`.
pub async fn reconstruct(
    client: &RovisClient,
    arguments: ReconstructArguments,
    json: bool,
) -> anyhow::Result<()> {
    let ReconstructArguments {
        camera,
        left,
        right,
        calibration,
        roi,
        click,
        thresholds,
        open_loop,
        robot_pose,
        robot_sigma_mm,
        robot_sigma_deg,
        leave_scene,
    } = arguments;
    let source = match (camera, left, right, calibration) {
        (Some(camera), ..) => pb::reconstruct_request::Source::CameraId(camera),
        (None, Some(left), Some(right), Some(calibration)) => {
            pb::reconstruct_request::Source::Uploaded(super::files::uploaded_pair(
                &left,
                &right,
                &calibration,
            )?)
        }
        _ => bail!("give --camera CAM, or --left FILE --right FILE --calibration PATH"),
    };
    let request = pb::ReconstructRequest {
        source: Some(source),
        roi,
        click,
        width: thresholds.width,
        open_loop,
        s_min: thresholds.s_min,
        v_min: thresholds.v_min,
        return_right_view: false,
        robot_pose: robot_pose.map(|base_t_flange| pb::RobotPose {
            base_t_flange: Some(base_t_flange),
            sigma_mm: robot_sigma_mm,
            sigma_deg: robot_sigma_deg,
        }),
        leave_scene,
    };
    let response = client.reconstruct(request).await?;
    show(json, &response, super::print::print_reconstruction)
}

/// Follow the objects in a camera's ROI frame by frame (the closed loop over time): one line
/// per frame with each object's stable id, interval, I and local-search moves.
#[derive(Debug, clap::Args)]
pub struct TrackArguments {
    camera: String,
    #[arg(long, value_enum, default_value_t = EyeArgument::Left)]
    eye: EyeArgument,
    /// Region of interest in image pixels.
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
    roi: pb::Rect,
    #[command(flatten)]
    thresholds: ThresholdArguments,
    /// Let the local search change the width too (a quarter to twice --width).
    #[arg(long)]
    refine_width: bool,
    /// Frames to process (0: until interrupted).
    #[arg(long, default_value_t = 10)]
    frames: u32,
    /// Upper bound on processed frames per second (0: as fast as possible).
    #[arg(long, default_value_t = 0.0)]
    rate: f64,
    /// Full sweep every N frames even when every lock holds (0: only when a lock is lost).
    #[arg(long, default_value_t = 30)]
    resweep_every: u32,
}

/// `rovis track`.
pub async fn track(
    client: &RovisClient,
    arguments: TrackArguments,
    json: bool,
) -> anyhow::Result<()> {
    let TrackArguments {
        camera,
        eye,
        roi,
        thresholds,
        refine_width,
        frames,
        rate,
        resweep_every,
    } = arguments;
    if eye == EyeArgument::Both {
        anyhow::bail!("--eye both does not apply here; choose left or right");
    }
    let request = pb::TrackSegmentationRequest {
        camera: Some(pb::CameraRef {
            camera_id: camera,
            eye: eye.proto() as i32,
        }),
        roi: Some(roi),
        width: thresholds.width,
        s_min: thresholds.s_min,
        v_min: thresholds.v_min,
        refine_width,
        max_rate_hz: rate,
        max_frames: frames,
        resweep_every: Some(resweep_every),
    };
    follow_track(client, request, json).await
}

/// Teach the recogniser an example of a class from the object segmented in a region of
/// interest (kept in the server's database).
#[derive(Debug, clap::Args)]
pub struct TeachArguments {
    #[command(flatten)]
    source: SourceArguments,
    /// Region of interest holding the object, in image pixels.
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
    roi: pb::Rect,
    /// The object's class.
    #[arg(long, value_enum)]
    class: ClassArgument,
    /// Which object, when the ROI holds several: the one under this point (default: the largest).
    #[arg(long, value_name = "U,V", value_parser = parse_point)]
    point: Option<pb::Point2>,
    /// A note kept with the example (where it came from).
    #[arg(long, default_value = "")]
    note: String,
    #[command(flatten)]
    thresholds: ThresholdArguments,
}

/// `rovis teach`.
pub async fn teach(
    client: &RovisClient,
    arguments: TeachArguments,
    json: bool,
) -> anyhow::Result<()> {
    let TeachArguments {
        source,
        roi,
        class,
        point,
        note,
        thresholds,
    } = arguments;
    let request = pb::TeachObjectClassRequest {
        source: Some(frame_source(source)?),
        roi: Some(roi),
        object_class: class.proto() as i32,
        point,
        width: thresholds.width,
        s_min: thresholds.s_min,
        v_min: thresholds.v_min,
        note,
    };
    let response = client.teach_object_class(request).await?;
    show(json, &response, super::print::print_taught)
}

/// `rovis examples`.
pub async fn examples(client: &RovisClient, json: bool) -> anyhow::Result<()> {
    let response = client.list_object_examples().await?;
    show(json, &response, |response| {
        super::print::print_examples(&response.examples)
    })
}

/// Remove a taught example by its id (see `rovis examples`).
#[derive(Debug, clap::Args)]
pub struct ForgetExampleArguments {
    id: u64,
}

/// `rovis forget-example`.
pub async fn forget_example(
    client: &RovisClient,
    arguments: ForgetExampleArguments,
    json: bool,
) -> anyhow::Result<()> {
    let ForgetExampleArguments { id } = arguments;
    let response = client.forget_object_example(id).await?;
    if json {
        print_json(&response)?;
    } else {
        println!("forgot example {id}");
    }
    Ok(())
}
