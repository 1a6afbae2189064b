//! A full disk: the real rovisd with its data directory on a 1 MiB tmpfs (mounted in a user
//! and mount namespace of its own, so no root is needed and nothing outside sees it). Once the
//! disk is full, inspections keep answering their verdicts (flagged as not kept and counted),
//! a write says that the data directory is full and what to do (RESOURCE_EXHAUSTED; HTTP 507),
//! and reads and health go on.

use std::process::{Command, Stdio};

use rovis_client::{ClientOptions, RovisClient};
use rovis_e2e::{binary, blob_task, metric, noise_upload, refusal, spawn_listening};
use rovis_proto::rovis::v1 as pb;

/// `unshare` and its arguments for a shell run as root of new user and mount namespaces.
const IN_NAMESPACES: [&str; 5] = ["--user", "--map-root-user", "--mount", "sh", "-c"];

/// Whether this machine lets a user mount a tmpfs in namespaces of its own (where it does
/// not, the test says so and does not run).
fn namespaces_allowed() -> bool {
    Command::new("unshare")
        .args(IN_NAMESPACES)
        .arg("mount -t tmpfs -o size=64k tmpfs /mnt")
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|status| status.success())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_keeps_verdicts_coming_and_says_so_on_writes() {
    if !namespaces_allowed() {
        eprintln!(
            "SKIPPED: this machine allows no user and mount namespaces (unshare -rm), so no tmpfs can be mounted without root"
        );
        return;
    }
    let data = tempfile::tempdir().unwrap();
    let config_dir = tempfile::tempdir().unwrap();
    let config = config_dir.path().join("rovis.toml");
    // One small camera, no workcell: its templates would fill the disk at start.
    std::fs::write(
        &config,
        "[[cameras]]\nid = \"bumblebee\"\n[cameras.synthetic]\nseed = 1\n",
    )
    .unwrap();
    let mut command = Command::new("unshare");
    command
        .args(IN_NAMESPACES)
        .arg(r#"mount -t tmpfs -o size=1m tmpfs "$0" && exec "$@""#)
        .arg(data.path())
        .arg(binary("rovisd"))
        .arg("--config")
        .arg(&config)
        .arg("--data-dir")
        .arg(data.path())
        .args(["--grpc-addr", "127.0.0.1:0", "--http-addr", "127.0.0.1:0"]);
    let (mut server, grpc, http) = spawn_listening(command, Stdio::null());
    let client = RovisClient::connect(ClientOptions::new(&grpc))
        .await
        .unwrap();
    let put = |description: &str| pb::PutTaskRequest {
        document: blob_task("line", description),
        format: pb::TaskFormat::Toml as i32,
    };
    client.put_task(put("first")).await.unwrap();
    let inspect = |seed| pb::InspectRequest {
        task: "line".into(),
        source: Some(noise_upload(seed)),
        // Kept as the line's verdicts, as a camera frame's would be.
        production: true,
        ..Default::default()
    };

    // Results and their thumbnails fill the disk...
    let mut kept = 0;
    let mut seed = 0;
    loop {
        seed += 1;
        assert!(
            seed < 5000,
            "the 1 MiB disk never filled: {kept} results kept"
        );
        let answer = client.inspect(inspect(seed)).await.unwrap();
        assert!(answer.passed, "{answer:?}");
        if answer.not_kept {
            assert_eq!(answer.result_id, 0);
            break;
        }
        kept += 1;
    }
    assert!(kept > 0, "the first results were kept");
    eprintln!("the disk filled after {kept} kept results");
    // ...and from then on every inspection still answers, flagged.
    for _ in 0..5 {
        seed += 1;
        let answer = client.inspect(inspect(seed)).await.unwrap();
        assert!(answer.passed && answer.not_kept, "{answer:?}");
        assert!(!answer.steps.is_empty());
    }
    let metrics = reqwest::get(format!("{http}/metrics"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let failures = metric(&metrics, "rovis_history_write_failures_total")
        .unwrap_or_else(|| panic!("no history failure count in {metrics}"));
    assert!(failures >= 6.0, "{failures} failures counted");

    // A write is refused with what to do, over gRPC and HTTP, and changes nothing. (What room
    // the last result left may still hold a version or two of a small task.)
    let mut versions = vec![1];
    let (code, message) = loop {
        assert!(versions.len() < 200, "the full disk took 200 task versions");
        match client
            .put_task(put(&format!("version {}", versions.len() + 1)))
            .await
        {
            Ok(answer) => versions.push(answer.task.unwrap().version),
            Err(error) => {
                let (code, _, message) = refusal(error);
                break (code, message);
            }
        }
    };
    assert_eq!(code, tonic::Code::ResourceExhausted, "{message}");
    assert!(
        message.contains("data directory is full") && message.contains("free space"),
        "{message}"
    );
    let refused = reqwest::Client::new()
        .put(format!("{http}/v1/tasks/line"))
        .header("content-type", "application/toml")
        .body(blob_task("line", "over HTTP"))
        .send()
        .await
        .unwrap();
    assert_eq!(refused.status(), 507);
    assert!(refused.headers().get("retry-after").is_none());
    let body: serde_json::Value = refused.json().await.unwrap();
    assert_eq!(body["code"], "RESOURCE_EXHAUSTED", "{body}");

    // Inspections still answer; reads and health go on; the task is as acknowledged.
    seed += 1;
    let answer = client.inspect(inspect(seed)).await.unwrap();
    assert!(answer.passed && answer.not_kept, "{answer:?}");
    let task = client.get_task("line", 0).await.unwrap();
    assert_eq!(task.versions, versions);
    let last = versions.len();
    let expected = if last == 1 {
        "first".to_owned()
    } else {
        format!("version {last}")
    };
    // Version 0 is the active one (the first: the later ones are drafts); the newest is
    // as acknowledged too.
    assert!(task.document.contains("first"), "{}", task.document);
    let newest = client.get_task("line", last as u32).await.unwrap();
    assert!(newest.document.contains(&expected), "{}", newest.document);
    assert_eq!(
        client.health().await.unwrap(),
        tonic_health::pb::health_check_response::ServingStatus::Serving
    );
    server.kill().unwrap();
    server.wait().unwrap();
}
