//! `rovis template ...`, `rovis task ...`, `rovis inspect`, `rovis monitor` and `rovis trigger`:
//! the paper's template selection, offline testing and online monitoring modes, and each
//! task's kept results.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Subcommand;
use rovis_client::{RovisClient, proto as pb};

use super::files::save_image;
use super::parse::{EyeArgument, SourceArguments, frame_source, parse_rect};
use super::print::{show, utc_time};

#[derive(Debug, Subcommand)]
pub enum TemplateCommand {
    /// Template selection: store a rectangle of a camera's frame or an image file as a
    /// template; the rectangle is also where inspections expect it.
    Create {
        name: String,
        #[command(flatten)]
        source: SourceArguments,
        #[arg(long, value_name = "X,Y,W,H", value_parser = parse_rect)]
        roi: pb::Rect,
        #[arg(long, default_value = "")]
        description: String,
    },
    List,
    /// Show a template; -o writes its image.
    Show {
        name: String,
        #[arg(short, long, value_name = "FILE.png")]
        output: Option<PathBuf>,
    },
    /// Delete a template no task uses.
    Delete {
        name: String,
    },
}

#[derive(Debug, Subcommand)]
pub enum TaskCommand {
    /// Store a task document (.toml, or .json) as the task's next version; every problem of
    /// the document is listed with the path of its field.
    Apply {
        file: PathBuf,
    },
    List,
    /// Print a task's document (the latest version, or --version N).
    Show {
        name: String,
        #[arg(long, default_value_t = 0)]
        version: u32,
    },
    /// Delete a task with all its versions.
    Delete {
        name: String,
    },
    /// Verification against graded images: inspect every image of DIR that the labels file
    /// (DIR/labels.csv: `FILE,pass` or `FILE,fail` per line) lists, with a progress bar, and
    /// print the confusion matrix and the images judged wrong. Exits with 2 when any is.
    Verify {
        name: String,
        #[arg(long, value_name = "DIR")]
        images: PathBuf,
        #[arg(long, value_name = "FILE")]
        labels: Option<PathBuf>,
    },
    /// The task's kept results, newest first: when, verdict, time, what was inspected and why
    /// it failed. --thumbnails writes each one's picture (ID.jpg) into a folder.
    History {
        name: String,
        #[arg(long, default_value_t = 20)]
        limit: u32,
        /// Only failed inspections.
        #[arg(long)]
        failed: bool,
        /// Older than this result id (the next page).
        #[arg(long, value_name = "ID", default_value_t = 0)]
        before: u64,
        #[arg(long, value_name = "DIR")]
        thumbnails: Option<PathBuf>,
    },
}

pub async fn template(
    client: &RovisClient,
    command: TemplateCommand,
    json: bool,
) -> anyhow::Result<()> {
    match command {
        TemplateCommand::Create {
            name,
            source,
            roi,
            description,
        } => {
            let request = pb::CreateTemplateRequest {
                name,
                description,
                source: Some(frame_source(source)?),
                rect: Some(roi),
            };
            let response = client.create_template(request).await?;
            show(json, &response, |response| {
                print_templates(response.template.as_slice())
            })?;
        }
        TemplateCommand::List => {
            let response = client.list_templates().await?;
            show(json, &response, |response| {
                print_templates(&response.templates)
            })?;
        }
        TemplateCommand::Show { name, output } => {
            let mut response = client.get_template(&name).await?;
            save_image(response.image.as_mut(), output.as_deref())?;
            show(json, &response, |response| {
                print_templates(response.template.as_slice());
                if let Some(path) = &output {
                    println!("wrote {}", path.display());
                }
            })?;
        }
        TemplateCommand::Delete { name } => {
            let response = client.delete_template(&name).await?;
            show(json, &response, |_| println!("deleted template '{name}'"))?;
        }
    }
    Ok(())
}

fn print_templates(templates: &[pb::InspectionTemplate]) {
    println!(
        "{:<16} {:>22} {:>11}  {:<12} DESCRIPTION",
        "NAME", "RECT (x,y w×h)", "SOURCE", "SHA-256"
    );
    for template in templates {
        let rect = template.rect.unwrap_or_default();
        println!(
            "{:<16} {:>22} {:>11}  {:<12} {}",
            template.name,
            format!("{},{} {}x{}", rect.x, rect.y, rect.width, rect.height),
            format!("{}x{}", template.source_width, template.source_height),
            template.sha256.get(..12).unwrap_or(""),
            template.description
        );
    }
}

