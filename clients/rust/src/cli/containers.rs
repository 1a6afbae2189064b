//! `rovis container ...` (the World Model's containers) and `rovis center` (the pan-tilt
//! feedback loop).

use std::path::PathBuf;

use anyhow::bail;
use clap::Subcommand;
use futures::StreamExt;
use rovis_client::{RovisClient, proto as pb};

use super::files::save_image;
use super::parse::{SourceArguments, frame_source, parse_point3, parse_rect, parse_size2};
use super::print::show;

#[derive(Debug, Subcommand)]
pub enum ContainerCommand {
    /// Register a container from its model image: a file, or a rectangle of a camera's frame.
    /// The marker frame has its origin at the marker's centre, x along the image's columns,
    /// y along its rows and z into it (a box behind a marker on its back wall has negative z).
    Create {
        name: String,
        #[command(flatten)]
        source: SourceArguments,
        /// The marker's part of the image or frame (default: all of it).
        #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
        roi: Option<pb::Rect>,
        /// The marker's printed width and height in metres.
        #[arg(long, value_name = "W,H", value_parser = parse_size2)]
        size_m: (f64, f64),
        /// The container's box centre in the marker's frame, metres.
        #[arg(long, value_name = "X,Y,Z", value_parser = parse_point3, allow_hyphen_values = true)]
        box_center: pb::Point3,
        /// The box's edge lengths along its axes, metres.
        #[arg(long, value_name = "W,H,D", value_parser = parse_point3)]
        box_size: pb::Point3,
        /// The box's orientation in the marker's frame, a Rodrigues vector in radians.
        #[arg(long, value_name = "RX,RY,RZ", value_parser = parse_point3, allow_hyphen_values = true)]
        box_rotation: Option<pb::Point3>,
        #[arg(long, default_value = "")]
        description: String,
    },
    /// List the containers: built in, from the config file, and created.
    List,
    /// Show one container; -o writes its model image.
    Show {
        name: String,
        #[arg(short, long, value_name = "FILE.png")]
        output: Option<PathBuf>,
    },
    /// Delete a created container.
    Delete { name: String },
    /// Look for a container in a camera's frame or an image file: the marker's outline, and
    /// with a calibrated camera its pose, the box and its ROI.
    Detect {
        name: String,
        #[command(flatten)]
        source: SourceArguments,
        /// Search only this part of the image.
        #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
        region: Option<pb::Rect>,
        /// Write a PNG of the frame with the marker, its inliers and the box drawn.
        #[arg(long, value_name = "FILE")]
        overlay: Option<PathBuf>,
    },
}

pub async fn run(
    client: &RovisClient,
    command: ContainerCommand,
    json: bool,
) -> anyhow::Result<()> {
    match command {
        ContainerCommand::Create {
            name,
            source,
            roi,
            size_m,
            box_center,
            box_size,
            box_rotation,
            description,
        } => {
            let request = pb::CreateContainerRequest {
                name,
                description,
                source: Some(frame_source(source)?),
                region: roi,
                marker_width_m: size_m.0,
                marker_height_m: size_m.1,
                r#box: Some(pb::ContainerBox {
                    center_m: Some(box_center),
                    rotation: box_rotation,
                    size_m: Some(box_size),
                }),
            };
            let response = client.create_container(request).await?;
            show(json, &response, |response| {
                if let Some(container) = &response.container {
                    println!(
                        "created container '{}' ({} features in a {}x{} model)",
                        container.name,
                        container.model_features,
                        container.model_width,
                        container.model_height
                    );
                }
            })?;
        }
        ContainerCommand::List => {
            let response = client.list_containers().await?;
            show(json, &response, |response| {
                print_containers(&response.containers)
            })?;
        }
        ContainerCommand::Show { name, output } => {
            let mut response = client.get_container(&name).await?;
            save_image(response.model.as_mut(), output.as_deref())?;
            show(json, &response, |response| {
                print_containers(response.container.as_slice());
                if let Some(path) = &output {
                    println!("wrote {}", path.display());
                }
            })?;
        }
        ContainerCommand::Delete { name } => {
            let response = client.delete_container(&name).await?;
            show(json, &response, |_| println!("deleted container '{name}'"))?;
        }
        ContainerCommand::Detect {
            name,
            source,
            region,
            overlay,
        } => {
            let request = pb::DetectContainerRequest {
                source: Some(frame_source(source)?),
                container: name,
                search_region: region,
                return_overlay: overlay.is_some(),
            };
            let mut response = client.detect_container(request).await?;
            save_image(response.overlay.as_mut(), overlay.as_deref())?;
            show(json, &response, print_detection)?;
            if !response.found {
                bail!("container not found: {}", response.reason);
            }
        }
    }
    Ok(())
}

