//! The replay archive over a real rovisd and its data directory: what each task's policy
//! keeps, 1,000 archived results replayed identically, a template re-cut after archiving that
//! changes no replay (and another version that does), the quota evicting oldest first without
//! touching the audit trail, archived frames becoming golden images, deletion by an admin,
//! and a frame damaged on disk named as lost.

use std::path::Path;

use opencv::prelude::*;

use rovis_client::RovisClient;
use rovis_e2e::{TestServer, config_with, metric, plate, refusal, synthetic_camera, wait_until};
use rovis_proto::rovis::v1 as pb;

/// The plate task: 1 to 3 squares pass; `archive` is its `[archive]` table.
fn plate_task(name: &str, archive: &str) -> pb::PutTaskRequest {
    pb::PutTaskRequest {
        document: format!(
            "name = \"{name}\"\n{archive}\n[[steps]]\nname = \"squares\"\nkind = \"blob_count\"\n\
             region = [0, 0, 128, 128]\nmin_area_px = 50\nmin_count = 1\nmax_count = 3\n"
        ),
        format: pb::TaskFormat::Toml as i32,
    }
}

/// A production verdict on an uploaded image (the line's camera belongs to another system).
async fn judge(client: &RovisClient, task: &str, image: pb::Image) -> pb::InspectResponse {
    client
        .inspect(pb::InspectRequest {
            task: task.into(),
            source: Some(pb::FrameSource {
                source: Some(pb::frame_source::Source::Image(image)),
            }),
            production: true,
            ..Default::default()
        })
        .await
        .unwrap()
}

async fn archived(client: &RovisClient, task: &str) -> Vec<pb::ArchivedResult> {
    client
        .list_archived_results(pb::ListArchivedResultsRequest {
            task: task.into(),
            limit: 1000,
            ..Default::default()
        })
        .await
        .unwrap()
        .results
}

/// Waits until result `id` is archived: the writer takes results in order, so every result
/// offered before it has then been written or refused.
async fn wait_archived(client: &RovisClient, task: &str, id: u64) {
    wait_until(&format!("result {id} archived"), || async {
        archived(client, task)
            .await
            .iter()
            .any(|record| record.result_id == id)
    })
    .await;
}

async fn replay(client: &RovisClient, id: u64, version: u32) -> pb::ReplayInspectionResponse {
    client
        .replay_inspection(pb::ReplayInspectionRequest {
            result_id: id,
            version,
            ..Default::default()
        })
        .await
        .unwrap()
}

