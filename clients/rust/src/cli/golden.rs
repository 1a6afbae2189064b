//! `rovis golden`: a task's golden set, the images with the verdict each must get that the
//! activation gate judges every new version by.

use std::path::PathBuf;

use anyhow::bail;
use clap::Subcommand;
use rovis_client::{RovisClient, proto as pb};

use super::parse::{SourceArguments, frame_source};
use super::print::{show, utc_time};
use super::tasks::read_labels;

#[derive(Debug, Subcommand)]
pub enum GoldenCommand {
    /// Add images to a task's golden set (replacing any of the same name): a folder in `task
    /// verify`'s layout (DIR/labels.csv: `FILE,pass` or `FILE,fail` per line) with a progress
    /// bar, one image with --expect, or archived results' frames with --expect (`rovis archive
    /// list`). Each is named by its file name without extension, or `result-ID`.
    Add {
        task: String,
        #[arg(long, value_name = "DIR", conflicts_with_all = ["image", "from_results"])]
        images: Option<PathBuf>,
        /// The labels file; default DIR/labels.csv.
        #[arg(long, value_name = "FILE", requires = "images")]
        labels: Option<PathBuf>,
        #[arg(
            long,
            value_name = "FILE",
            requires = "expect",
            conflicts_with = "from_results"
        )]
        image: Option<PathBuf>,
        /// Archived results whose frames join the set, comma-separated.
        #[arg(
            long,
            value_name = "ID,...",
            value_delimiter = ',',
            requires = "expect"
        )]
        from_results: Vec<u64>,
        /// The verdict the image must get: pass or fail.
        #[arg(long, value_parser = ["pass", "fail"])]
        expect: Option<String>,
        /// A value a step must measure on each image, `STEP=VALUE:TOLERANCE` in the step's
        /// unit (`ring_intact=3.2:0.5`); repeatable. The gate refuses a version measuring
        /// otherwise.
        #[arg(long = "value", value_name = "STEP=VALUE:TOLERANCE", value_parser = expected_step)]
        values: Vec<pb::ExpectedStep>,
        /// With --from-results: also expect every value the result measured again within
        /// this share of it (0.05: ±5 %).
        #[arg(long, value_name = "SHARE", requires = "from_results")]
        archived_values_within: Option<f64>,
    },
    /// The task's golden set.
    List { task: String },
    /// Remove one image from the golden set.
    Delete { task: String, name: String },
}

/// A golden image still to store: a file (named by its stem, read when its turn comes) or an
/// archived result's frame.
#[derive(Debug)]
enum Pending {
    File(PathBuf, pb::PutGoldenImageRequest),
    Archived(pb::PutGoldenImageRequest),
}

impl Pending {
    fn request(
        self,
        progress: &indicatif::ProgressBar,
    ) -> anyhow::Result<pb::PutGoldenImageRequest> {
        match self {
            Pending::Archived(request) => {
                progress.set_message(request.name.clone());
                Ok(request)
            }
            Pending::File(path, request) => {
                let name = path
                    .file_stem()
                    .and_then(|stem| stem.to_str())
                    .unwrap_or_default()
                    .to_owned();
                progress.set_message(name.clone());
                let source = frame_source(SourceArguments::image(path))?;
                let Some(pb::frame_source::Source::Image(image)) = source.source else {
                    bail!("not an image file");
                };
                Ok(pb::PutGoldenImageRequest {
                    name,
                    image: Some(image),
                    ..request
                })
            }
        }
    }
}

/// `STEP=VALUE:TOLERANCE`.
fn expected_step(text: &str) -> Result<pb::ExpectedStep, String> {
    let malformed = || format!("'{text}' is not STEP=VALUE:TOLERANCE (ring_intact=3.2:0.5)");
    let (step, rest) = text.split_once('=').ok_or_else(malformed)?;
    let (value, tolerance) = rest.split_once(':').ok_or_else(malformed)?;
    Ok(pb::ExpectedStep {
        step: step.trim().to_owned(),
        value: value.trim().parse().map_err(|_| malformed())?,
        tolerance: tolerance.trim().parse().map_err(|_| malformed())?,
    })
}

pub async fn golden(
    client: &RovisClient,
    command: GoldenCommand,
    json: bool,
) -> anyhow::Result<()> {
    match command {
        GoldenCommand::Add {
            task,
            images,
            labels,
            image,
            from_results,
            expect,
            values,
            archived_values_within,
        } => {
            // Each image's request, made when it is stored (a folder's frames are read one at
            // a time, not all held at once).
            let base = pb::PutGoldenImageRequest {
                task: task.clone(),
                expected_steps: values,
                ..Default::default()
            };
            let mut pending: Vec<Pending> = Vec::new();
            if !from_results.is_empty() {
                let expected_passed = expect.as_deref() == Some("pass");
                for result in from_results {
                    pending.push(Pending::Archived(pb::PutGoldenImageRequest {
                        name: format!("result-{result}"),
                        expected_passed,
                        archived_result: result,
                        archived_values_within: archived_values_within.unwrap_or(0.0),
                        ..base.clone()
                    }));
                }
            } else {
                let graded: Vec<(PathBuf, bool)> = match (images, image, expect) {
                    (Some(folder), _, _) => {
                        let labels = labels.unwrap_or_else(|| folder.join("labels.csv"));
                        read_labels(&labels)?
                            .into_iter()
                            .map(|graded| (folder.join(&graded.file), graded.should_pass))
                            .collect()
                    }
                    (None, Some(file), Some(expect)) => vec![(file, expect == "pass")],
                    _ => bail!(
                        "give --images DIR, --image FILE with --expect pass|fail, or --from-results IDS with --expect"
                    ),
                };
                pending.extend(graded.into_iter().map(|(path, expected_passed)| {
                    Pending::File(
                        path,
                        pb::PutGoldenImageRequest {
                            expected_passed,
                            ..base.clone()
                        },
                    )
                }));
            }
            let progress = if json || pending.len() < 2 {
                indicatif::ProgressBar::hidden()
            } else {
                indicatif::ProgressBar::new(pending.len() as u64)
            };
            let mut stored = Vec::new();
            for item in pending {
                let request = item.request(&progress)?;
                stored.extend(client.put_golden_image(request).await?.image);
                progress.inc(1);
            }
            progress.finish_and_clear();
            show(json, &stored, |stored| {
                println!("{} golden image(s) stored for task '{task}'", stored.len());
            })?;
        }
        GoldenCommand::List { task } => {
            let response = client.list_golden_images(&task).await?;
            show(json, &response, |response| {
                println!(
                    "{:<24} {:<8} {:>11} {:<19} SHA256",
                    "NAME", "EXPECTED", "SIZE", "STORED (UTC)"
                );
                for image in &response.images {
                    let ms = image
                        .created_at
                        .as_ref()
                        .map_or(0, |time| time.seconds * 1000);
                    println!(
                        "{:<24} {:<8} {:>11} {:<19} {}",
                        image.name,
                        if image.expected_passed {
                            "pass"
                        } else {
                            "fail"
                        },
                        format!("{}x{}", image.width, image.height),
                        utc_time(ms),
                        &image.sha256[..image.sha256.len().min(12)]
                    );
                }
            })?;
        }
        GoldenCommand::Delete { task, name } => {
            let response = client.delete_golden_image(&task, &name).await?;
            show(json, &response, |_| {
                println!("golden image '{name}' removed from task '{task}'");
            })?;
        }
    }
    Ok(())
}
