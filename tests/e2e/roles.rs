//! Roles: each named token may call what the role table gives its role, over gRPC (the typed
//! client) and HTTP (curl, a foreign client); a refusal is PERMISSION_DENIED / 403 and changes
//! nothing.

use rovis_client::{ClientOptions, RovisClient};
use rovis_e2e::{
    TestServer, blob_task, config_with, named_tokens, noise_upload, refusal, synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::Role;

/// Holders and their roles; each token is `{name}-secret`.
const HOLDERS: [(&str, Role); 4] = [
    ("board", Role::Viewer),
    ("hmi", Role::Operator),
    ("qe", Role::Engineer),
    ("boss", Role::Admin),
];

async fn as_holder(server: &TestServer, name: &str) -> RovisClient {
    server
        .client_with(ClientOptions {
            token: Some(format!("{name}-secret")),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await
}

/// curl's status code and body (as text, lossily) for `method path` as `name`, with `body`
/// when given. Run without blocking: the server answers on this test's runtime.
async fn curl(
    server: &TestServer,
    name: &str,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> (u16, String) {
    let mut command = tokio::process::Command::new("curl");
    command.args(["-sS", "-X", method, "-w", "\n%{http_code}"]);
    command.args(["-H", &format!("Authorization: Bearer {name}-secret")]);
    if let Some(body) = body {
        command.args([
            "-H",
            "Content-Type: application/toml",
            "--data-binary",
            body,
        ]);
    }
    let output = command
        .arg(server.http(path))
        .output()
        .await
        .expect("curl runs");
    assert!(output.status.success(), "curl failed: {output:?}");
    let text = String::from_utf8_lossy(&output.stdout).into_owned();
    let (body, code) = text.rsplit_once('\n').unwrap();
    (code.parse().unwrap(), body.to_owned())
}

#[tokio::test]
async fn each_role_may_call_what_the_table_gives_it_and_a_refusal_changes_nothing() {
    let folder = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.auth.tokens = named_tokens(folder.path(), &HOLDERS);
    let server = TestServer::start(config).await;
    let (board, hmi, qe, boss) = (
        as_holder(&server, "board").await,
        as_holder(&server, "hmi").await,
        as_holder(&server, "qe").await,
        as_holder(&server, "boss").await,
    );
    let put = |description: &str| pb::PutTaskRequest {
        document: blob_task("line", description),
        format: pb::TaskFormat::Toml as i32,
    };

    // An engineer stores a task; an operator may not, and nothing is stored.
    qe.put_task(put("first")).await.unwrap();
    let (code, _, message) = refusal(hmi.put_task(put("second")).await.unwrap_err());
    assert_eq!(code, tonic::Code::PermissionDenied, "{message}");
    assert!(
        message.contains("PutTask needs the engineer role")
            && message.contains("token:hmi has operator"),
        "{message}"
    );
    let versions = |tasks: pb::ListTasksResponse| {
        tasks
            .tasks
            .iter()
            .map(|task| (task.name.clone(), task.latest_version))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        versions(board.list_tasks().await.unwrap()),
        [("line".into(), 1)]
    );

    // A viewer reads but does not inspect; an operator inspects.
    let inspect = pb::InspectRequest {
        task: "line".into(),
        source: Some(noise_upload(1)),
        ..Default::default()
    };
    let (code, _, _) = refusal(board.inspect(inspect.clone()).await.unwrap_err());
    assert_eq!(code, tonic::Code::PermissionDenied);
    assert!(hmi.inspect(inspect).await.unwrap().passed);

    // Deleting a task with its results is the admin's alone.
    for holder in [&hmi, &qe] {
        let (code, _, _) = refusal(holder.delete_task("line").await.unwrap_err());
        assert_eq!(code, tonic::Code::PermissionDenied);
    }
    assert_eq!(versions(board.list_tasks().await.unwrap()).len(), 1);

    // HTTP, by curl: the same table, 403 with the gRPC code's name, nothing stored.
    let (status, body) = curl(
        &server,
        "hmi",
        "PUT",
        "/v1/tasks/line",
        Some(&blob_task("line", "curl")),
    )
    .await;
    assert_eq!(status, 403, "{body}");
    let error: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(error["code"], "PERMISSION_DENIED");
    let (status, body) = curl(
        &server,
        "board",
        "GET",
        "/v1/cameras/bumblebee/frame.jpg",
        None,
    )
    .await;
    assert_eq!(status, 403, "live view is the operator's: {body}");
    let (status, _) = curl(
        &server,
        "hmi",
        "GET",
        "/v1/cameras/bumblebee/frame.jpg",
        None,
    )
    .await;
    assert_eq!(status, 200);
    let (status, body) = curl(
        &server,
        "qe",
        "PUT",
        "/v1/tasks/line",
        Some(&blob_task("line", "curl")),
    )
    .await;
    assert_eq!(status, 200, "{body}");
    assert_eq!(
        versions(board.list_tasks().await.unwrap()),
        [("line".into(), 2)]
    );
    let (status, body) = curl(&server, "nobody", "GET", "/v1/tasks", None).await;
    assert_eq!(status, 401, "an unknown token is no one's: {body}");

    // The OpenAPI description tells an HMI which role each route needs.
    let (_, description) = curl(&server, "board", "GET", "/v1/openapi.json", None).await;
    let description: serde_json::Value = serde_json::from_str(&description).unwrap();
    assert_eq!(
        description["paths"]["/v1/tasks/{name}"]["put"]["x-rovis-role"],
        "engineer"
    );
    assert_eq!(
        description["paths"]["/v1/tasks/{name}"]["delete"]["x-rovis-role"],
        "admin"
    );

    boss.delete_task("line").await.unwrap();
    assert!(board.list_tasks().await.unwrap().tasks.is_empty());
    let (_, metrics) = curl(&server, "board", "GET", "/metrics", None).await;
    assert!(
        metrics.contains("rovis_permission_denied_total{operation=\"DeleteTask\"} 2"),
        "{metrics}"
    );
    server.stop().await;
}
