//! `rovis`: the command-line client of rovisd.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::bail;
use clap::{Parser, Subcommand};
use rovis_client::{ClientOptions, DEFAULT_SERVER, RovisClient, proto as pb};

mod cli;

use cli::files::{encoding_for, stream, strip_image_data, write_frame};
use cli::parse::{
    ClassArgument, EyeArgument, SourceArguments, ThresholdArguments, frame_source, parse_interval,
    parse_point, parse_point3, parse_rect,
};
use cli::print::{print_calibration, print_cameras, print_ground_truth, print_json, show};

/// Talk to a rovisd robot-vision server: cameras, frames, pan-tilt heads, ROVIS segmentation,
/// tracking and teaching, containers and centring them, simulation.
#[derive(Debug, Parser)]
#[command(
    name = "rovis",
    version,
    after_help = "Examples:\n  rovis cameras\n  rovis frame bumblebee --eye left -o left.png\n  rovis frame bumblebee --eye both -o pair.png   \
(writes pair-left.png and pair-right.png)\n  rovis pan-tilt bumblebee --pan 10 --tilt 15\n  rovis illumination bumblebee --lux 15 --kelvin 2800\n  \
rovis roi --camera bumblebee --click 598,270\n  \
rovis segment --camera bumblebee --roi 543,119,105,235 --overlay bottle.png\n  \
rovis track bumblebee --roi 345,86,309,539 --frames 20\n  \
rovis teach --image tumbler.png --roi 0,0,400,400 --class glass\n  \
rovis roi --camera bumblebee --container fridge\n  \
rovis center bumblebee fridge\n  \
rovis container create shelf --image label.png --size-m 0.3,0.2 --box-center 0,0.3,-0.4 --box-size 0.7,0.9,0.8\n  \
rovis template create ring --image nominal.png --roi 1104,994,800,600\n  \
rovis task apply deploy/tasks/housing.toml\n  \
rovis inspect housing --image assembly.jpg --set ring_intact.tolerance_px=4 --overlay verdict.png\n  \
rovis --json cameras | jq .\n\nErrors print one line on stderr and exit with status 1; a failed inspection exits with 2."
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
    /// This client's PEM certificate, for a server that requires one (mutual TLS); with --key.
    #[arg(long, global = true, value_name = "FILE", requires = "key")]
    cert: Option<PathBuf>,
    /// The PEM private key of --cert.
    #[arg(long, global = true, value_name = "FILE", requires = "cert")]
    key: Option<PathBuf>,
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
    Calibration {
        camera: String,
        /// Also write the calibration as OpenCV YAML into DIR: intrinsics.yml and, for a stereo
        /// camera, extrinsics.yml (the files OpenCV's stereo_calib sample writes; rovisd reads
        /// them back with a camera's `calibration` key).
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
    },
    /// Stereo calibration from chessboard pairs: a folder (left*/right* pairs, or an OpenCV image
    /// list such as stereo_calib.xml) or N pairs captured from a stereo camera, with a progress
    /// bar; prints the RMS, epipolar and rectified-row errors.
    Calibrate {
        /// Inner corners per row and column, like 9x6.
        #[arg(long, value_name = "COLUMNSxROWS", value_parser = cli::calibrate::parse_pattern)]
        pattern: (u32, u32),
        /// Side of a square in metres.
        #[arg(long, value_name = "METRES")]
        square: f64,
        /// Folder of left*/right* image pairs...
        #[arg(long, value_name = "DIR", conflicts_with_all = ["list", "camera"])]
        images: Option<PathBuf>,
        /// ...or an OpenCV image list (XML) naming left and right images in turn...
        #[arg(long, value_name = "FILE", conflicts_with = "camera")]
        list: Option<PathBuf>,
        /// ...or capture pairs from this stereo camera (and store the result as its calibration).
        #[arg(long, requires = "pairs")]
        camera: Option<String>,
        /// Pairs to capture from --camera.
        #[arg(long, default_value_t = 0)]
        pairs: u32,
        /// Pause between captured pairs (time to move the board), in milliseconds.
        #[arg(long, default_value_t = 500)]
        interval_ms: u32,
        /// Store the result of uploaded pairs as this camera's calibration.
        #[arg(long, value_name = "CAMERA", conflicts_with = "camera")]
        store: Option<String>,
        /// Write the result as OpenCV YAML (intrinsics.yml, extrinsics.yml) into DIR.
        #[arg(short, long, value_name = "DIR")]
        output: Option<PathBuf>,
    },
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
    /// The region of interest around the object under a click on the image ("I want this
    /// drink"), or of a container's 3D box projected into the image.
    Roi {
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
    },
    /// Find and recognise uniformly coloured objects in a region of interest (ROVIS closed loop).
    Segment {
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
    },
    /// Recognised objects in 3D from a stereo pair: a stereo camera's newest pair, or two image
    /// files with their calibration. Positions in the left camera's frame, millimetres.
    Reconstruct {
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
    },
    /// Follow the objects in a camera's ROI frame by frame (the closed loop over time): one line
    /// per frame with each object's stable id, interval, I and local-search moves.
    Track {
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
    },
    /// Teach the recogniser an example of a class from the object segmented in a region of
    /// interest (kept in the server's database).
    Teach {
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
    },
    /// List the recogniser's reference examples, built in and taught.
    Examples,
    /// The World Model's containers: a model image fixed on each, found with SIFT.
    Container {
        #[command(subcommand)]
        command: cli::containers::ContainerCommand,
    },
    /// Inspection templates (template selection): rectangles of frames the checks look for.
    Template {
        #[command(subcommand)]
        command: cli::inspection::TemplateCommand,
    },
    /// Inspection tasks: documents of steps (TOML or JSON), kept with their versions.
    Task {
        #[command(subcommand)]
        command: cli::inspection::TaskCommand,
    },
    /// Run an inspection task on a camera's frame or an image file (offline testing): a line per
    /// step with its verdict, measured value, time and reason. Exits with status 2 when the
    /// inspection fails (1 is kept for errors).
    Inspect {
        task: String,
        #[command(flatten)]
        source: SourceArguments,
        /// Override a step's parameter for this run, like `ring_intact.tolerance_px=4`.
        #[arg(long = "set", value_name = "STEP.PARAM=VALUE", value_parser = cli::inspection::parse_override)]
        overrides: Vec<pb::ParameterOverride>,
        /// The task version (default: the latest).
        #[arg(long, default_value_t = 0)]
        version: u32,
        /// Write the image with every step's region and verdict drawn (.png, or .jpg: a tenth
        /// of the size).
        #[arg(long, value_name = "FILE")]
        overlay: Option<PathBuf>,
    },
    /// Online monitoring: inspect a camera's frames as they come, a line per inspected frame
    /// (frames that arrive during an inspection are skipped), or with --on-trigger one per
    /// `rovis trigger` of the camera (the first frame after it; triggers are never skipped).
    Monitor {
        task: String,
        #[arg(long)]
        camera: String,
        #[arg(long, value_enum, default_value_t = EyeArgument::Left)]
        eye: EyeArgument,
        /// Upper bound on inspections per second (0: as fast as they run).
        #[arg(long, default_value_t = 0.0)]
        rate: f64,
        /// Results to wait for (0: until interrupted).
        #[arg(long, default_value_t = 0)]
        count: u32,
        #[arg(long = "set", value_name = "STEP.PARAM=VALUE", value_parser = cli::inspection::parse_override)]
        overrides: Vec<pb::ParameterOverride>,
        /// Inspect once per trigger instead of at a rate.
        #[arg(long, conflicts_with = "rate")]
        on_trigger: bool,
    },
    /// Software trigger ("part in place"): every `rovis monitor --on-trigger` of the camera
    /// inspects its next frame. Prints the trigger's id and how many monitors took it.
    Trigger {
        camera: String,
        /// Carried into the results, e.g. the part's serial number.
        #[arg(long, default_value = "")]
        label: String,
    },
    /// Turn a camera's pan-tilt head until a container is in the middle of the view, one line
    /// per step; when it is not in view the head searches its range (nearest poses first).
    Center {
        camera: String,
        container: String,
        /// How close to the image centre, in pixels.
        #[arg(long, default_value_t = 10.0)]
        tolerance: f64,
        /// Most frames to look at (turns and search poses).
        #[arg(long, default_value_t = 20)]
        max_steps: u32,
    },
    /// Remove a taught example by its id (see `rovis examples`).
    ForgetExample { id: u64 },
}

