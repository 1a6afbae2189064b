//! `rovis`: the command-line client of rovisd.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use rovis_client::{ClientOptions, DEFAULT_SERVER, RovisClient, proto as pb};
use serde::Serialize;

/// Talk to a rovisd robot-vision server: cameras, frames, pan-tilt heads, simulation.
#[derive(Debug, Parser)]
#[command(
    name = "rovis",
    version,
    about,
    after_help = "Examples:\n  rovis cameras\n  rovis frame bumblebee --eye left -o left.png\n  rovis frame bumblebee --eye both -o pair.png   \
(writes pair-left.png and pair-right.png)\n  rovis pan-tilt bumblebee --pan 10 --tilt 15\n  rovis illumination bumblebee --lux 15 --kelvin 2800\n  \
rovis --json cameras | jq .\n\nErrors print one line on stderr and exit with status 1."
)]
struct Arguments {
    /// Server address.
    #[arg(long, global = true, env = "ROVIS_SERVER", default_value = DEFAULT_SERVER)]
    server: String,
    /// Bearer token, when the server requires one.
    #[arg(long, global = true, env = "ROVIS_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// PEM CA certificate to trust for an https server.
    #[arg(long, global = true, value_name = "FILE")]
    ca_cert: Option<PathBuf>,
    /// Deadline of each call, in seconds.
    #[arg(long, global = true, default_value_t = 30.0)]
    timeout: f64,
    /// Print responses as proto3 JSON (the same names as the HTTP API).
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Is the server serving? (grpc.health.v1)
    Health,
    /// List cameras with their properties and health.
    Cameras,
    /// Save the newest frame of a camera to an image file.
    Frame {
        camera: String,
        /// Which eye; `both` writes FILE-left.EXT and FILE-right.EXT from one synchronised pair.
        #[arg(long, value_enum, default_value_t = EyeArgument::Left)]
        eye: EyeArgument,
        /// Output file; .png or .jpg/.jpeg chooses the encoding.
        #[arg(short, long, value_name = "FILE")]
        output: PathBuf,
        /// JPEG quality 1..100.
        #[arg(long)]
        quality: Option<u32>,
    },
    /// Save frames as they are captured, at most RATE per second, with a progress bar.
    Stream {
        camera: String,
        #[arg(long, value_enum, default_value_t = EyeArgument::Left)]
        eye: EyeArgument,
        /// Frames to save.
        #[arg(long, default_value_t = 10)]
        count: u32,
        /// Upper bound on frames per second (0: the camera's rate).
        #[arg(long, default_value_t = 0.0)]
        rate: f64,
        /// Folder for frame-SEQUENCE[-EYE].png.
        #[arg(short, long, value_name = "DIR")]
        output: PathBuf,
    },
    /// Show a camera's pan-tilt head, or turn it with --pan and --tilt (degrees; positive tilt looks down).
    PanTilt {
        camera: String,
        #[arg(long, allow_negative_numbers = true)]
        pan: Option<f64>,
        #[arg(long, allow_negative_numbers = true)]
        tilt: Option<f64>,
    },
    /// Show a camera's calibration (intrinsics, extrinsics, rectification).
    Calibration { camera: String },
    /// Set the illumination of a synthetic camera (debug endpoints must be on).
    Illumination {
        camera: String,
        /// Illuminance in lux: 15 is candle light, 570 office light.
        #[arg(long)]
        lux: f64,
        /// Colour temperature in kelvin: 2800 light bulb, 6500 daylight.
        #[arg(long, default_value_t = 4000.0)]
        kelvin: f64,
    },
    /// Show the exact 3D ground truth of a synthetic camera's scene.
    GroundTruth { camera: String },
    /// The region of interest around the object under a click on the image ("I want this drink").
    Roi {
        /// Where the user clicked, in image pixels.
        #[arg(long, value_name = "U,V", value_parser = parse_point)]
        click: pb::Point2,
        #[command(flatten)]
        source: SourceArguments,
        /// Margin around the object in pixels.
        #[arg(long, default_value_t = 25)]
        margin: u32,
    },
    /// Find and recognise uniformly coloured objects in a region of interest (ROVIS closed loop).
    Segment {
        #[command(flatten)]
        source: SourceArguments,
        /// Region of interest in image pixels.
        #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
        roi: pb::Rect,
        /// Interval width in hue steps (1..179).
        #[arg(long, default_value_t = 20)]
        width: u32,
        /// Open loop: segment with this fixed hue interval instead.
        #[arg(long, value_name = "LO,HI", value_parser = parse_interval)]
        open_loop: Option<pb::HueInterval>,
        /// Minimum saturation of a chromatic pixel (0 disables).
        #[arg(long)]
        s_min: Option<u32>,
        /// Minimum value (brightness) of a chromatic pixel (0 disables).
        #[arg(long)]
        v_min: Option<u32>,
        /// Also print the uncertainty curve I(i).
        #[arg(long)]
        curve: bool,
        /// Write a PNG of the ROI with the results drawn on it.
        #[arg(long, value_name = "FILE")]
        overlay: Option<PathBuf>,
    },
}

