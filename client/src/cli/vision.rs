//! The vision commands' output: segmentation results with their pictures, and the tracking
//! stream.

use std::path::Path;

use anyhow::Context;
use futures::StreamExt;
use rovis_client::{RovisClient, proto as pb};

use super::print::{print_json, print_segmentation};

/// Writes the overlay and masks the response carries to files (and drops their bytes from
/// the printed response), then prints it.
pub fn segment(
    mut response: pb::SegmentAndRecognizeResponse,
    overlay: Option<&Path>,
    masks: Option<&Path>,
    json: bool,
) -> anyhow::Result<()> {
    super::files::save_image(response.overlay.as_mut(), overlay)?;
    let mut written = 0;
    if let Some(directory) = masks {
        std::fs::create_dir_all(directory)
            .with_context(|| format!("cannot create {}", directory.display()))?;
        for (index, object) in response.objects.iter_mut().enumerate() {
            if let Some(mask) = object.mask.as_mut() {
                let path =
                    directory.join(format!("object-{}-{}.png", index + 1, object.class_name));
                std::fs::write(&path, &mask.data)
                    .with_context(|| format!("cannot write {}", path.display()))?;
                mask.data.clear();
                written += 1;
            }
        }
    }
    if json {
        print_json(&response)?;
    } else {
        print_segmentation(&response, overlay);
        if let Some(directory) = masks {
            println!("{written} mask(s) written to {}", directory.display());
        }
    }
    Ok(())
}

/// Prints the tracking stream as it comes: a line per frame, or a JSON object per line.
pub async fn track(
    client: &RovisClient,
    request: pb::TrackSegmentationRequest,
    json: bool,
) -> anyhow::Result<()> {
    let mut updates = client.track_segmentation(request).await?;
    while let Some(update) = updates.next().await {
        let update = update.map_err(rovis_client::ClientError::from)?;
        if json {
            println!("{}", serde_json::to_string(&update)?);
            continue;
        }
        let objects: Vec<String> = update
            .objects
            .iter()
            .map(|tracked| {
                let object = tracked.object.clone().unwrap_or_default();
                let interval = object.hue_interval.unwrap_or_default();
                format!(
                    "#{} {} {}..{} I={} {}",
                    tracked.id,
                    object.class_name,
                    interval.lo,
                    interval.hi,
                    object
                        .uncertainty
                        .map_or("-".to_owned(), |value| format!("{value:.3}")),
                    if tracked.locked {
                        format!("locked, {} moves", tracked.iterations)
                    } else {
                        "acquired".to_owned()
                    }
                )
            })
            .collect();
        println!(
            "frame {:>6} {:>6.1} ms{} {}{}",
            update.frame_sequence,
            update.processing_ms,
            if update.full_sweep {
                " sweep"
            } else {
                "      "
            },
            if objects.is_empty() {
                "no objects".to_owned()
            } else {
                objects.join(" | ")
            },
            if update.retired_ids.is_empty() {
                String::new()
            } else {
                format!(" (retired {:?})", update.retired_ids)
            }
        );
    }
    Ok(())
}
