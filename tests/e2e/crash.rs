//! Killing rovisd (SIGKILL, no chance to clean up) while it stores what clients send: task
//! versions as fast as they come, and every other kind of write (templates, taught examples,
//! containers, inspection history, a camera's calibration) interleaved. Everything the server
//! acknowledged is there after a restart, and the store opens; and while archiving, after
//! which every archived record has its frame and no frame is left without its record.

use std::collections::HashSet;
use std::process::Child;
use std::time::{Duration, Instant};

use futures::StreamExt;
use rovis_client::{ClientOptions, RovisClient};
use rovis_e2e::{
    FRIDGE_ROI, blob_task, camera_source, container_request, copy_chessboard_pairs, noise_upload,
};
use rovis_proto::rovis::v1 as pb;

/// Starts the real rovisd on ephemeral ports with `data`; returns it and its gRPC URL. Every
/// version is kept (retention would delete the old ones this test reads back).
fn start(data: &std::path::Path) -> (Child, String) {
    start_with(data, "[inspection]\ntask_versions_kept = 10000\n")
}

/// [`start`] with `config` as its configuration file.
fn start_with(data: &std::path::Path, config: &str) -> (Child, String) {
    let config_path = data.join("crash-test.toml");
    std::fs::write(&config_path, config).unwrap();
    let (server, grpc, _) = rovis_e2e::spawn_rovisd(
        &[
            "--config".as_ref(),
            config_path.as_os_str(),
            "--data-dir".as_ref(),
            data.as_os_str(),
            "--grpc-addr".as_ref(),
            "127.0.0.1:0".as_ref(),
            "--http-addr".as_ref(),
            "127.0.0.1:0".as_ref(),
        ],
        std::process::Stdio::null(),
    );
    (server, grpc)
}

/// Every record of the audit trail, page by page.
async fn audit_trail(client: &RovisClient) -> Vec<pb::AuditRecord> {
    let (mut records, mut after) = (Vec::new(), 0);
    loop {
        let page = client.list_audit_records(after, 1000).await.unwrap();
        if page.records.is_empty() {
            return records;
        }
        after = page.next_after_id;
        records.extend(page.records);
    }
}

/// The subjects of the trail's records of `operation`.
fn recorded(records: &[pb::AuditRecord], operation: &str) -> HashSet<String> {
    records
        .iter()
        .filter(|record| record.operation == operation)
        .map(|record| record.subject.clone())
        .collect()
}

