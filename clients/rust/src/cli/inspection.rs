//! `rovis inspect`, `rovis monitor` and `rovis trigger`: offline testing of one image or frame,
//! online monitoring of a camera, and the software trigger.

use std::path::PathBuf;

use anyhow::{Context, bail};
use rovis_client::{RovisClient, proto as pb};

use super::files::save_image;
use super::parse::{EyeArgument, SourceArguments, frame_source};
use super::print::{failures, show};

/// `STEP.PARAM=VALUE`.
pub fn parse_override(text: &str) -> Result<pb::ParameterOverride, String> {
    let (target, value) = text
        .split_once('=')
        .ok_or("expected STEP.PARAM=VALUE, like ring_intact.tolerance_px=4")?;
    let (step, parameter) = target
        .split_once('.')
        .ok_or("expected STEP.PARAM=VALUE, like ring_intact.tolerance_px=4")?;
    if step.is_empty() || parameter.is_empty() || value.is_empty() {
        return Err("expected STEP.PARAM=VALUE with all three parts".into());
    }
    Ok(pb::ParameterOverride {
        step: step.trim().to_owned(),
        parameter: parameter.trim().to_owned(),
        value: value.trim().to_owned(),
    })
}

/// Prints the verdict (a line per step, or the JSON answer) and writes the overlay; returns
/// whether the inspection passed.
async fn run_inspection(
    client: &RovisClient,
    request: pb::InspectRequest,
    overlay: Option<&std::path::Path>,
    json: bool,
) -> anyhow::Result<bool> {
    let mut response = client.inspect(request).await?;
    save_image(response.overlay.as_mut(), overlay)?;
    show(json, &response, |response| {
        println!(
            "{} {} (task '{}' v{}, {:.0} ms)",
            if response.passed { "PASS" } else { "FAIL" },
            response
                .steps
                .iter()
                .filter(|step| !step.passed && step.decides)
                .map(|step| step.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            response.task,
            response.version,
            response.millis
        );
        for step in &response.steps {
            println!(
                "  {} {:<18} {:<13} {:>10} {:>7} {:>7.1} ms  {}{}",
                match (step.passed, step.decides) {
                    (true, _) => "ok  ",
                    (false, true) => "FAIL",
                    (false, false) => "fail",
                },
                step.name,
                step.kind,
                step.value
                    .map_or("-".to_owned(), |value| format!("{value:.3}")),
                step.margin
                    .map_or("-".to_owned(), |margin| format!("{margin:+.2}")),
                step.millis,
                step.reason,
                if step.decides { "" } else { " (not counted)" }
            );
        }
        if let Some(path) = overlay {
            println!("overlay written to {}", path.display());
        }
        if response.trial {
            println!(
                "trial: {} (answered only: not kept, published or counted as the line's verdict)",
                response.trial_reason
            );
        }
        if response.not_kept {
            println!(
                "warning: the server could not keep this result in its history (is its data \
                 disk full?); the verdict stands"
            );
        }
    })?;
    if response.steps.is_empty() {
        bail!("the task has no steps");
    }
    Ok(response.passed)
}

/// Prints each monitored inspection as it comes: a line per frame, or a JSON object per line.
async fn follow_monitor(
    client: &RovisClient,
    request: pb::MonitorInspectionsRequest,
    json: bool,
) -> anyhow::Result<()> {
    use futures::StreamExt;
    let mut results = client.monitor_inspections(request).await?;
    while let Some(result) = results.next().await {
        let result = result.map_err(rovis_client::ClientError::from)?;
        if json {
            println!("{}", serde_json::to_string(&result)?);
        } else {
            let trigger = if result.trigger_id > 0 {
                format!("trigger {} {} ", result.trigger_id, result.trigger_label)
            } else {
                String::new()
            };
            println!(
                "{trigger}frame {:>6} {}{} {:>6.0} ms  {}  {}",
                result.frame_sequence,
                if result.passed { "PASS" } else { "FAIL" },
                if result.trial { " (trial)" } else { "" },
                result.millis,
                result.source,
                failures(&result)
            );
        }
    }
    Ok(())
}

/// Run an inspection task on a camera's frame or an image file (offline testing): a line per
/// step with its verdict, measured value, time and reason. Exits with status 2 when the
/// inspection fails (1 is kept for errors).
#[derive(Debug, clap::Args)]
pub struct InspectArguments {
    /// The stored task to run.
    #[arg(required_unless_present = "draft", conflicts_with = "draft")]
    task: Option<String>,
    /// Or run a task document (TOML, or JSON by its .json name) as written, without storing
    /// it: what a change would answer before `rovis task apply` (always a trial).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["version", "overrides", "production"])]
    draft: Option<PathBuf>,
    #[command(flatten)]
    source: SourceArguments,
    /// Override a step's parameter for this run, like `ring_intact.tolerance_px=4`.
    #[arg(long = "set", value_name = "STEP.PARAM=VALUE", value_parser = parse_override)]
    overrides: Vec<pb::ParameterOverride>,
    /// The task version (default: the active one; another is a trial).
    #[arg(long, default_value_t = 0)]
    version: u32,
    /// Judge an image file as the line's verdict: kept in the history and published as a
    /// camera frame's result is (without it, a file's result is a trial, answered only).
    #[arg(long, requires = "image")]
    production: bool,
    /// Write the image with every step's region and verdict drawn (.png, or .jpg: a tenth
    /// of the size).
    #[arg(long, value_name = "FILE")]
    overlay: Option<PathBuf>,
}

/// `rovis inspect`.
pub async fn inspect(
    client: &RovisClient,
    arguments: InspectArguments,
    json: bool,
) -> anyhow::Result<bool> {
    let InspectArguments {
        task,
        draft,
        source,
        overrides,
        version,
        production,
        overlay,
    } = arguments;
    let (draft_document, draft_format) = match &draft {
        Some(path) => (
            std::fs::read_to_string(path)
                .with_context(|| format!("cannot read the draft {}", path.display()))?,
            if path
                .extension()
                .is_some_and(|extension| extension == "json")
            {
                pb::TaskFormat::Json
            } else {
                pb::TaskFormat::Toml
            } as i32,
        ),
        None => (String::new(), 0),
    };
    let request = pb::InspectRequest {
        task: task.unwrap_or_default(),
        draft_document,
        draft_format,
        version,
        production,
        source: Some(frame_source(source)?),
        overrides,
        return_overlay: overlay.is_some(),
        overlay_encoding: overlay
            .as_deref()
            .map(super::files::encoding_for)
            .transpose()?
            .unwrap_or(pb::ImageEncoding::Png) as i32,
    };
    run_inspection(client, request, overlay.as_deref(), json).await
}

/// Online monitoring: inspect a camera's frames as they come, a line per inspected frame
/// (frames that arrive during an inspection are skipped), or with --on-trigger one per
/// `rovis trigger` of the camera (the first frame after it; triggers are never skipped).
#[derive(Debug, clap::Args)]
pub struct MonitorArguments {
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
    #[arg(long = "set", value_name = "STEP.PARAM=VALUE", value_parser = parse_override)]
    overrides: Vec<pb::ParameterOverride>,
    /// Inspect once per trigger instead of at a rate.
    #[arg(long, conflicts_with = "rate")]
    on_trigger: bool,
}

/// `rovis monitor`.
pub async fn monitor(
    client: &RovisClient,
    arguments: MonitorArguments,
    json: bool,
) -> anyhow::Result<()> {
    let MonitorArguments {
        task,
        camera,
        eye,
        rate,
        count,
        overrides,
        on_trigger,
    } = arguments;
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
    follow_monitor(client, request, json).await
}

/// Software trigger ("part in place"): every `rovis monitor --on-trigger` of the camera
/// inspects its next frame. Prints the trigger's id and how many monitors took it.
#[derive(Debug, clap::Args)]
pub struct TriggerArguments {
    camera: String,
    /// Carried into the results, e.g. the part's serial number.
    #[arg(long, default_value = "")]
    label: String,
}

/// `rovis trigger`.
pub async fn trigger(
    client: &RovisClient,
    arguments: TriggerArguments,
    json: bool,
) -> anyhow::Result<()> {
    let TriggerArguments { camera, label } = arguments;
    let response = client
        .trigger(pb::TriggerRequest {
            camera_id: camera.clone(),
            label,
        })
        .await?;
    show(json, &response, |response| {
        println!(
            "trigger {} on camera '{camera}': {} monitor(s) inspect it{}",
            response.trigger_id,
            response.monitors,
            if response.monitors == 0 {
                " (none: start `rovis monitor TASK --camera CAM --on-trigger`)"
            } else {
                ""
            }
        );
    })
}
