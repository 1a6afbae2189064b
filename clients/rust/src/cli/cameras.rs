//! The camera commands: listing, frames and streams, pan-tilt heads, calibrations, and a
//! synthetic camera's light and ground truth.

use std::path::PathBuf;

use anyhow::{Context, bail};
use futures::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use rovis_client::{RovisClient, proto as pb};

use super::files::{encoding_for, strip_image_data, write_frame};
use super::parse::EyeArgument;
use super::print::{
    print_calibration, print_cameras, print_devices, print_features, print_ground_truth,
    print_json, show,
};

#[derive(Debug, clap::Args)]
pub struct CamerasArguments {
    /// List the GenICam devices (GigE Vision, USB3 Vision) the server's host sees instead:
    /// what a [cameras.genicam] `device` may name. Takes about a second.
    #[arg(long)]
    discover: bool,
}

/// `rovis cameras [--discover]`.
pub async fn cameras(
    client: &RovisClient,
    arguments: CamerasArguments,
    json: bool,
) -> anyhow::Result<()> {
    if arguments.discover {
        let devices = client.discover_devices().await?;
        return show(json, &devices, |devices| print_devices(&devices.devices));
    }
    let cameras = client.list_cameras().await?;
    show(json, &cameras, |cameras| print_cameras(&cameras.cameras))
}

/// Read or set a GenICam camera's features.
#[derive(Debug, clap::Args)]
pub struct FeatureArguments {
    camera: String,
    /// The feature (ExposureTime, PixelFormat, Width, ...); none lists every feature.
    name: Option<String>,
    /// The value to write, read as the feature's type (a number, true/false, an entry).
    value: Option<String>,
    /// Execute the command feature NAME (TriggerSoftware) instead of setting a value.
    #[arg(long, conflicts_with = "value")]
    execute: bool,
}

/// `rovis feature CAMERA [NAME [VALUE]]`.
pub async fn feature(
    client: &RovisClient,
    arguments: FeatureArguments,
    json: bool,
) -> anyhow::Result<()> {
    let FeatureArguments {
        camera,
        name,
        value,
        execute,
    } = arguments;
    let Some(name) = name else {
        if execute {
            bail!("--execute needs the command feature's NAME");
        }
        let features = client.list_features(&camera).await?;
        return show(json, &features, |features| {
            print_features(&features.features)
        });
    };
    let feature = match (value, execute) {
        (_, true) => client.execute_feature(&camera, &name).await?,
        (Some(value), false) => {
            let declared = client.get_feature(&camera, &name).await?;
            client
                .set_feature(&camera, &name, typed_value(&declared, &value))
                .await?
        }
        (None, false) => client.get_feature(&camera, &name).await?,
    };
    show(json, &feature, |feature| {
        print_features(std::slice::from_ref(feature))
    })
}

/// `text` as the feature's type wants it. Text that does not parse goes as text, so the
/// server's refusal names the feature and the type it takes.
fn typed_value(feature: &pb::CameraFeature, text: &str) -> pb::feature_value::Value {
    use pb::feature_value::Value;
    let parsed = match feature.r#type() {
        pb::FeatureType::Integer => text.parse().ok().map(Value::Integer),
        pb::FeatureType::Float => text.parse().ok().map(Value::Float),
        pb::FeatureType::Boolean => text.parse().ok().map(Value::Boolean),
        _ => None,
    };
    parsed.unwrap_or_else(|| Value::Text(text.to_owned()))
}

/// Save the newest frame of a camera to an image file.
#[derive(Debug, clap::Args)]
pub struct FrameArguments {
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
}

/// `rovis frame`.
pub async fn frame(
    client: &RovisClient,
    arguments: FrameArguments,
    json: bool,
) -> anyhow::Result<()> {
    let FrameArguments {
        camera,
        eye,
        output,
        quality,
    } = arguments;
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
    Ok(())
}

/// Save frames as they are captured, at most RATE per second, with a progress bar.
#[derive(Debug, clap::Args)]
pub struct StreamArguments {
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
}

/// `rovis stream`: the frames to files, with a progress bar.
pub async fn stream(
    client: &RovisClient,
    arguments: StreamArguments,
    json: bool,
) -> anyhow::Result<()> {
    let StreamArguments {
        camera,
        eye,
        count,
        rate,
        output,
    } = arguments;
    if count == 0 {
        bail!("--count must be at least 1");
    }
    std::fs::create_dir_all(&output)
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

/// Show a camera's pan-tilt head, or turn it with --pan and --tilt (degrees; positive tilt looks down).
#[derive(Debug, clap::Args)]
pub struct PanTiltArguments {
    camera: String,
    #[arg(long, allow_negative_numbers = true)]
    pan: Option<f64>,
    #[arg(long, allow_negative_numbers = true)]
    tilt: Option<f64>,
}

/// `rovis pan-tilt`.
pub async fn pan_tilt(
    client: &RovisClient,
    arguments: PanTiltArguments,
    json: bool,
) -> anyhow::Result<()> {
    let PanTiltArguments { camera, pan, tilt } = arguments;
    match (pan, tilt) {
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
    }
    Ok(())
}

/// Show a camera's calibration (intrinsics, extrinsics, rectification).
#[derive(Debug, clap::Args)]
pub struct CalibrationArguments {
    camera: String,
    /// Also write the calibration as OpenCV YAML into DIR: intrinsics.yml and, for a stereo
    /// camera, extrinsics.yml (the files OpenCV's stereo_calib sample writes; rovisd reads
    /// them back with a camera's `calibration` key).
    #[arg(short, long, value_name = "DIR")]
    output: Option<PathBuf>,
}

/// `rovis calibration`.
pub async fn calibration(
    client: &RovisClient,
    arguments: CalibrationArguments,
    json: bool,
) -> anyhow::Result<()> {
    let CalibrationArguments { camera, output } = arguments;
    let response = client.get_calibration(&camera).await?;
    let written = match &output {
        Some(directory) => super::files::write_calibration(&response, directory)?,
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
    Ok(())
}

/// Set the illumination of a synthetic camera (debug endpoints must be on).
#[derive(Debug, clap::Args)]
pub struct IlluminationArguments {
    camera: String,
    /// Illuminance in lux: 15 is candle light, 570 office light.
    #[arg(long)]
    lux: f64,
    /// Colour temperature in kelvin: 2800 light bulb, 6500 daylight.
    #[arg(long, default_value_t = 4000.0)]
    kelvin: f64,
}

/// `rovis illumination`.
pub async fn illumination(
    client: &RovisClient,
    arguments: IlluminationArguments,
    json: bool,
) -> anyhow::Result<()> {
    let IlluminationArguments {
        camera,
        lux,
        kelvin,
    } = arguments;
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
    Ok(())
}

/// Show the exact 3D ground truth of a synthetic camera's scene.
#[derive(Debug, clap::Args)]
pub struct GroundTruthArguments {
    camera: String,
}

/// `rovis ground-truth`.
pub async fn ground_truth(
    client: &RovisClient,
    arguments: GroundTruthArguments,
    json: bool,
) -> anyhow::Result<()> {
    let GroundTruthArguments { camera } = arguments;
    let truth = client.get_ground_truth(&camera).await?;
    show(json, &truth, print_ground_truth)
}