fn document(write: u32) -> String {
    blob_task("stress", &format!("write {write}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_kill_during_task_writes_loses_no_acknowledged_version() {
    let data = tempfile::tempdir().unwrap();
    let mut acknowledged: Vec<(u32, u32)> = Vec::new();
    // Where each round's writes end in `acknowledged`: the versions written just before a kill.
    let mut round_ends = Vec::new();
    let mut write = 0u32;
    for round in 0..3u64 {
        let (mut server, grpc) = start(data.path());
        let client = RovisClient::connect(ClientOptions::new(grpc))
            .await
            .unwrap();
        // The kill lands at a different moment of the write stream each round.
        let kill_after = Duration::from_millis(600 + 170 * round);
        let started = Instant::now();
        let killer = std::thread::spawn(move || {
            std::thread::sleep(kill_after);
            server.kill().unwrap();
            server.wait().unwrap();
        });
        while started.elapsed() < kill_after + Duration::from_secs(2) {
            write += 1;
            let put = client
                .put_task(pb::PutTaskRequest {
                    document: document(write),
                    format: pb::TaskFormat::Toml as i32,
                })
                .await;
            match put {
                Ok(answer) => acknowledged.push((answer.task.unwrap().version, write)),
                Err(_) => break,
            }
        }
        killer.join().unwrap();
        round_ends.push(acknowledged.len());
    }
    assert!(
        acknowledged.len() >= 10,
        "only {} writes",
        acknowledged.len()
    );

    let (mut server, grpc) = start(data.path());
    let client = RovisClient::connect(ClientOptions::new(grpc))
        .await
        .unwrap();
    let latest = client.get_task("stress", 0).await.unwrap();
    let versions = latest.versions;
    let last = acknowledged.last().unwrap().0;
    assert!(
        versions.last().copied().unwrap() >= last,
        "acknowledged up to {last}, stored {versions:?}"
    );
    assert_eq!(
        versions,
        (1..=versions.len() as u32).collect::<Vec<_>>(),
        "no gaps"
    );
    // A version and its audit record commit together: after three kills, one record per
    // stored version and none for a version that is not there, the chain intact.
    let records = audit_trail(&client).await;
    let puts: Vec<&pb::AuditRecord> = records
        .iter()
        .filter(|record| {
            record.operation == "PutTask" && record.subject.starts_with("task stress ")
        })
        .collect();
    assert_eq!(puts.len(), versions.len(), "one record per version");
    for (record, version) in puts.iter().zip(&versions) {
        assert!(
            record
                .subject
                .starts_with(&format!("task stress version {version}")),
            "{record:?}"
        );
    }
    let verified = client.verify_audit().await.unwrap();
    assert!(
        verified.intact && verified.checked == records.len() as u64,
        "{verified:?}"
    );
    // Thousands of versions are acknowledged; each one read back costs a call. Read the ones
    // a kill could have lost (the last 20 before each kill) and every 50th of the rest; with
    // the versions gapless and reaching the last acknowledged one, a lost or misnumbered
    // write shows among these.
    let checked: Vec<&(u32, u32)> = acknowledged
        .iter()
        .enumerate()
        .filter(|(index, _)| {
            index % 50 == 0
                || round_ends
                    .iter()
                    .any(|end| index + 20 >= *end && index < end)
        })
        .map(|(_, entry)| entry)
        .collect();
    for (version, write) in checked {
        let stored = client.get_task("stress", *version).await.unwrap();
        assert!(
            stored.document.contains(&format!("write {write}\"")),
            "version {version}: {}",
            stored.document
        );
    }
    server.kill().unwrap();
    server.wait().unwrap();
}

/// The default cameras (the synthetic stereo camera; no workcell, whose 14 MP frames this
/// test does not need) and a recorded camera replaying OpenCV's chessboard pairs from
/// `chessboards`, with retention off so that nothing acknowledged is pruned.
fn every_kind_config(chessboards: &std::path::Path) -> String {
    format!(
        r#"[inspection]
task_versions_kept = 10000
history_per_task = 10000

[storage]
max_templates = 10000
max_containers = 10000
max_examples = 10000

[[cameras]]
id = "bumblebee"
frame_rate_hz = 10
[cameras.synthetic]
seed = 1

[[cameras]]
id = "recorded"
frame_rate_hz = 30
[cameras.files]
path = "{}"
"#,
        chessboards.display()
    )
}

/// What the server acknowledged.
#[derive(Debug, Default)]
struct Acknowledged {
    /// Template names and their pixels' SHA-256.
    templates: Vec<(String, String)>,
    examples: Vec<u64>,
    containers: Vec<String>,
    /// History: result id and verdict.
    results: Vec<(u64, bool)>,
    /// Each calibration attempt in order: its right projection once acknowledged, None when
    /// the kill came first.
    calibrations: Vec<Option<Vec<f64>>>,
}

/// One write of kind `write % 4`, recorded in `acknowledged` once the server answers; the
/// error once the server is gone.
async fn write_one(
    client: &RovisClient,
    write: u32,
    acknowledged: &mut Acknowledged,
) -> Result<(), rovis_client::ClientError> {
    match write % 4 {
        0 => {
            let name = format!("t{write}");
            let created = client
                .create_template(pb::CreateTemplateRequest {
                    name: name.clone(),
                    source: Some(noise_upload(write)),
                    rect: Some(pb::Rect {
                        x: 8,
                        y: 8,
                        width: 32,
                        height: 24,
                    }),
                    ..Default::default()
                })
                .await?;
            acknowledged
                .templates
                .push((name, created.template.unwrap().sha256));
        }
        1 => {
            let taught = client
                .teach_object_class(pb::TeachObjectClassRequest {
                    source: Some(camera_source("bumblebee")),
                    roi: Some(FRIDGE_ROI),
                    object_class: pb::ObjectClass::Bottle as i32,
                    ..Default::default()
                })
                .await?;
            acknowledged.examples.push(taught.example.unwrap().id);
        }
        2 => {
            let name = format!("c{write}");
            client
                .create_container(container_request(&name, camera_source("bumblebee")))
                .await?;
            acknowledged.containers.push(name);
        }
        _ => {
            let inspected = client
                .inspect(pb::InspectRequest {
                    task: "stress".into(),
                    source: Some(noise_upload(write)),
                    // Kept as the line's verdicts, as a camera frame's would be.
                    production: true,
                    ..Default::default()
                })
                .await?;
            assert_ne!(inspected.result_id, 0, "kept: {:?}", inspected.not_kept);
            acknowledged
                .results
                .push((inspected.result_id, inspected.passed));
        }
    }
    Ok(())
}

/// A calibration of the recorded camera from 8 captured pairs, stored as its calibration: its
/// right projection once the server says it is stored, None if the stream broke first.
async fn calibrate(client: RovisClient) -> Option<Vec<f64>> {
    let mut events = client
        .calibrate(pb::CalibrateRequest {
            pattern: Some(pb::ChessboardPattern {
                columns: 9,
                rows: 6,
                square_m: 0.025,
            }),
            capture_pairs: 8,
            capture_interval_ms: 1,
            camera_id: "recorded".into(),
            ..Default::default()
        })
        .await
        .ok()?;
    while let Some(event) = events.next().await {
        if let Some(pb::calibrate_response::Event::Result(result)) = event.ok()?.event {
            return Some(result.calibration?.projection_right);
        }
    }
    None
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_kill_during_every_other_kind_of_write_loses_nothing_acknowledged() {
    let data = tempfile::tempdir().unwrap();
    let chessboards = tempfile::tempdir().unwrap();
    copy_chessboard_pairs(chessboards.path());
    let config = every_kind_config(chessboards.path());
    let mut acknowledged = Acknowledged::default();
    let mut write = 0u32;
    for round in 0..3u64 {
        let (mut server, grpc) = start_with(data.path(), &config);
        let client = RovisClient::connect(ClientOptions::new(grpc))
            .await
            .unwrap();
        if round == 0 {
            // The task the history is kept for, before the first kill.
            client
                .put_task(pb::PutTaskRequest {
                    document: document(0),
                    format: pb::TaskFormat::Toml as i32,
                })
                .await
                .unwrap();
        }
        // The kill lands at another point of the writes (and of the calibration) each round.
        let kill_after = Duration::from_millis(2500 + 900 * round);
        let started = Instant::now();
        let killer = std::thread::spawn(move || {
            std::thread::sleep(kill_after);
            server.kill().unwrap();
            server.wait().unwrap();
        });
        // A calibration takes about two seconds: it starts so that the kill cuts it off early,
        // late, or not at all.
        let calibrating = client.clone();
        let calibration_starts =
            kill_after.saturating_sub(Duration::from_millis(300 + 700 * round));
        let calibration = tokio::spawn(async move {
            tokio::time::sleep(calibration_starts).await;
            calibrate(calibrating).await
        });
        while started.elapsed() < kill_after + Duration::from_secs(2) {
            write += 1;
            if write_one(&client, write, &mut acknowledged).await.is_err() {
                break;
            }
        }
        acknowledged.calibrations.push(calibration.await.unwrap());
        killer.join().unwrap();
    }
    assert!(
        acknowledged.templates.len() >= 2
            && acknowledged.examples.len() >= 2
            && acknowledged.containers.len() >= 2
            && acknowledged.results.len() >= 2,
        "too few writes to tell: {acknowledged:?}"
    );
    eprintln!(
        "acknowledged before the kills: {} templates, {} examples, {} containers, {} results, calibrations {:?}",
        acknowledged.templates.len(),
        acknowledged.examples.len(),
        acknowledged.containers.len(),
        acknowledged.results.len(),
        acknowledged
            .calibrations
            .iter()
            .map(Option::is_some)
            .collect::<Vec<_>>()
    );

    let (mut server, grpc) = start_with(data.path(), &config);
    let client = RovisClient::connect(ClientOptions::new(grpc))
        .await
        .unwrap();
    let templates: HashSet<(String, String)> = client
        .list_templates()
        .await
        .unwrap()
        .templates
        .into_iter()
        .map(|template| (template.name, template.sha256))
        .collect();
    for template in &acknowledged.templates {
        assert!(templates.contains(template), "template {template:?} lost");
    }
    let examples: HashSet<u64> = client
        .list_object_examples()
        .await
        .unwrap()
        .examples
        .into_iter()
        .map(|example| example.id)
        .collect();
    for id in &acknowledged.examples {
        assert!(examples.contains(id), "taught example {id} lost");
    }
    let containers: HashSet<String> = client
        .list_containers()
        .await
        .unwrap()
        .containers
        .into_iter()
        .map(|container| container.name)
        .collect();
    for name in &acknowledged.containers {
        assert!(containers.contains(name), "container {name} lost");
    }
    // Each stored template, example and created container has its record, and each record
    // its change: the two commit together, whenever the kill came.
    let records = audit_trail(&client).await;
    assert_eq!(
        recorded(&records, "CreateTemplate"),
        templates
            .iter()
            .map(|(name, _)| format!("template {name}"))
            .collect(),
    );
    let taught: HashSet<u64> = recorded(&records, "TeachObjectClass")
        .iter()
        .filter_map(|subject| {
            subject
                .strip_prefix("example ")?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .collect();
    assert_eq!(
        taught,
        examples.iter().copied().filter(|id| *id > 0).collect()
    );
    let created: HashSet<String> = client
        .list_containers()
        .await
        .unwrap()
        .containers
        .into_iter()
        .filter(|container| container.origin == pb::ContainerOrigin::Stored as i32)
        .map(|container| format!("container {}", container.name))
        .collect();
    assert_eq!(recorded(&records, "CreateContainer"), created);
    assert!(client.verify_audit().await.unwrap().intact);
    for (id, passed) in &acknowledged.results {
        let record = client
            .get_inspection_result(*id)
            .await
            .unwrap_or_else(|error| panic!("result {id} lost: {error}"))
            .record
            .unwrap();
        assert_eq!(record.result.unwrap().passed, *passed, "result {id}");
    }
    // The stored calibration is the last acknowledged one, unless an attempt the kill cut off
    // came after it (that one may have been stored before its answer was sent).
    let last_acknowledged = acknowledged.calibrations.iter().rposition(Option::is_some);
    if let Some(last) = last_acknowledged {
        let stored = client
            .get_calibration("recorded")
            .await
            .unwrap()
            .calibration
            .unwrap();
        let cut_off_later = acknowledged.calibrations[last + 1..]
            .iter()
            .any(Option::is_none);
        if !cut_off_later {
            assert_eq!(
                Some(&stored.projection_right),
                acknowledged.calibrations[last].as_ref(),
                "the acknowledged calibration"
            );
        }
        assert!(stored.source.contains("stored"), "{}", stored.source);
    }
    server.kill().unwrap();
    server.wait().unwrap();
}

/// Killed while archiving: the writer's files and records land in either order of a crash,
/// and after the restart every record listed replays (its frame is there and whole) and no
/// file is left without its record.
#[tokio::test]
async fn a_kill_while_archiving_leaves_every_record_with_its_frame() {
    let data = tempfile::tempdir().unwrap();
    let config = "[inspection]\narchive_queue = 64\n";
    let mut inspected = 0;
    for round in 0..2u64 {
        let (mut server, grpc) = start_with(data.path(), config);
        let client = RovisClient::connect(ClientOptions::new(grpc))
            .await
            .unwrap();
        let document = blob_task("archived", "every result archived")
            .replace("[[steps]]", "[archive]\nkeep = \"all\"\n[[steps]]");
        client
            .put_task(pb::PutTaskRequest {
                document,
                format: pb::TaskFormat::Toml as i32,
            })
            .await
            .unwrap();
        let kill_after = Duration::from_millis(700 + 300 * round);
        let started = Instant::now();
        let killer = std::thread::spawn(move || {
            std::thread::sleep(kill_after);
            server.kill().unwrap();
            server.wait().unwrap();
        });
        while started.elapsed() < kill_after + Duration::from_secs(2) {
            let answer = client
                .inspect(pb::InspectRequest {
                    task: "archived".into(),
                    source: Some(camera_source("bumblebee")),
                    ..Default::default()
                })
                .await;
            match answer {
                Ok(answer) if answer.result_id != 0 => inspected += 1,
                Ok(_) => {}
                Err(_) => break,
            }
        }
        killer.join().unwrap();
    }
    assert!(inspected >= 5, "only {inspected} inspections");

    let (mut server, grpc) = start_with(data.path(), config);
    let client = RovisClient::connect(ClientOptions::new(grpc))
        .await
        .unwrap();
    let listed = client
        .list_archived_results(pb::ListArchivedResultsRequest {
            limit: 1000,
            ..Default::default()
        })
        .await
        .unwrap()
        .results;
    assert!(!listed.is_empty(), "nothing was archived before the kills");
    for record in &listed {
        let replay = client
            .replay_inspection(pb::ReplayInspectionRequest {
                result_id: record.result_id,
                ..Default::default()
            })
            .await
            .unwrap();
        assert!(replay.identical, "{:?}", replay.differences);
    }
    let mut files: Vec<String> = std::fs::read_dir(data.path().join("archive"))
        .unwrap()
        .map(|entry| entry.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    let mut expected: Vec<String> = listed
        .iter()
        .map(|record| format!("{}.png", record.result_id))
        .collect();
    expected.sort();
    assert_eq!(files, expected, "a file for every record and none besides");
    server.kill().unwrap();
    server.wait().unwrap();
}
