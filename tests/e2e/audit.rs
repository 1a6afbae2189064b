//! The audit trail: who changed what and why, read with the CLI, and a record changed behind
//! rovisd's back found by `rovis audit --verify`.

use rovis_client::ClientOptions;
use rovis_e2e::{TestServer, blob_task, config_with, named_tokens, synthetic_camera};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::Role;

#[tokio::test]
async fn every_change_is_recorded_with_who_and_why_and_a_tampered_record_is_named() {
    let folder = tempfile::tempdir().unwrap();
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    config.auth.tokens = named_tokens(
        folder.path(),
        &[("qe", Role::Engineer), ("hmi", Role::Operator)],
    );
    let server = TestServer::start(config).await;
    let reason = "Ringtoleranz geändert (ECR-118)";
    let engineer = server
        .client_with(ClientOptions {
            token: Some("qe-secret".into()),
            reason: Some(reason.into()),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await;
    let put = |description: &str| pb::PutTaskRequest {
        document: blob_task("line", description),
        format: pb::TaskFormat::Toml as i32,
    };
    engineer.put_task(put("first")).await.unwrap();
    engineer.put_task(put("second")).await.unwrap();
    engineer
        .activate_task(pb::ActivateTaskRequest {
            name: "line".into(),
            version: 2,
            ..Default::default()
        })
        .await
        .unwrap();

    // A reason too long is refused before anything changes: no version, no record.
    let http = reqwest::Client::new();
    let refused = http
        .put(server.http("/v1/tasks/line"))
        .bearer_auth("qe-secret")
        .header("x-rovis-reason", "x".repeat(501))
        .body(blob_task("line", "third"))
        .send()
        .await
        .unwrap();
    assert_eq!(refused.status(), 400);
    let body: serde_json::Value = refused.json().await.unwrap();
    assert_eq!(body["violations"][0]["field"], "x-rovis-reason", "{body}");
    assert_eq!(engineer.get_task("line", 0).await.unwrap().versions, [1, 2]);

    let listed = server
        .rovis(&["--token", "qe-secret", "--json", "audit"])
        .await;
    let records: Vec<serde_json::Value> = serde_json::from_str(&listed).unwrap();
    let summary: Vec<(&str, &str, &str)> = records
        .iter()
        .map(|record| {
            (
                record["operation"].as_str().unwrap(),
                record["who"].as_str().unwrap(),
                record["reason"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        summary,
        [
            ("PutTask", "token:qe", reason),
            ("PutTask", "token:qe", reason),
            ("ActivateTask", "token:qe", reason),
        ]
    );
    assert_eq!(
        records[2]["subject"], "task line active version 1 -> 2 (no golden set to judge by)",
        "{records:?}"
    );
    // Reading the trail is the engineer's; the operator hears why not.
    let (status, _, stderr) = server
        .rovis_status(&["--token", "hmi-secret", "audit"])
        .await;
    assert_eq!(status, 1);
    assert!(stderr.contains("PERMISSION_DENIED"), "{stderr}");
    let intact = server
        .rovis(&["--token", "qe-secret", "audit", "--verify"])
        .await;
    assert!(intact.starts_with("intact: 3 record(s)"), "{intact}");

    // Someone with the file rewrites who made the second change.
    let database =
        rusqlite::Connection::open(data.path().join(rovis_service::store::DATABASE_FILE)).unwrap();
    database
        .execute_batch(
            "DROP TRIGGER audit_no_update; UPDATE audit SET who = 'token:hmi' WHERE id = 2;",
        )
        .unwrap();
    drop(database);
    let (status, stdout, stderr) = server
        .rovis_status(&["--token", "qe-secret", "audit", "--verify"])
        .await;
    assert_eq!(status, 2, "{stderr}");
    assert!(stdout.starts_with("BROKEN at record 2"), "{stdout}");
    server.stop().await;
}