fn main() -> ExitCode {
    quiet_on_closed_pipe();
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
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Failed) => ExitCode::from(2),
        Err(error) => {
            eprintln!("rovis: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// `rovis ... | head` closes stdout early; Rust's `println!` then panics. Exit the way Unix
/// tools do (status 141, as if killed by SIGPIPE) instead of printing a backtrace.
fn quiet_on_closed_pipe() {
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.contains("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(141);
        }
        default_hook(info);
    }));
}

/// How a command that ran ended: done, or (inspections) done with a failing verdict.
enum Outcome {
    Done,
    Failed,
}

async fn run(arguments: Arguments) -> anyhow::Result<Outcome> {
    if !(arguments.timeout.is_finite() && arguments.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds");
    }
    let options = ClientOptions {
        server: arguments.server.clone(),
        token: arguments.token.clone(),
        ca_certificate: arguments.ca_cert.clone(),
        client_certificate: arguments.cert.clone().zip(arguments.key.clone()),
        timeout: Duration::from_secs_f64(arguments.timeout),
        local_address: None,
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
            show(json, &cameras, |cameras| print_cameras(&cameras.cameras))?;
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
        Command::Calibration { camera, output } => {
            let response = client.get_calibration(&camera).await?;
            let written = match &output {
                Some(directory) => cli::files::write_calibration(&response, directory)?,
                None => Vec::new(),
            };
            if json {
                print_json(&response)?;
            } else {
                if let Some(calibration) = &response.calibration {
                    print_calibration(calibration);
                }
                for path in &written {
                    println!("wrote {}", path.display());
                }
            }
        }
        Command::Calibrate {
            pattern,
            square,
            images,
            list,
            camera,
            pairs,
            interval_ms,
            store,
            output,
        } => {
            let arguments = cli::calibrate::CalibrateArguments {
                pattern,
                square_m: square,
                images,
                list,
                camera,
                pairs,
                interval_ms,
                store,
                output,
            };
            cli::calibrate::calibrate(&client, arguments, json).await?;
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
            container: container_name,
            box_center,
            box_size,
            box_rotation,
            source,
            margin,
        } => {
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
            show(json, &response, cli::print::print_roi)?;
        }
        Command::Segment {
            source,
            roi,
            thresholds,
            refine_width,
            open_loop,
            curve,
            overlay,
            masks,
        } => {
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
            cli::vision::segment(response, overlay.as_deref(), masks.as_deref(), json)?;
        }
        Command::Reconstruct {
            camera,
            left,
            right,
            calibration,
            roi,
            click,
            thresholds,
            open_loop,
        } => {
            let source = match (camera, left, right, calibration) {
                (Some(camera), ..) => pb::reconstruct_request::Source::CameraId(camera),
                (None, Some(left), Some(right), Some(calibration)) => {
                    pb::reconstruct_request::Source::Uploaded(cli::files::uploaded_pair(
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
            };
            let response = client.reconstruct(request).await?;
            show(json, &response, cli::print::print_reconstruction)?;
        }
        Command::Track {
            camera,
            eye,
            roi,
            thresholds,
            refine_width,
            frames,
            rate,
            resweep_every,
        } => {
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
            cli::vision::track(&client, request, json).await?;
        }
        Command::Teach {
            source,
            roi,
            class,
            point,
            note,
            thresholds,
        } => {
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
            show(json, &response, cli::print::print_taught)?;
        }
        Command::Examples => {
            let response = client.list_object_examples().await?;
            show(json, &response, |response| {
                cli::print::print_examples(&response.examples)
            })?;
        }
        Command::ForgetExample { id } => {
            let response = client.forget_object_example(id).await?;
            if json {
                print_json(&response)?;
            } else {
                println!("forgot example {id}");
            }
        }
        Command::Container { command } => cli::containers::run(&client, command, json).await?,
        Command::Monitor {
            task,
            camera,
            eye,
            rate,
            count,
            overrides,
            on_trigger,
        } => {
            if eye == EyeArgument::Both {
                bail!("--eye both does not apply here; choose left or right");
            }
            let request = pb::MonitorInspectionsRequest {
                task,
                version: 0,
                camera: Some(pb::CameraRef {
                    camera_id: camera,
                    eye: eye.proto() as i32,
                }),
                max_rate_hz: rate,
                max_results: count,
                overrides,
                on_trigger,
            };
            cli::inspection::monitor(&client, request, json).await?;
        }
        Command::Trigger { camera, label } => {
            cli::inspection::trigger(&client, camera, label, json).await?;
        }
        Command::Template { command } => cli::inspection::template(&client, command, json).await?,
        Command::Task { command } => {
            if !cli::inspection::task(&client, command, json).await? {
                return Ok(Outcome::Failed);
            }
        }
        Command::Inspect {
            task,
            source,
            overrides,
            version,
            overlay,
        } => {
            let request = pb::InspectRequest {
                task,
                version,
                source: Some(frame_source(source)?),
                overrides,
                return_overlay: overlay.is_some(),
                overlay_encoding: overlay
                    .as_deref()
                    .map(cli::files::encoding_for)
                    .transpose()?
                    .unwrap_or(pb::ImageEncoding::Png) as i32,
            };
            if !cli::inspection::inspect(&client, request, overlay.as_deref(), json).await? {
                return Ok(Outcome::Failed);
            }
        }
        Command::Center {
            camera,
            container,
            tolerance,
            max_steps,
        } => {
            let request = pb::CenterContainerRequest {
                camera_id: camera,
                container,
                tolerance_px: tolerance,
                max_steps,
            };
            cli::containers::center(&client, request, json).await?;
        }
        Command::GroundTruth { camera } => {
            let truth = client.ground_truth(&camera).await?;
            show(json, &truth, print_ground_truth)?;
        }
    }
    Ok(Outcome::Done)
}