#[tokio::test]
async fn a_thousand_archived_results_replay_identically() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.inspection.archive_queue = 64;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    client
        .put_task(plate_task("plate", "[archive]\nkeep = \"all\""))
        .await
        .unwrap();
    // Plates of 1 to 5 squares, each one shaded, shifted and noisy in its own way; in
    // batches the writer's queue holds, so that none is dropped for being early.
    let mut ids = Vec::new();
    let mut failed = 0;
    for batch in 0..20u64 {
        for index in 0..50u64 {
            let variant = batch * 50 + index + 1;
            let squares = (variant % 5) as u32 + 1;
            let answer = judge(&client, "plate", plate(squares, variant)).await;
            assert_eq!(answer.passed, (1..=3).contains(&squares), "{answer:?}");
            assert!(!answer.trial && answer.result_id != 0, "{answer:?}");
            failed += u32::from(!answer.passed);
            ids.push(answer.result_id);
        }
        wait_archived(&client, "plate", *ids.last().unwrap()).await;
    }
    let listed = client
        .list_archived_results(pb::ListArchivedResultsRequest {
            task: "plate".into(),
            failed_only: true,
            limit: 1,
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(listed.total, failed);
    for id in &ids {
        let answer = replay(&client, *id, 0).await;
        assert!(answer.identical, "result {id}: {:?}", answer.differences);
        assert!(answer.environment_changes.is_empty(), "{answer:?}");
        let replayed = answer.replayed.unwrap();
        assert!(replayed.trial && replayed.result_id == 0, "{replayed:?}");
    }
    // Replays are trials: the history and the verdict counts saw none of them.
    let history = client
        .list_inspection_results(pb::ListInspectionResultsRequest {
            task: "plate".into(),
            limit: 1,
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(history.results[0].id, *ids.last().unwrap());
    let metrics = reqwest::get(format!("{}/metrics", server.http_url))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert_eq!(
        metric(&metrics, "rovis_archive_written_total"),
        Some(1000.0)
    );
    assert_eq!(metric(&metrics, "rovis_archive_dropped_total"), Some(0.0));
}

/// A 200x120 scene: a light field with a dark cross at (`x`, `y`) and a grey bar.
fn scene(x: u32, y: u32) -> pb::Image {
    let (width, height) = (200u32, 120u32);
    let mut pixels = vec![210u8; (width * height * 3) as usize];
    let mut paint = |left: u32, top: u32, w: u32, h: u32, shade: u8| {
        for row in top..top + h {
            for column in left..left + w {
                let at = ((row * width + column) * 3) as usize;
                pixels[at..at + 3].copy_from_slice(&[shade, shade, shade]);
            }
        }
    };
    paint(x, y + 8, 20, 4, 25);
    paint(x + 8, y, 4, 20, 25);
    paint(120, 70, 50, 10, 120);
    pb::Image {
        encoding: pb::ImageEncoding::RawBgr8 as i32,
        width,
        height,
        data: pixels,
    }
}

fn upload(image: pb::Image) -> Option<pb::FrameSource> {
    Some(pb::FrameSource {
        source: Some(pb::frame_source::Source::Image(image)),
    })
}

async fn cut(client: &RovisClient, rect: pb::Rect) {
    client
        .create_template(pb::CreateTemplateRequest {
            name: "mark".into(),
            source: upload(scene(40, 30)),
            rect: Some(rect),
            ..Default::default()
        })
        .await
        .unwrap();
}

const MARKED: &str = "name = \"marked\"\n[archive]\nkeep = \"all\"\n[[steps]]\nname = \"mark\"\nkind = \"locate\"\ntemplate = \"mark\"\nradius_px = 30\nmin_score = 0.3\n";

#[tokio::test]
async fn a_template_recut_after_archiving_changes_no_replay_and_another_version_shows_what_differs()
{
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let cross = pb::Rect {
        x: 34,
        y: 24,
        width: 32,
        height: 32,
    };
    cut(&client, cross).await;
    let put = || pb::PutTaskRequest {
        document: MARKED.into(),
        format: pb::TaskFormat::Toml as i32,
    };
    client.put_task(put()).await.unwrap();
    let answer = judge(&client, "marked", scene(46, 34)).await;
    assert!(answer.passed, "{answer:?}");
    wait_archived(&client, "marked", answer.result_id).await;
    let record = archived(&client, "marked").await.remove(0);
    assert_eq!(record.template_sha256.len(), 1);

    // The task and its template go; "mark" is cut again elsewhere, the task stored again.
    client.delete_task("marked").await.unwrap();
    client.delete_template("mark").await.unwrap();
    cut(
        &client,
        pb::Rect {
            x: 110,
            y: 60,
            width: 64,
            height: 30,
        },
    )
    .await;
    client.put_task(put()).await.unwrap();

    // As archived: the content it ran with, kept in the archive, not the store's "mark".
    let same = replay(&client, answer.result_id, 0).await;
    assert!(same.identical, "{:?}", same.differences);
    assert_eq!(
        same.archived.unwrap().template_sha256,
        record.template_sha256
    );
    // With the task's version 1 as stored now (the new "mark", the bar): found elsewhere.
    let other = replay(&client, answer.result_id, 1).await;
    assert!(!other.identical);
    assert!(
        other
            .differences
            .iter()
            .any(|difference| difference.step == "mark" && difference.field == "region"),
        "{:?}",
        other.differences
    );
    // The same from the CLI: listed, identical as archived, exit status 2 with version 1, and
    // the archived frame made a golden image with its measured values expected.
    let id = answer.result_id.to_string();
    let listed = server.rovis(&["archive", "list", "--task", "marked"]).await;
    assert!(listed.contains(&format!("{id:>8} marked")), "{listed}");
    let same = server.rovis(&["archive", "replay", &id]).await;
    assert!(same.contains(&format!("result {id}: identical")), "{same}");
    let (status, other_text, _) = server
        .rovis_status(&["archive", "replay", &id, "--version", "1"])
        .await;
    assert_eq!(status, 2, "{other_text}");
    assert!(other_text.contains("mark.region: archived"), "{other_text}");
    let golden = server
        .rovis_json(&[
            "golden",
            "add",
            "marked",
            "--from-results",
            &id,
            "--expect",
            "pass",
            "--archived-values-within",
            "0.01",
        ])
        .await;
    assert_eq!(golden[0]["name"], format!("result-{id}"), "{golden}");
    assert_eq!(golden[0]["expectedSteps"][0]["step"], "mark", "{golden}");

    // A version the task does not have is NOT_FOUND; so is a result not archived.
    let (code, _, _) = refusal(
        client
            .replay_inspection(pb::ReplayInspectionRequest {
                result_id: answer.result_id,
                version: 9,
                ..Default::default()
            })
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::NotFound);
    let (code, _, message) = refusal(
        client
            .replay_inspection(pb::ReplayInspectionRequest {
                result_id: 424_242,
                ..Default::default()
            })
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::NotFound);
    assert!(message.contains("ListArchivedResults"), "{message}");
}

/// A 512x512 plate of noise (6 random bits a channel: PNG keeps about 0.6 MB of it) with
/// `squares` dark squares.
fn noisy(squares: u32, seed: u8) -> pb::Image {
    let side = 512u32;
    let mut state = u32::from(seed) * 7919 + 1;
    let mut pixels: Vec<u8> = (0..side * side * 3)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            180 + (state >> 26) as u8
        })
        .collect();
    for square in 0..squares {
        for y in 20..60 {
            for x in 20 + square * 80..60 + square * 80 {
                let at = ((y * side + x) * 3) as usize;
                pixels[at..at + 3].copy_from_slice(&[10, 10, 10]);
            }
        }
    }
    pb::Image {
        encoding: pb::ImageEncoding::RawBgr8 as i32,
        width: side,
        height: side,
        data: pixels,
    }
}

fn noisy_task(keep: &str) -> pb::PutTaskRequest {
    pb::PutTaskRequest {
        document: format!(
            "name = \"noisy\"\n[archive]\nkeep = \"{keep}\"\n[[steps]]\nname = \"squares\"\n\
             kind = \"blob_count\"\nregion = [0, 0, 512, 512]\nmin_area_px = 500\n\
             min_count = 1\nmax_count = 3\n"
        ),
        format: pb::TaskFormat::Toml as i32,
    }
}

fn files_in(folder: &Path) -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir(folder)
        .unwrap()
        .map(|entry| entry.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    files
}

#[tokio::test]
async fn the_policy_the_quota_golden_images_deletion_and_a_damaged_frame() {
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    // Room for one noisy frame, not two.
    config.inspection.archive_max_mb = 1;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let folder = data.path().join("archive");
    client.put_task(noisy_task("failed")).await.unwrap();

    // Failed only: a pass, a trial (overrides) and a failure; only the failure is kept.
    let passed = judge(&client, "noisy", noisy(2, 1)).await;
    assert!(passed.passed, "{passed:?}");
    let trial = client
        .inspect(pb::InspectRequest {
            task: "noisy".into(),
            source: upload(noisy(5, 2)),
            overrides: vec![pb::ParameterOverride {
                step: "squares".into(),
                parameter: "max_count".into(),
                value: "2".into(),
            }],
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(trial.trial && trial.result_id == 0);
    let first = judge(&client, "noisy", noisy(5, 3)).await;
    assert!(!first.passed);
    wait_archived(&client, "noisy", first.result_id).await;
    let kept: Vec<u64> = archived(&client, "noisy")
        .await
        .iter()
        .map(|record| record.result_id)
        .collect();
    assert_eq!(kept, [first.result_id]);
    assert_eq!(files_in(&folder), [format!("{}.png", first.result_id)]);

    // The quota: a second failure evicts the first, file and all; the audit trail stays.
    let audit_before = client.verify_audit().await.unwrap();
    let second = judge(&client, "noisy", noisy(4, 4)).await;
    assert!(!second.passed);
    wait_archived(&client, "noisy", second.result_id).await;
    let listed = client
        .list_archived_results(pb::ListArchivedResultsRequest::default())
        .await
        .unwrap();
    assert_eq!(
        listed
            .results
            .iter()
            .map(|record| record.result_id)
            .collect::<Vec<_>>(),
        [second.result_id]
    );
    assert!(listed.bytes <= listed.max_bytes && listed.max_bytes == 1 << 20);
    assert_eq!(files_in(&folder), [format!("{}.png", second.result_id)]);
    let audit_after = client.verify_audit().await.unwrap();
    assert!(audit_after.intact && audit_after.checked == audit_before.checked);

    // The archived frame, lossless, over HTTP; and as a golden image of its task only.
    let png = reqwest::get(format!(
        "{}/v1/archive/{}/frame.png",
        server.http_url, second.result_id
    ))
    .await
    .unwrap()
    .bytes()
    .await
    .unwrap();
    let frame = rovis_e2e::decode(&png);
    let original = noisy(4, 4);
    assert_eq!(frame.data_bytes().unwrap(), original.data.as_slice());
    let golden = client
        .put_golden_image(pb::PutGoldenImageRequest {
            task: "noisy".into(),
            name: "four-squares".into(),
            archived_result: second.result_id,
            expected_passed: false,
            ..Default::default()
        })
        .await
        .unwrap()
        .image
        .unwrap();
    assert_eq!((golden.width, golden.height), (512, 512));
    // Its archived values become expectations on request: 4 squares, ±5 %.
    let measured = client
        .put_golden_image(pb::PutGoldenImageRequest {
            task: "noisy".into(),
            name: "four-squares-measured".into(),
            archived_result: second.result_id,
            archived_values_within: 0.05,
            ..Default::default()
        })
        .await
        .unwrap()
        .image
        .unwrap();
    assert_eq!(
        measured.expected_steps,
        [pb::ExpectedStep {
            step: "squares".into(),
            value: 4.0,
            tolerance: 0.2,
        }]
    );
    client.put_task(plate_task("other", "")).await.unwrap();
    let (code, field, _) = refusal(
        client
            .put_golden_image(pb::PutGoldenImageRequest {
                task: "other".into(),
                name: "stolen".into(),
                archived_result: second.result_id,
                ..Default::default()
            })
            .await
            .unwrap_err(),
    );
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("archived_result"))
    );

    // A frame changed on disk is named as lost, not replayed as something else.
    let path = folder.join(format!("{}.png", second.result_id));
    let mut bytes = std::fs::read(&path).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0xff;
    std::fs::write(&path, bytes).unwrap();
    let (code, _, message) = refusal(
        client
            .replay_inspection(pb::ReplayInspectionRequest {
                result_id: second.result_id,
                ..Default::default()
            })
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::DataLoss);
    assert!(message.contains("sha256"), "{message}");

    // Deleting (loopback is admin here) removes records and files, with one audit record.
    let deleted = client
        .delete_archived_results(pb::DeleteArchivedResultsRequest {
            task: "noisy".into(),
            up_to_id: 0,
        })
        .await
        .unwrap();
    assert_eq!(deleted.deleted, 1);
    assert!(files_in(&folder).is_empty());
    assert!(archived(&client, "").await.is_empty());
    let trail = client.list_audit_records(0, 1000).await.unwrap();
    let last = trail.records.last().unwrap();
    assert_eq!(last.operation, "DeleteArchivedResults");
    assert!(client.verify_audit().await.unwrap().intact);
}