/// Runs a task command; `false` when a verification judged some image wrong.
pub async fn task(client: &RovisClient, command: TaskCommand, json: bool) -> anyhow::Result<bool> {
    match command {
        TaskCommand::Apply { file } => {
            let document = std::fs::read_to_string(&file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            let format = match file.extension().and_then(|extension| extension.to_str()) {
                Some("json") => pb::TaskFormat::Json,
                _ => pb::TaskFormat::Toml,
            };
            let response = client
                .put_task(pb::PutTaskRequest {
                    document,
                    format: format as i32,
                })
                .await?;
            show(json, &response, |response| {
                if let Some(task) = &response.task {
                    println!(
                        "task '{}' version {}{} ({} steps)",
                        task.name,
                        task.version,
                        if response.changed { "" } else { " (unchanged)" },
                        task.steps.len()
                    );
                }
            })?;
        }
        TaskCommand::List => {
            let response = client.list_tasks().await?;
            show(json, &response, |response| {
                println!("{:<16} {:>7}  STEPS", "NAME", "VERSION");
                for task in &response.tasks {
                    let steps: Vec<String> = task
                        .steps
                        .iter()
                        .map(|step| format!("{} ({})", step.name, step.kind))
                        .collect();
                    println!(
                        "{:<16} {:>7}  {}",
                        task.name,
                        task.version,
                        steps.join(", ")
                    );
                }
            })?;
        }
        TaskCommand::Show { name, version } => {
            let response = client.get_task(&name, version).await?;
            show(json, &response, |response| {
                let task = response.task.clone().unwrap_or_default();
                println!(
                    "# task '{}' version {} (versions {:?})",
                    task.name, task.version, response.versions
                );
                print!("{}", response.document);
            })?;
        }
        TaskCommand::Delete { name } => {
            let response = client.delete_task(&name).await?;
            show(json, &response, |_| println!("deleted task '{name}'"))?;
        }
        TaskCommand::Verify {
            name,
            images,
            labels,
        } => return verify(client, name, &images, labels, json).await,
        TaskCommand::History {
            name,
            limit,
            failed,
            before,
            thumbnails,
        } => {
            let request = pb::ListInspectionResultsRequest {
                task: name.clone(),
                limit,
                failed_only: failed,
                before_id: before,
            };
            history(client, request, thumbnails.as_deref(), json).await?;
        }
    }
    Ok(true)
}

/// The failed steps of a result with their reasons, for one line.
fn failures(result: &pb::InspectResponse) -> String {
    result
        .steps
        .iter()
        .filter(|step| !step.passed && step.decides)
        .map(|step| format!("{}: {}", step.name, step.reason))
        .collect::<Vec<_>>()
        .join("; ")
}

async fn history(
    client: &RovisClient,
    request: pb::ListInspectionResultsRequest,
    thumbnails: Option<&std::path::Path>,
    json: bool,
) -> anyhow::Result<()> {
    let response = client.list_inspection_results(request.clone()).await?;
    if let Some(folder) = thumbnails {
        std::fs::create_dir_all(folder)
            .with_context(|| format!("cannot create {}", folder.display()))?;
        for record in &response.results {
            let mut kept = client.get_inspection_result(record.id).await?;
            let path = folder.join(format!("{}.jpg", record.id));
            save_image(kept.thumbnail.as_mut(), Some(&path))?;
        }
    }
    show(json, &response, |response| {
        println!(
            "task '{}': {} results kept, {} passed, {} failed",
            request.task,
            response.kept,
            response.passed,
            response.kept - response.passed
        );
        println!(
            "{:>7}  {:<19}  {:<4} {:>3} {:>7}  {:<44} FAILED STEPS",
            "ID", "TIME (UTC)", "", "V", "MS", "SOURCE"
        );
        for record in &response.results {
            let result = record.result.clone().unwrap_or_default();
            println!(
                "{:>7}  {:<19}  {:<4} {:>3} {:>7.0}  {:<44} {}",
                record.id,
                utc_time(record.inspected_at_ms),
                if result.passed { "PASS" } else { "FAIL" },
                result.version,
                result.millis,
                result.source,
                failures(&result)
            );
        }
        if let Some(folder) = thumbnails {
            println!("thumbnails written to {}", folder.display());
        }
    })
}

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
pub async fn run_inspection(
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
                "  {} {:<18} {:<13} {:>10} {:>7.1} ms  {}{}",
                match (step.passed, step.decides) {
                    (true, _) => "ok  ",
                    (false, true) => "FAIL",
                    (false, false) => "fail",
                },
                step.name,
                step.kind,
                step.value
                    .map_or("-".to_owned(), |value| format!("{value:.3}")),
                step.millis,
                step.reason,
                if step.decides { "" } else { " (not counted)" }
            );
        }
        if let Some(path) = overlay {
            println!("overlay written to {}", path.display());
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

/// One graded image of a verification set.
#[derive(Debug)]
struct Graded {
    file: String,
    should_pass: bool,
}

/// `labels.csv`: `FILE,pass` or `FILE,fail` per line; `#` starts a comment.
fn read_labels(path: &std::path::Path) -> anyhow::Result<Vec<Graded>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the labels file {}", path.display()))?;
    let mut graded = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some((file, label)) = line.split_once(',') else {
            bail!(
                "{}:{}: expected FILE,pass or FILE,fail",
                path.display(),
                number + 1
            );
        };
        let should_pass = match label.trim().to_ascii_lowercase().as_str() {
            "pass" | "good" | "ok" => true,
            "fail" | "bad" | "defect" => false,
            other => bail!(
                "{}:{}: '{other}' is not pass or fail",
                path.display(),
                number + 1
            ),
        };
        graded.push(Graded {
            file: file.trim().to_owned(),
            should_pass,
        });
    }
    if graded.is_empty() {
        bail!("{} lists no images", path.display());
    }
    Ok(graded)
}

