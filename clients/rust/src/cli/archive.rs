//! `rovis archive`: the replay archive. Production results a task's `[archive]` policy keeps,
//! with their frames lossless: listed, replayed (exactly as they ran, or with another
//! version: "what would version 4 have said about last night's rejects?"), deleted.

use clap::Subcommand;
use rovis_client::{RovisClient, proto as pb};

use super::print::{show, utc_time};

#[derive(Debug, Subcommand)]
pub enum ArchiveCommand {
    /// Archived results, newest first, with what the archive holds of its quota.
    List {
        /// Only this task's.
        #[arg(long)]
        task: Option<String>,
        /// Only failed results.
        #[arg(long)]
        failed: bool,
        /// At most this many (at most 1000).
        #[arg(long, default_value_t = 50)]
        limit: u32,
        /// Only results older than this id (the next page).
        #[arg(long, value_name = "ID", default_value_t = 0)]
        before: u64,
    },
    /// Run archived results again on their frames and say, for each, whether every step came
    /// out the same or what differs. Exit status 2 when any differs.
    Replay {
        /// Result ids (ListInspectionResults, `rovis archive list`).
        #[arg(required = true, value_name = "ID")]
        results: Vec<u64>,
        /// Replay with this stored version of the task instead of what each result ran with.
        #[arg(long, default_value_t = 0)]
        version: u32,
    },
    /// Delete archived results (the admin role; recorded in the audit trail).
    Delete {
        /// Only this task's; without it every task's.
        #[arg(long)]
        task: Option<String>,
        /// Only results up to this id; without it all.
        #[arg(long, value_name = "ID", default_value_t = 0)]
        up_to: u64,
    },
}

/// Runs the command; `false` when a replay differed.
pub async fn archive(
    client: &RovisClient,
    command: ArchiveCommand,
    json: bool,
) -> anyhow::Result<bool> {
    match command {
        ArchiveCommand::List {
            task,
            failed,
            limit,
            before,
        } => {
            let response = client
                .list_archived_results(pb::ListArchivedResultsRequest {
                    task: task.unwrap_or_default(),
                    limit,
                    before_id: before,
                    failed_only: failed,
                })
                .await?;
            show(json, &response, print_list)?;
        }
        ArchiveCommand::Replay { results, version } => {
            let progress = if json || results.len() < 2 {
                indicatif::ProgressBar::hidden()
            } else {
                indicatif::ProgressBar::new(results.len() as u64)
            };
            let mut answers = Vec::new();
            for result_id in results {
                progress.set_message(format!("result {result_id}"));
                let answer = client
                    .replay_inspection(pb::ReplayInspectionRequest {
                        result_id,
                        version,
                        ..Default::default()
                    })
                    .await?;
                progress.inc(1);
                answers.push(answer);
            }
            progress.finish_and_clear();
            let identical = answers.iter().all(|answer| answer.identical);
            show(json, &answers, |answers| {
                for answer in answers {
                    print_replay(answer);
                }
            })?;
            return Ok(identical);
        }
        ArchiveCommand::Delete { task, up_to } => {
            let response = client
                .delete_archived_results(pb::DeleteArchivedResultsRequest {
                    task: task.clone().unwrap_or_default(),
                    up_to_id: up_to,
                })
                .await?;
            show(json, &response, |response| {
                println!(
                    "{} archived result(s) of {} deleted",
                    response.deleted,
                    task.as_deref()
                        .map_or("every task".to_owned(), |task| format!("task '{task}'"))
                );
            })?;
        }
    }
    Ok(true)
}

fn print_list(response: &pb::ListArchivedResultsResponse) {
    println!(
        "{:>8} {:<20} {:>4} {:<7} {:<19} {:>11} {:>9}",
        "RESULT", "TASK", "VER", "VERDICT", "INSPECTED (UTC)", "SIZE", "FRAME MB"
    );
    for record in &response.results {
        let ms = record
            .inspected_at
            .as_ref()
            .map_or(0, |time| time.seconds * 1000);
        println!(
            "{:>8} {:<20} {:>4} {:<7} {:<19} {:>11} {:>9.1}",
            record.result_id,
            record.task,
            record.version,
            if record.passed { "pass" } else { "FAIL" },
            utc_time(ms),
            format!("{}x{}", record.width, record.height),
            record.frame_bytes as f64 / 1e6
        );
    }
    println!(
        "{} of {} shown; the archive holds {:.1} of {:.0} MB",
        response.results.len(),
        response.total,
        response.bytes as f64 / 1e6,
        response.max_bytes as f64 / 1e6
    );
}

fn print_replay(answer: &pb::ReplayInspectionResponse) {
    let id = answer
        .archived
        .as_ref()
        .map_or(0, |record| record.result_id);
    let version = answer
        .replayed
        .as_ref()
        .map_or(0, |replayed| replayed.version);
    if answer.identical {
        println!("result {id}: identical (version {version})");
    } else {
        println!(
            "result {id}: {} difference(s) (version {version})",
            answer.differences.len()
        );
        for difference in &answer.differences {
            let step = if difference.step.is_empty() {
                "verdict"
            } else {
                difference.step.as_str()
            };
            println!(
                "  {step}.{}: archived {}, replayed {}",
                difference.field, difference.archived, difference.replayed
            );
        }
    }
    for change in &answer.environment_changes {
        println!("  note: {change}");
    }
}