fn parse_numbers(text: &str, count: usize, what: &str) -> Result<Vec<u32>, String> {
    let numbers: Result<Vec<u32>, _> = text
        .split(',')
        .map(|part| part.trim().parse::<u32>())
        .collect();
    match numbers {
        Ok(numbers) if numbers.len() == count => Ok(numbers),
        _ => Err(format!(
            "expected {what} as {count} comma-separated whole numbers"
        )),
    }
}

fn parse_rect(text: &str) -> Result<pb::Rect, String> {
    let numbers = parse_numbers(text, 4, "X,Y,W,H")?;
    Ok(pb::Rect {
        x: numbers[0],
        y: numbers[1],
        width: numbers[2],
        height: numbers[3],
    })
}

fn parse_point(text: &str) -> Result<pb::Point2, String> {
    let parts: Vec<&str> = text.split(',').collect();
    let [x, y] = parts[..] else {
        return Err("expected U,V".into());
    };
    match (x.trim().parse::<f64>(), y.trim().parse::<f64>()) {
        (Ok(x), Ok(y)) if x.is_finite() && y.is_finite() => Ok(pb::Point2 { x, y }),
        _ => Err("expected U,V as two numbers".into()),
    }
}

/// The request's image: a camera eye's newest frame or a file.
fn frame_source(
    SourceArguments { camera, eye, image }: SourceArguments,
) -> anyhow::Result<pb::FrameSource> {
    if eye == EyeArgument::Both {
        bail!("--eye both does not apply here; choose left or right");
    }
    let source = match (camera, image) {
        (Some(camera_id), _) => pb::frame_source::Source::Camera(pb::CameraRef {
            camera_id,
            eye: eye.proto() as i32,
        }),
        (None, Some(path)) => {
            let data =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            pb::frame_source::Source::Image(pb::Image {
                encoding: encoding_for(&path)? as i32,
                width: 0,
                height: 0,
                data,
            })
        }
        (None, None) => bail!("give --camera CAMERA or --image FILE"),
    };
    Ok(pb::FrameSource {
        source: Some(source),
    })
}

fn parse_interval(text: &str) -> Result<pb::HueInterval, String> {
    let numbers = parse_numbers(text, 2, "LO,HI")?;
    Ok(pb::HueInterval {
        lo: numbers[0],
        hi: numbers[1],
    })
}