/// Verification against graded images: inspects every image the labels file lists and prints
/// the confusion matrix and the images judged wrong; returns whether all were judged right.
pub async fn verify(
    client: &RovisClient,
    task: String,
    images: &std::path::Path,
    labels: Option<PathBuf>,
    json: bool,
) -> anyhow::Result<bool> {
    let labels = labels.unwrap_or_else(|| images.join("labels.csv"));
    let graded = read_labels(&labels)?;
    let progress = if json {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(graded.len() as u64)
    };
    progress.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} images {msg} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    // [label pass/fail][judged pass/fail]
    let mut matrix = [[0u32; 2]; 2];
    let mut wrong = Vec::new();
    for image in &graded {
        progress.set_message(image.file.clone());
        let path = images.join(&image.file);
        let source = frame_source(SourceArguments::image(path))?;
        let answer = client
            .inspect(pb::InspectRequest {
                task: task.clone(),
                source: Some(source),
                ..Default::default()
            })
            .await?;
        matrix[usize::from(!image.should_pass)][usize::from(!answer.passed)] += 1;
        if answer.passed != image.should_pass {
            let reasons: Vec<String> = answer
                .steps
                .iter()
                .filter(|step| !step.passed && step.decides)
                .map(|step| format!("{}: {}", step.name, step.reason))
                .collect();
            wrong.push(serde_json::json!({
                "image": image.file,
                "label": if image.should_pass { "pass" } else { "fail" },
                "judged": if answer.passed { "pass" } else { "fail" },
                "reasons": reasons,
            }));
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let total = graded.len() as u32;
    let right = matrix[0][0] + matrix[1][1];
    let accuracy = f64::from(right) / f64::from(total);
    if json {
        super::print::print_json(&serde_json::json!({
            "task": task,
            "images": total,
            "accuracy": accuracy,
            "passGood": matrix[0][0],
            "failGood": matrix[0][1],
            "passDefective": matrix[1][0],
            "failDefective": matrix[1][1],
            "wrong": wrong,
        }))?;
    } else {
        println!(
            "task '{task}' on {total} graded images: accuracy {:.1} %",
            accuracy * 100.0
        );
        println!("{:<18} {:>12} {:>12}", "", "judged pass", "judged fail");
        println!(
            "{:<18} {:>12} {:>12}",
            "labelled pass", matrix[0][0], matrix[0][1]
        );
        println!(
            "{:<18} {:>12} {:>12}",
            "labelled fail", matrix[1][0], matrix[1][1]
        );
        if wrong.is_empty() {
            println!("no image judged wrong");
        }
        for entry in &wrong {
            println!(
                "wrong: {} (labelled {}, judged {}) {}",
                entry["image"].as_str().unwrap_or(""),
                entry["label"].as_str().unwrap_or(""),
                entry["judged"].as_str().unwrap_or(""),
                entry["reasons"]
            );
        }
    }
    Ok(wrong.is_empty())
}

/// Prints each monitored inspection as it comes: a line per frame, or a JSON object per line.
pub async fn follow_monitor(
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
                "{trigger}frame {:>6} {} {:>6.0} ms  {}  {}",
                result.frame_sequence,
                if result.passed { "PASS" } else { "FAIL" },
                result.millis,
                result.source,
                failures(&result)
            );
        }
    }
    Ok(())
}

pub async fn send_trigger(
    client: &RovisClient,
    camera: String,
    label: String,
    json: bool,
) -> anyhow::Result<()> {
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

/// Run an inspection task on a camera's frame or an image file (offline testing): a line per
/// step with its verdict, measured value, time and reason. Exits with status 2 when the
/// inspection fails (1 is kept for errors).
#[derive(Debug, clap::Args)]
pub struct InspectArguments {
    task: String,
    #[command(flatten)]
    source: SourceArguments,
    /// Override a step's parameter for this run, like `ring_intact.tolerance_px=4`.
    #[arg(long = "set", value_name = "STEP.PARAM=VALUE", value_parser = parse_override)]
    overrides: Vec<pb::ParameterOverride>,
    /// The task version (default: the latest).
    #[arg(long, default_value_t = 0)]
    version: u32,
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
        source,
        overrides,
        version,
        overlay,
    } = arguments;
    let request = pb::InspectRequest {
        task,
        version,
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
    follow_monitor(client, request, json).await?;

    Ok(())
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
    send_trigger(client, camera, label, json).await?;

    Ok(())
}
