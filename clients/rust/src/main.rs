//! `rovis`: the command-line client of rovisd.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::bail;
use clap::{Parser, Subcommand};
use rovis_client::{ClientOptions, DEFAULT_SERVER, RovisClient};

mod cli;

use cli::print::print_json;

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
rovis golden add housing --images graded/\n  \
rovis task activate housing 3 --dry-run\n  \
rovis task activate housing 3 --reason \"ring tolerance per ECR-118\"\n  \
rovis audit --verify\n  \
rovis --json cameras | jq .\n\nErrors print one line on stderr and exit with status 1; a failed inspection exits with 2."
)]
struct Arguments {
    /// Server address.
    #[arg(long, global = true, env = "ROVIS_SERVER", default_value = DEFAULT_SERVER)]
    server: String,
    /// Bearer token, when the server requires one.
    #[arg(long, global = true, env = "ROVIS_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Why this command changes what it changes: kept in the server's audit trail with the
    /// change (at most 500 characters).
    #[arg(long, global = true, env = "ROVIS_REASON")]
    reason: Option<String>,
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
    /// List cameras with their properties and health (--discover: the GenICam devices the
    /// server's host sees, configured or not).
    Cameras(cli::cameras::CamerasArguments),
    /// A GenICam camera's features: all of them, one, or one set to a value (checked by the
    /// server against the device's declared range).
    Feature(cli::cameras::FeatureArguments),
    Frame(cli::cameras::FrameArguments),
    Stream(cli::cameras::StreamArguments),
    PanTilt(cli::cameras::PanTiltArguments),
    Calibration(cli::cameras::CalibrationArguments),
    Calibrate(cli::calibrate::CalibrateArguments),
    HandEye(cli::hand_eye::HandEyeArguments),
    CalibrateHead(cli::hand_eye::HeadArguments),
    Illumination(cli::cameras::IlluminationArguments),
    GroundTruth(cli::cameras::GroundTruthArguments),
    Roi(cli::vision::RoiArguments),
    Segment(cli::vision::SegmentArguments),
    Reconstruct(cli::vision::ReconstructArguments),
    Track(cli::vision::TrackArguments),
    Teach(cli::vision::TeachArguments),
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
        command: cli::templates::TemplateCommand,
    },
    /// Inspection tasks: documents of steps (TOML or JSON), kept with their versions.
    Task {
        #[command(subcommand)]
        command: cli::tasks::TaskCommand,
    },
    /// A task's golden set: images with the verdict each must get, which the gate judges
    /// every version by before it may become active.
    Golden {
        #[command(subcommand)]
        command: cli::golden::GoldenCommand,
    },
    /// The replay archive: production results kept with their frames (each task's
    /// `[archive]` policy), to replay exactly as they ran or with another version.
    Archive {
        #[command(subcommand)]
        command: cli::archive::ArchiveCommand,
    },
    Inspect(cli::inspection::InspectArguments),
    Monitor(cli::inspection::MonitorArguments),
    Trigger(cli::inspection::TriggerArguments),
    Center(cli::containers::CenterArguments),
    ForgetExample(cli::vision::ForgetExampleArguments),
    Audit(cli::audit::AuditArguments),
    /// The World Model's scene: the objects Reconstruct found, in the robot's base frame, each
    /// once however many views saw it.
    Scene {
        #[command(subcommand)]
        command: cli::scene::SceneCommand,
    },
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
        reason: arguments.reason.clone(),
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
        Command::Cameras(arguments) => cli::cameras::cameras(&client, arguments, json).await?,
        Command::Feature(arguments) => cli::cameras::feature(&client, arguments, json).await?,
        Command::Frame(arguments) => cli::cameras::frame(&client, arguments, json).await?,
        Command::Stream(arguments) => cli::cameras::stream(&client, arguments, json).await?,
        Command::PanTilt(arguments) => cli::cameras::pan_tilt(&client, arguments, json).await?,
        Command::Calibration(arguments) => {
            cli::cameras::calibration(&client, arguments, json).await?
        }
        Command::Calibrate(arguments) => {
            cli::calibrate::calibrate(&client, arguments, json).await?
        }
        Command::HandEye(arguments) => cli::hand_eye::hand_eye(&client, arguments, json).await?,
        Command::CalibrateHead(arguments) => {
            cli::hand_eye::calibrate_head(&client, arguments, json).await?
        }
        Command::Illumination(arguments) => {
            cli::cameras::illumination(&client, arguments, json).await?
        }
        Command::GroundTruth(arguments) => {
            cli::cameras::ground_truth(&client, arguments, json).await?
        }
        Command::Roi(arguments) => cli::vision::roi(&client, arguments, json).await?,
        Command::Segment(arguments) => cli::vision::segment(&client, arguments, json).await?,
        Command::Reconstruct(arguments) => {
            cli::vision::reconstruct(&client, arguments, json).await?
        }
        Command::Track(arguments) => cli::vision::track(&client, arguments, json).await?,
        Command::Teach(arguments) => cli::vision::teach(&client, arguments, json).await?,
        Command::Examples => cli::vision::examples(&client, json).await?,
        Command::Container { command } => cli::containers::run(&client, command, json).await?,
        Command::Template { command } => cli::templates::template(&client, command, json).await?,
        Command::Task { command } => {
            if !cli::tasks::task(&client, command, json).await? {
                return Ok(Outcome::Failed);
            }
        }
        Command::Golden { command } => cli::golden::golden(&client, command, json).await?,
        Command::Archive { command } => {
            if !cli::archive::archive(&client, command, json).await? {
                return Ok(Outcome::Failed);
            }
        }
        Command::Inspect(arguments) => {
            if !cli::inspection::inspect(&client, arguments, json).await? {
                return Ok(Outcome::Failed);
            }
        }
        Command::Monitor(arguments) => cli::inspection::monitor(&client, arguments, json).await?,
        Command::Trigger(arguments) => cli::inspection::trigger(&client, arguments, json).await?,
        Command::Center(arguments) => cli::containers::center(&client, arguments, json).await?,
        Command::ForgetExample(arguments) => {
            cli::vision::forget_example(&client, arguments, json).await?
        }
        Command::Scene { command } => cli::scene::scene(&client, command, json).await?,
        Command::Audit(arguments) => {
            if !cli::audit::audit(&client, arguments, json).await? {
                return Ok(Outcome::Failed);
            }
        }
    }
    Ok(Outcome::Done)
}