fn print_containers(containers: &[pb::Container]) {
    println!(
        "{:<16} {:<9} {:>11} {:>9} {:>8}  BOX (centre; size, m)",
        "NAME", "ORIGIN", "MARKER (m)", "MODEL", "FEATURES"
    );
    for container in containers {
        let origin = match pb::ContainerOrigin::try_from(container.origin) {
            Ok(pb::ContainerOrigin::BuiltIn) => "built-in",
            Ok(pb::ContainerOrigin::Config) => "config",
            Ok(pb::ContainerOrigin::Stored) => "stored",
            _ => "?",
        };
        let triple = |point: Option<pb::Point3>| {
            let point = point.unwrap_or_default();
            format!("{:.2},{:.2},{:.2}", point.x, point.y, point.z)
        };
        let container_box = container.r#box.unwrap_or_default();
        println!(
            "{:<16} {:<9} {:>11} {:>9} {:>8}  {}; {}",
            container.name,
            origin,
            format!(
                "{:.2}x{:.2}",
                container.marker_width_m, container.marker_height_m
            ),
            format!("{}x{}", container.model_width, container.model_height),
            container.model_features,
            triple(container_box.center_m),
            triple(container_box.size_m)
        );
    }
}

fn print_detection(response: &pb::DetectContainerResponse) {
    if !response.found {
        println!("not found: {}", response.reason);
        return;
    }
    let detection = response.detection.clone().unwrap_or_default();
    println!(
        "found '{}' in {:.0} ms: {} matches, {} inliers, {} refined points, homography rms {:.2} px",
        detection.container,
        response.processing_ms,
        detection.matches,
        detection.inliers,
        detection.refined_points,
        detection.homography_rms_px
    );
    let corners: Vec<String> = detection
        .marker_corners
        .iter()
        .map(|corner| format!("({:.1}, {:.1})", corner.x, corner.y))
        .collect();
    println!("marker corners {}", corners.join(" "));
    if detection.posed {
        let position = detection.marker_position_m.unwrap_or_default();
        println!(
            "marker at ({:.1}, {:.1}, {:.1}) mm, reprojection rms {:.2} px",
            position.x * 1e3,
            position.y * 1e3,
            position.z * 1e3,
            detection.reprojection_rms_px
        );
        if let Some(roi) = response.roi {
            println!(
                "box ROI {},{},{},{}{}",
                roi.x,
                roi.y,
                roi.width,
                roi.height,
                if response.clipped {
                    " (cut by the image border)"
                } else {
                    ""
                }
            );
        }
    } else {
        println!("no pose: {}", response.pose_note);
    }
}

/// Streams the centring loop's steps: a line each (or a JSON object per line); fails unless the
/// container ends up centred.
async fn follow_centring(
    client: &RovisClient,
    request: pb::CenterContainerRequest,
    json: bool,
) -> anyhow::Result<()> {
    let mut steps = client.center_container(request).await?;
    let mut last = None;
    while let Some(step) = steps.next().await {
        let step = step.map_err(rovis_client::ClientError::from)?;
        if json {
            println!("{}", serde_json::to_string(&step)?);
        } else {
            print_step(&step);
        }
        last = Some(step);
    }
    let Some(last) = last else {
        bail!("the server ended the loop without a step");
    };
    match pb::CenteringAction::try_from(last.action) {
        Ok(pb::CenteringAction::Centred) => Ok(()),
        Ok(pb::CenteringAction::AtLimit) => {
            bail!("the container cannot be centred within the head's range")
        }
        Ok(pb::CenteringAction::NotFound) => {
            bail!("the container was not found anywhere in the head's range")
        }
        Ok(pb::CenteringAction::StepLimit) => {
            bail!("not centred within --max-steps; raise it or the tolerance")
        }
        _ => bail!("the loop ended unexpectedly"),
    }
}

fn print_step(step: &pb::CenterContainerStep) {
    let pose = step.pan_tilt.unwrap_or_default();
    let action = pb::CenteringAction::try_from(step.action)
        .map(|action| {
            action
                .as_str_name()
                .trim_start_matches("CENTERING_ACTION_")
                .to_lowercase()
        })
        .unwrap_or_default();
    let seen = if step.found {
        format!("error {:.1} px", step.error_norm_px)
    } else {
        format!("not seen ({})", step.reason)
    };
    let next = step
        .next
        .map(|next| format!(" -> pan {:.2}° tilt {:.2}°", next.pan_deg, next.tilt_deg))
        .unwrap_or_default();
    println!(
        "step {:>2}: pan {:>7.2}° tilt {:>7.2}°  {seen}  {action}{next}",
        step.step, pose.pan_deg, pose.tilt_deg
    );
}

/// Turn a camera's pan-tilt head until a container is in the middle of the view, one line
/// per step; when it is not in view the head searches its range (nearest poses first).
#[derive(Debug, clap::Args)]
pub struct CenterArguments {
    camera: String,
    container: String,
    /// How close to the image centre, in pixels.
    #[arg(long, default_value_t = 10.0)]
    tolerance: f64,
    /// Most frames to look at (turns and search poses).
    #[arg(long, default_value_t = 20)]
    max_steps: u32,
}

/// `rovis center`.
pub async fn center(
    client: &RovisClient,
    arguments: CenterArguments,
    json: bool,
) -> anyhow::Result<()> {
    let CenterArguments {
        camera,
        container,
        tolerance,
        max_steps,
    } = arguments;
    let request = pb::CenterContainerRequest {
        camera_id: camera,
        container,
        tolerance_px: tolerance,
        max_steps,
    };
    follow_centring(client, request, json).await
}
