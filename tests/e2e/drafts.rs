//! Inspect with a draft document (a task editor's live preview): the draft is checked as PutTask
//! checks a document, judges a frame exactly as the same document stored does, and stores,
//! keeps, counts and publishes nothing; over gRPC, HTTP and the CLI.

use rovis_e2e::{TestServer, config_with, image_source, kept_results, refusal, verdicts_counted};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::CameraConfig;
use serde_json::json;

const SCREW: &str = rovis_service::inspection::BUILT_IN_TASKS[1].1;

/// What a user compares between two runs of one document on one image: everything but
/// timings, ids and provenance.
fn verdicts(result: &pb::InspectResponse) -> Vec<String> {
    let mut lines = vec![format!("passed {}", result.passed)];
    lines.extend(result.steps.iter().map(|step| {
        format!(
            "{} {} passed {} value {:?} margin {:?} region {:?} decides {}",
            step.name, step.kind, step.passed, step.value, step.margin, step.region, step.decides
        )
    }));
    lines
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_draft_judges_as_its_stored_twin_and_stores_keeps_and_counts_nothing() {
    let mut camera = CameraConfig::workcell("workcell");
    camera.frame_rate_hz = Some(2.0);
    let server = TestServer::start(config_with(vec![camera])).await;
    server.wait_ready().await;
    let client = server.client().await;

    // One frame's pixels, judged by the stored task and by the same document as a draft.
    let png = reqwest::get(server.http("/v1/cameras/workcell/frame.png"))
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let upload = image_source(pb::Image {
        encoding: pb::ImageEncoding::Png as i32,
        data: png.to_vec(),
        ..Default::default()
    });
    let stored = client
        .inspect(pb::InspectRequest {
            task: "screw".into(),
            source: Some(upload.clone()),
            ..Default::default()
        })
        .await
        .unwrap();
    let draft_request = pb::InspectRequest {
        draft_document: SCREW.into(),
        draft_format: pb::TaskFormat::Toml as i32,
        source: Some(upload.clone()),
        ..Default::default()
    };
    let draft = client.inspect(draft_request.clone()).await.unwrap();
    assert_eq!(verdicts(&draft), verdicts(&stored));
    assert_eq!((draft.task.as_str(), draft.version), ("screw", 0));
    assert!(
        draft.trial && draft.trial_reason.contains("a draft document"),
        "{draft:?}"
    );
    // Over HTTP/JSON, as a browser's editor sends it.
    let over_http = server
        .post_json(
            "/v1/inspect-draft",
            &json!({
                "draftDocument": SCREW,
                "source": {"camera": {"cameraId": "workcell"}},
            }),
        )
        .await;
    assert_eq!(over_http["task"], json!("screw"), "{over_http}");
    assert_eq!(over_http["trial"], json!(true), "{over_http}");
    // 64-bit integers are strings in proto3 JSON: not kept, so no id.
    assert_eq!(over_http["resultId"], json!("0"), "{over_http}");

    // On a camera frame a draft is still only answered: not kept, not counted as a verdict.
    let (kept_before, metrics_before) = (
        kept_results(&client, "screw").await,
        server.get_text("/metrics").await,
    );
    let on_camera = client
        .inspect(pb::InspectRequest {
            source: Some(rovis_e2e::camera_source("workcell")),
            ..draft_request.clone()
        })
        .await
        .unwrap();
    assert!(on_camera.trial, "{on_camera:?}");
    assert_eq!((on_camera.result_id, on_camera.trigger_id), (0, 0));
    assert_eq!(kept_results(&client, "screw").await, kept_before);
    let metrics_after = server.get_text("/metrics").await;
    assert_eq!(
        verdicts_counted(&metrics_after, "screw"),
        verdicts_counted(&metrics_before, "screw")
    );

    // A bad draft: every problem by its field path, as PutTask would answer; nothing stored.
    let tasks_before = client.list_tasks().await.unwrap();
    let broken = SCREW
        .replace("max = 320", "max = 200")
        .replace("min_score = 0.6", "min_score = 1.5");
    let error = client
        .inspect(pb::InspectRequest {
            draft_document: broken.clone(),
            ..draft_request.clone()
        })
        .await
        .unwrap_err();
    let rovis_client::ClientError::Status {
        code, violations, ..
    } = error
    else {
        panic!("{error}")
    };
    assert_eq!(code, tonic::Code::InvalidArgument);
    let fields: Vec<&str> = violations.iter().map(|v| v.field.as_str()).collect();
    assert_eq!(
        fields,
        ["steps[0].min_score", "steps[1].max"],
        "{violations:?}"
    );
    // A draft runs as written: no stored task, version or overrides beside it.
    for (field, request) in [
        (
            "task",
            pb::InspectRequest {
                task: "screw".into(),
                ..draft_request.clone()
            },
        ),
        (
            "production",
            pb::InspectRequest {
                production: true,
                ..draft_request.clone()
            },
        ),
        (
            "draft_format",
            pb::InspectRequest {
                draft_format: 7,
                ..draft_request.clone()
            },
        ),
    ] {
        let (code, refused, message) = refusal(client.inspect(request).await.unwrap_err());
        assert_eq!(
            (code, refused.as_deref()),
            (tonic::Code::InvalidArgument, Some(field)),
            "{message}"
        );
    }
    let missing = reqwest::Client::new()
        .post(server.http("/v1/inspect-draft"))
        .json(&json!({"source": {"camera": {"cameraId": "workcell"}}}))
        .send()
        .await
        .unwrap();
    assert_eq!(missing.status(), reqwest::StatusCode::BAD_REQUEST);
    assert_eq!(client.list_tasks().await.unwrap(), tasks_before);

    // The CLI: a file tried before `rovis task apply`.
    let folder = tempfile::tempdir().unwrap();
    let file = folder.path().join("screw.toml");
    std::fs::write(&file, SCREW.replace("max = 320", "max = 330")).unwrap();
    let (_, stdout, stderr) = server
        .rovis_status(&[
            "--json",
            "inspect",
            "--draft",
            file.to_str().unwrap(),
            "--camera",
            "workcell",
        ])
        .await;
    let answer: serde_json::Value =
        serde_json::from_str(&stdout).unwrap_or_else(|_| panic!("{stderr}"));
    assert_eq!(answer["trial"], json!(true), "{answer}");
    assert_eq!(client.list_tasks().await.unwrap(), tasks_before);
    server.stop().await;
}
