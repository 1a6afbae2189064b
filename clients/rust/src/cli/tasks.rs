//! `rovis task ...`: task documents with their versions, each task's kept results, and
//! offline testing against labelled images (`verify`).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Subcommand;
use rovis_client::{RovisClient, proto as pb};

use super::files::save_image;
use super::parse::{SourceArguments, frame_source};
use super::print::{failures, show, utc_time};

#[derive(Debug, Subcommand)]
pub enum TaskCommand {
    /// Store a task document (.toml, or .json) as the task's next version; every problem of
    /// the document is listed with the path of its field. A new task's first version is
    /// active at once; a later one is a draft until `rovis task activate` (or --activate).
    Apply {
        file: PathBuf,
        /// Activate the stored version too: inspections of version 0 run it from now on.
        #[arg(long)]
        activate: bool,
    },
    /// Every task's active version, with its newest stored one when that is a draft.
    List,
    /// Make a stored version the task's active one: every inspection, monitor and trigger of
    /// version 0 runs it from now on (running monitors switch at their next frame).
    ///
    /// The gate judges the version over the task's golden set first (`rovis golden`) and
    /// refuses on an escape, false rejects over the task's budget or a deciding margin under
    /// its minimum, naming each image.
    Activate {
        name: String,
        version: u32,
        /// Judge the version over the golden set and print the report; activate nothing.
        #[arg(long)]
        dry_run: bool,
        /// Activate past the gate's refusal (admin role, with --reason).
        #[arg(long)]
        force: bool,
    },
    /// Print a task's document (the active version, or --version N).
    Show {
        name: String,
        #[arg(long, default_value_t = 0)]
        version: u32,
    },
    /// Delete a task with all its versions.
    Delete { name: String },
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

/// Runs a task command; `false` when a verification judged some image wrong.
pub async fn task(client: &RovisClient, command: TaskCommand, json: bool) -> anyhow::Result<bool> {
    match command {
        TaskCommand::Apply { file, activate } => {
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
            let task = response.task.clone().unwrap_or_default();
            if activate && task.version != task.active_version {
                let activated = client
                    .activate_task(pb::ActivateTaskRequest {
                        name: task.name.clone(),
                        version: task.version,
                        ..Default::default()
                    })
                    .await?;
                show(json, &activated, |activated| {
                    print_activated(&task.name, activated)
                })?;
                return Ok(true);
            }
            show(json, &response, |response| {
                let draft = if task.version == task.active_version {
                    String::new()
                } else {
                    format!(
                        ", a draft: version {} stays active until `rovis task activate {} {}`",
                        task.active_version, task.name, task.version
                    )
                };
                println!(
                    "task '{}' version {}{} ({} steps{draft})",
                    task.name,
                    task.version,
                    if response.changed { "" } else { " (unchanged)" },
                    task.steps.len()
                );
            })?;
        }
        TaskCommand::Activate {
            name,
            version,
            dry_run,
            force,
        } => {
            let response = client
                .activate_task(pb::ActivateTaskRequest {
                    name: name.clone(),
                    version,
                    dry_run,
                    force,
                    ..Default::default()
                })
                .await?;
            show(json, &response, |response| {
                if let Some(report) = &response.gate {
                    print_gate(report);
                }
                if dry_run {
                    println!("dry run: nothing activated");
                } else {
                    print_activated(&name, response);
                }
            })?;
            if dry_run {
                return Ok(response.gate.is_none_or(|report| report.passed));
            }
        }
        TaskCommand::List => {
            let response = client.list_tasks().await?;
            show(json, &response, |response| {
                println!("{:<16} {:>7} {:>7}  STEPS", "NAME", "ACTIVE", "LATEST");
                for task in &response.tasks {
                    let steps: Vec<String> = task
                        .steps
                        .iter()
                        .map(|step| format!("{} ({})", step.name, step.kind))
                        .collect();
                    println!(
                        "{:<16} {:>7} {:>7}  {}",
                        task.name,
                        task.version,
                        task.latest_version,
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
                    "# task '{}' version {} (versions {:?}, active {})",
                    task.name, task.version, response.versions, task.active_version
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

/// The gate's report: a line per golden image, then the verdict.
fn print_gate(report: &pb::GateReport) {
    if report.images == 0 {
        println!("gate: the task has no golden set, nothing to judge by (rovis golden add)");
        return;
    }
    println!(
        "{:<24} {:<8} {:<7} {:<7} {:<13} CLOSEST STEP",
        "GOLDEN IMAGE", "EXPECTED", "JUDGED", "ACTIVE", "PROBLEM"
    );
    let word = |passed: bool| if passed { "pass" } else { "fail" };
    for verdict in &report.verdicts {
        println!(
            "{:<24} {:<8} {:<7} {:<7} {:<13} {}{}",
            verdict.image,
            word(verdict.expected_passed),
            word(verdict.passed),
            word(verdict.active_passed),
            if verdict.problem.is_empty() {
                "-"
            } else {
                &verdict.problem
            },
            verdict.closest_step,
            verdict
                .closest_margin
                .map_or(String::new(), |margin| format!(" (margin {margin:+.3})"))
        );
    }
    println!(
        "gate: {} for version {} over {} image(s): {} escape(s), {} false reject(s) (budget {}), {} under margin {}{} ({:.0} ms)",
        if report.passed { "PASSED" } else { "REFUSED" },
        report.version,
        report.images,
        report.escapes,
        report.false_rejects,
        report.false_reject_budget,
        report.near_limit,
        report.min_margin,
        if report.forced { ", FORCED" } else { "" },
        report.millis
    );
}

fn print_activated(name: &str, response: &pb::ActivateTaskResponse) {
    let version = response.task.as_ref().map_or(0, |task| task.version);
    if version == response.previous_version {
        println!("task '{name}' version {version} was already active");
    } else {
        println!(
            "task '{name}' version {version} is active (was version {})",
            response.previous_version
        );
    }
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

/// One graded image of a verification set.
#[derive(Debug)]
pub(super) struct Graded {
    pub(super) file: String,
    pub(super) should_pass: bool,
}

/// `labels.csv`: `FILE,pass` or `FILE,fail` per line; `#` starts a comment.
pub(super) fn read_labels(path: &std::path::Path) -> anyhow::Result<Vec<Graded>> {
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
