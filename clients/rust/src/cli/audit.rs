//! `rovis audit`: who changed what, when and why; `--verify` checks the trail's hash chain.

use clap::Args;
use rovis_client::RovisClient;
use rovis_client::proto as pb;

use super::print::{print_json, utc_time};

/// The audit trail: every change to tasks, templates, containers, calibrations and taught
/// examples, with who made it, when, the content's sha256 before and after, and the reason
/// given (`--reason` on the command that made it).
#[derive(Debug, Args)]
pub struct AuditArguments {
    /// Check the hash chain over every record and name the first record that breaks it
    /// (exit status 2 then) instead of listing.
    #[arg(long)]
    pub verify: bool,
    /// List only records after this id.
    #[arg(long, default_value_t = 0, value_name = "ID")]
    pub after: u64,
    /// At most this many records (all when 0).
    #[arg(long, default_value_t = 0)]
    pub limit: u64,
}

/// Lists (or verifies) the trail; `false` when verification found a break.
pub async fn audit(
    client: &RovisClient,
    arguments: AuditArguments,
    json: bool,
) -> anyhow::Result<bool> {
    if arguments.verify {
        let answer = client.verify_audit().await?;
        if json {
            print_json(&answer)?;
        } else if answer.intact {
            println!(
                "intact: {} record(s), each following from the one before",
                answer.checked
            );
        } else if let Some(record) = &answer.first_broken {
            println!(
                "BROKEN at record {}: its hash does not follow from the record before it \
                 (this record, or one before it, was changed or removed outside rovisd)",
                record.id
            );
            print_record(record);
        }
        return Ok(answer.intact);
    }
    let mut records = Vec::new();
    let mut after = arguments.after;
    loop {
        let page = client.list_audit_records(after, 0).await?;
        let done = page.records.is_empty();
        records.extend(page.records);
        after = page.next_after_id;
        let full = arguments.limit > 0 && records.len() as u64 >= arguments.limit;
        if done || full {
            break;
        }
    }
    if arguments.limit > 0 {
        records.truncate(arguments.limit as usize);
    }
    if json {
        print_json(&records)?;
    } else {
        println!(
            "{:>5} {:<19} {:<24} {:<18} SUBJECT",
            "ID", "TIME (UTC)", "WHO", "OPERATION"
        );
        for record in &records {
            print_record(record);
        }
    }
    Ok(true)
}

fn print_record(record: &pb::AuditRecord) {
    let ms = record.time.as_ref().map_or(0, |time| {
        time.seconds * 1000 + i64::from(time.nanos) / 1_000_000
    });
    println!(
        "{:>5} {:<19} {:<24} {:<18} {}",
        record.id,
        utc_time(ms),
        record.who,
        record.operation,
        record.subject
    );
    let short = |hash: &str| {
        if hash.is_empty() {
            "-".to_owned()
        } else {
            hash.chars().take(12).collect()
        }
    };
    println!(
        "      sha256 {} -> {}{}",
        short(&record.before_sha256),
        short(&record.after_sha256),
        if record.reason.is_empty() {
            String::new()
        } else {
            format!("  reason: {}", record.reason)
        }
    );
}