/// The image a vision command works on: a camera eye's newest frame or a file.
#[derive(Debug, clap::Args)]
struct SourceArguments {
    /// Use this camera's newest frame...
    #[arg(long, required_unless_present = "image", conflicts_with = "image")]
    camera: Option<String>,
    /// ...of this eye.
    #[arg(long, value_enum, default_value_t = EyeArgument::Left)]
    eye: EyeArgument,
    /// Or an image file (PNG or JPEG).
    #[arg(long, value_name = "FILE")]
    image: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum EyeArgument {
    Left,
    Right,
    Both,
}

impl EyeArgument {
    fn proto(self) -> pb::Eye {
        match self {
            EyeArgument::Left => pb::Eye::Left,
            EyeArgument::Right => pb::Eye::Right,
            EyeArgument::Both => pb::Eye::Unspecified,
        }
    }
}

fn main() -> ExitCode {
    let arguments = Arguments::parse();
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("rovis: error: cannot start the async runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(arguments)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("rovis: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

async fn run(arguments: Arguments) -> anyhow::Result<()> {
    if !(arguments.timeout.is_finite() && arguments.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds");
    }
    let options = ClientOptions {
        server: arguments.server.clone(),
        token: arguments.token.clone(),
        ca_certificate: arguments.ca_cert.clone(),
        timeout: Duration::from_secs_f64(arguments.timeout),
    };
    let client = RovisClient::connect(options).await?;
    let json = arguments.json;
    match arguments.command {
        Command::Health => {
            let status = client.health().await?;
            if json {
                print_json(&serde_json::json!({ "status": status.as_str_name() }))?;
            } else {
                println!("{}", status.as_str_name());
            }
        }
        Command::Cameras => {
            let cameras = client.list_cameras().await?;
            if json {
                print_json(&cameras)?;
            } else {
                print_cameras(&cameras.cameras);
            }
        }
        Command::Frame {
            camera,
            eye,
            output,
            quality,
        } => {
            let encoding = encoding_for(&output)?;
            let request = pb::GetFrameRequest {
                camera_id: camera,
                eye: eye.proto() as i32,
                encoding: encoding as i32,
                jpeg_quality: quality.unwrap_or(0),
                after_sequence: 0,
            };
            let mut frame = client.get_frame(request).await?;
            let written = write_frame(&frame, &output, eye == EyeArgument::Both)?;
            if json {
                strip_image_data(&mut frame);
                print_json(&frame)?;
            } else {
                for (path, image) in &written {
                    println!(
                        "{} ({}x{}, frame {})",
                        path.display(),
                        image.width,
                        image.height,
                        frame.sequence
                    );
                }
            }
        }
        Command::Stream {
            camera,
            eye,
            count,
            rate,
            output,
        } => stream(&client, camera, eye, count, rate, &output, json).await?,
        Command::PanTilt { camera, pan, tilt } => match (pan, tilt) {
            (None, None) => {
                let response = client.get_pan_tilt(&camera).await?;
                if json {
                    print_json(&response)?;
                } else {
                    let pose = response.pose.unwrap_or_default();
                    let limits = response.limits.unwrap_or_default();
                    println!(
                        "pan {:.2}° tilt {:.2}° (pan {}..{}°, tilt {}..{}°)",
                        pose.pan_deg,
                        pose.tilt_deg,
                        limits.min_pan_deg,
                        limits.max_pan_deg,
                        limits.min_tilt_deg,
                        limits.max_tilt_deg
                    );
                }
            }
            (pan, tilt) => {
                let current = client.get_pan_tilt(&camera).await?.pose.unwrap_or_default();
                let response = client
                    .set_pan_tilt(
                        &camera,
                        pan.unwrap_or(current.pan_deg),
                        tilt.unwrap_or(current.tilt_deg),
                    )
                    .await?;
                if json {
                    print_json(&response)?;
                } else {
                    let pose = response.pose.unwrap_or_default();
                    println!(
                        "pan {:.2}° tilt {:.2}°, from frame {}",
                        pose.pan_deg, pose.tilt_deg, response.effective_from_sequence
                    );
                }
            }
        },
        Command::Calibration { camera } => {
            let calibration = client.get_calibration(&camera).await?;
            if json {
                print_json(&calibration)?;
            } else {
                print_calibration(&calibration);
            }
        }
        Command::Illumination {
            camera,
            lux,
            kelvin,
        } => {
            let response = client.set_illumination(&camera, lux, kelvin).await?;
            if json {
                print_json(&response)?;
            } else {
                let illumination = response.illumination.unwrap_or_default();
                println!(
                    "{} lx at {} K, from frame {}",
                    illumination.illuminance_lux,
                    illumination.color_temperature_k,
                    response.effective_from_sequence
                );
            }
        }
        Command::Roi {
            click,
            source,
            margin,
        } => {
            let request = pb::DefineRoiRequest {
                source: Some(frame_source(source)?),
                click: Some(click),
                margin_px: margin,
                ..Default::default()
            };
            let response = client.define_roi(request).await?;
            if json {
                print_json(&response)?;
            } else {
                let (roi, object, interval) = (
                    response.roi.unwrap_or_default(),
                    response.object_bbox.unwrap_or_default(),
                    response.hue_interval.unwrap_or_default(),
                );
                println!(
                    "ROI {},{},{},{} (object {},{} {}x{}, hue {}..{})",
                    roi.x,
                    roi.y,
                    roi.width,
                    roi.height,
                    object.x,
                    object.y,
                    object.width,
                    object.height,
                    interval.lo,
                    interval.hi
                );
            }
        }
        Command::Segment {
            source,
            roi,
            width,
            open_loop,
            s_min,
            v_min,
            curve,
            overlay,
        } => {
            let request = pb::SegmentAndRecognizeRequest {
                source: Some(frame_source(source)?),
                roi: Some(roi),
                width,
                open_loop,
                s_min,
                v_min,
                return_curve: curve,
                return_overlay: overlay.is_some(),
            };
            let mut response = client.segment_and_recognize(request).await?;
            if let (Some(path), Some(picture)) = (&overlay, response.overlay.as_mut()) {
                std::fs::write(path, &picture.data)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                picture.data.clear();
            }
            if json {
                print_json(&response)?;
            } else {
                print_segmentation(&response, overlay.as_deref());
            }
        }
        Command::GroundTruth { camera } => {
            let truth = client.ground_truth(&camera).await?;
            if json {
                print_json(&truth)?;
            } else {
                print_ground_truth(&truth);
            }
        }
    }
    Ok(())
}

fn print_json(value: &impl Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

/// Frames in JSON output leave out the pixels, which went to files.
fn strip_image_data(frame: &mut pb::Frame) {
    for eye_image in &mut frame.images {
        if let Some(image) = &mut eye_image.image {
            image.data.clear();
        }
    }
}

fn encoding_for(path: &Path) -> anyhow::Result<pb::ImageEncoding> {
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
fn write_frame<'a>(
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

async fn stream(
    client: &RovisClient,
    camera: String,
    eye: EyeArgument,
    count: u32,
    rate: f64,
    output: &Path,
    json: bool,
) -> anyhow::Result<()> {
    if count == 0 {
        bail!("--count must be at least 1");
    }
    std::fs::create_dir_all(output)
        .with_context(|| format!("cannot create {}", output.display()))?;
    let request = pb::StreamFramesRequest {
        camera_id: camera,
        eye: eye.proto() as i32,
        encoding: pb::ImageEncoding::Png as i32,
        jpeg_quality: 0,
        max_rate_hz: rate,
        max_frames: count,
    };
    let mut frames = client.stream_frames(request).await?;
    let progress = if json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(u64::from(count))
    };
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut sequences = Vec::new();
    while let Some(item) = frames.next().await {
        let frame = item
            .map_err(rovis_client::ClientError::from)?
            .frame
            .context("the server sent an empty stream message")?;
        let file = output.join(format!("frame-{:08}.png", frame.sequence));
        write_frame(&frame, &file, eye == EyeArgument::Both)?;
        sequences.push(frame.sequence);
        progress.inc(1);
    }
    progress.finish_and_clear();
    if json {
        print_json(&serde_json::json!({ "frames": sequences.len(), "sequences": sequences }))?;
    } else {
        println!("saved {} frames to {}", sequences.len(), output.display());
    }
    Ok(())
}

fn print_cameras(cameras: &[pb::CameraInfo]) {
    println!(
        "{:<14} {:<10} {:>9} {:<6} {:>6} {:<9} {:<6} {:<13} {:>9} {:>7}",
        "ID", "DRIVER", "SIZE", "EYES", "FPS", "PAN-TILT", "CALIB", "STATE", "FRAMES", "DROPPED"
    );
    for camera in cameras {
        let health = camera.health.clone().unwrap_or_default();
        let state = pb::CameraState::try_from(health.state)
            .map_or("?", |state| state.as_str_name())
            .trim_start_matches("CAMERA_STATE_")
            .to_lowercase();
        println!(
            "{:<14} {:<10} {:>9} {:<6} {:>6.1} {:<9} {:<6} {:<13} {:>9} {:>7}",
            camera.id,
            camera.driver,
            format!("{}x{}", camera.width, camera.height),
            if camera.eyes.len() > 1 {
                "stereo"
            } else {
                "mono"
            },
            camera.frame_rate_hz,
            if camera.has_pan_tilt { "yes" } else { "no" },
            if camera.has_calibration { "yes" } else { "no" },
            state,
            health.frames_captured,
            health.frames_dropped
        );
        if !health.last_error.is_empty() {
            println!("  last error: {}", health.last_error);
        }
    }
}

fn print_calibration(calibration: &pb::CameraCalibration) {
    println!(
        "source: {} (RMS reprojection error {:.3} px)",
        calibration.source, calibration.rms_reprojection_error_px
    );
    for (name, eye) in [("left", &calibration.left), ("right", &calibration.right)] {
        if let Some(eye) = eye {
            let k = &eye.camera_matrix;
            if k.len() == 9 {
                println!(
                    "{name}: {}x{} fx {:.2} fy {:.2} cx {:.2} cy {:.2} distortion {:?}",
                    eye.width, eye.height, k[0], k[4], k[2], k[5], eye.distortion
                );
            }
        }
    }
    if calibration.translation.len() == 3 {
        let t = &calibration.translation;
        let baseline = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
        println!(
            "baseline {:.4} m, T = [{:.4}, {:.4}, {:.4}] m",
            baseline, t[0], t[1], t[2]
        );
    }
}

fn print_ground_truth(truth: &pb::GetGroundTruthResponse) {
    let illumination = truth.illumination.unwrap_or_default();
    let pose = truth.pan_tilt.unwrap_or_default();
    println!(
        "{} lx, {} K; head pan {}° tilt {}°",
        illumination.illuminance_lux, illumination.color_temperature_k, pose.pan_deg, pose.tilt_deg
    );
    println!(
        "{:<14} {:<8} {:>24} {:>9} {:>9} {:>4}",
        "OBJECT", "CLASS", "POSITION (mm, left eye)", "HEIGHT", "WIDTH", "HUE"
    );
    for object in &truth.objects {
        let class = pb::ObjectClass::try_from(object.object_class)
            .map_or("?", |class| class.as_str_name())
            .trim_start_matches("OBJECT_CLASS_")
            .to_lowercase();
        let position = object.position_m.unwrap_or_default();
        println!(
            "{:<14} {:<8} {:>24} {:>7.1}mm {:>7.1}mm {:>4}",
            object.name,
            class,
            format!(
                "{:.1}, {:.1}, {:.1}",
                position.x * 1000.0,
                position.y * 1000.0,
                position.z * 1000.0
            ),
            object.height_m * 1000.0,
            object.width_m * 1000.0,
            object.hue
        );
    }
}

fn print_segmentation(response: &pb::SegmentAndRecognizeResponse, overlay: Option<&Path>) {
    let roi = response.roi.unwrap_or_default();
    println!(
        "ROI {},{} {}x{} of a {}x{} image, interval width {}{}",
        roi.x,
        roi.y,
        roi.width,
        roi.height,
        response.image_width,
        response.image_height,
        response.width,
        if response.frame_sequence > 0 {
            format!(", frame {}", response.frame_sequence)
        } else {
            String::new()
        }
    );
    if response.objects.is_empty() {
        println!("no objects");
    }
    println!(
        "{:<8} {:>5} {:>9} {:>7} {:>7} {:>20}  FEATURE POINTS",
        "CLASS", "CONF", "HUE", "I", "AREA", "BOX"
    );
    for object in &response.objects {
        let interval = object.hue_interval.unwrap_or_default();
        let bbox = object.bbox.unwrap_or_default();
        let points: Vec<String> = object
            .feature_points
            .iter()
            .map(|point| format!("{} ({:.1}, {:.1})", point.name, point.u, point.v))
            .collect();
        println!(
            "{:<8} {:>4.0}% {:>9} {:>7} {:>7} {:>20}  {}",
            object.class_name,
            object.confidence * 100.0,
            format!("{}..{}", interval.lo, interval.hi),
            object
                .uncertainty
                .map_or("-".to_owned(), |value| format!("{value:.3}")),
            object.area_px,
            format!("{},{} {}x{}", bbox.x, bbox.y, bbox.width, bbox.height),
            points.join(", ")
        );
    }
    if !response.curve.is_empty() {
        println!("uncertainty I(i) (bits; '-' = no object):");
        for row in response.curve.chunks(12) {
            let cells: Vec<String> = row
                .iter()
                .map(|point| {
                    format!(
                        "{:>3}:{:>6}",
                        point.increment,
                        point
                            .uncertainty
                            .map_or("-".to_owned(), |value| format!("{value:.2}"))
                    )
                })
                .collect();
            println!("  {}", cells.join(" "));
        }
    }
    if let Some(path) = overlay {
        println!("overlay written to {}", path.display());
    }
}
