//! The headlamp workcell as it ships: the synthetic `workcell` camera with its templates and the
//! paper's four tasks ready at start, inspections of its frames judged as the frames' labels
//! say, each task's kept results (history with thumbnails, over restarts), trigger-mode
//! monitoring, JPEG overlays and tasks applied from a folder at start-up.

use std::process::{Command, Stdio};

use futures::StreamExt;
use opencv::prelude::*;
use rovis_e2e::{TestServer, binary, config_with, decode, kept_results, refusal, verdicts_counted};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::{CameraConfig, Config};
use rovis_sim::headlamp::rejected_by;
use serde_json::Value;

const TASKS: [&str; 4] = ["housing", "screw", "lwr_drive", "bulb_holder"];

/// A workcell camera at 2 frames per second (rendering one takes about 0.2 s).
fn workcell_config() -> Config {
    let mut camera = CameraConfig::workcell("workcell");
    camera.frame_rate_hz = Some(2.0);
    config_with(vec![camera])
}

/// Whether `task` must fail on the assembly a workcell frame's source names
/// ("workcell frame 12: assembly 11: LWR drive missing").
fn must_fail(task: &str, source: &str) -> bool {
    let label = source.rsplit(": ").next().unwrap_or_default();
    rejected_by(label) == Some(task)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_workcell_ships_ready_judges_its_frames_by_their_labels_and_keeps_the_results() {
    let data = tempfile::tempdir().unwrap();
    let mut config = workcell_config();
    config.storage.data_dir = data.path().to_owned();
    config.inspection.history_per_task = 5;
    let server = TestServer::start(config.clone()).await;

    // Out of the box: the four templates and the four tasks.
    let templates = server.rovis_json(&["template", "list"]).await;
    let names: Vec<&str> = templates["templates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|template| template["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["bulb", "lwr", "ring", "screw_base"]);
    let tasks = server.rovis_json(&["task", "list"]).await;
    let tasks: Vec<(String, u64)> = tasks["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|task| {
            (
                task["name"].as_str().unwrap().to_owned(),
                task["version"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(tasks.len(), 4, "{tasks:?}");
    assert!(tasks.iter().all(|(_, version)| *version == 1), "{tasks:?}");
    server.wait_ready().await;

    // Each task on the camera's frames, judged as each frame's label says.
    let mut verdicts = Vec::new();
    let mut sources = std::collections::BTreeMap::<&str, Vec<String>>::new();
    for _round in 0..6 {
        for task in TASKS {
            let (status, stdout, _) = server
                .rovis_status(&["--json", "inspect", task, "--camera", "workcell"])
                .await;
            let answer: Value = serde_json::from_str(&stdout).unwrap();
            let source = answer["source"].as_str().unwrap().to_owned();
            assert!(source.starts_with("workcell frame "), "{source}");
            let expected_pass = !must_fail(task, &source);
            assert_eq!(
                answer["passed"], expected_pass,
                "{task} on {source}: {answer}"
            );
            assert_eq!(status, if expected_pass { 0 } else { 2 });
            assert_eq!(answer["origin"], "INSPECTION_ORIGIN_INSPECT");
            assert!(answer["resultId"].as_str().unwrap().parse::<u64>().unwrap() > 0);
            verdicts.push(expected_pass);
            sources.entry(task).or_default().push(source);
        }
    }
    assert!(
        verdicts.contains(&true) && verdicts.contains(&false),
        "{sources:?}"
    );

    // The history: the newest five of six, newest first, with thumbnails.
    let thumbnails = tempfile::tempdir().unwrap();
    let history = server
        .rovis_json(&[
            "task",
            "history",
            "lwr_drive",
            "--thumbnails",
            thumbnails.path().to_str().unwrap(),
        ])
        .await;
    assert_eq!(history["kept"], 5, "{history}");
    let kept: Vec<&Value> = history["results"].as_array().unwrap().iter().collect();
    let kept_sources: Vec<&str> = kept
        .iter()
        .map(|record| record["result"]["source"].as_str().unwrap())
        .collect();
    let mut newest_first: Vec<&str> = sources["lwr_drive"].iter().map(String::as_str).collect();
    newest_first.reverse();
    assert_eq!(kept_sources, newest_first[..5], "{history}");
    let ids: Vec<u64> = kept
        .iter()
        .map(|record| record["id"].as_str().unwrap().parse().unwrap())
        .collect();
    assert!(ids.windows(2).all(|pair| pair[0] > pair[1]), "{ids:?}");
    for id in &ids {
        let picture = decode(&std::fs::read(thumbnails.path().join(format!("{id}.jpg"))).unwrap());
        assert_eq!(picture.cols(), 480);
        assert!((342..=343).contains(&picture.rows()), "{}", picture.rows());
    }
    let human = server
        .rovis(&["task", "history", "lwr_drive", "--failed"])
        .await;
    assert!(human.contains("5 results kept"), "{human}");

    // The same over HTTP, and refusals.
    let page = server.get_json("/v1/tasks/lwr_drive/results?limit=2").await;
    assert_eq!(page["results"].as_array().unwrap().len(), 2, "{page}");
    let next = server
        .get_json(&format!(
            "/v1/tasks/lwr_drive/results?limit=2&before_id={}",
            ids[1]
        ))
        .await;
    assert_eq!(next["results"][0]["id"], ids[2].to_string(), "{next}");
    let thumbnail = reqwest::get(server.http(&format!("/v1/results/{}/thumbnail.jpg", ids[0])))
        .await
        .unwrap();
    assert_eq!(thumbnail.headers()["content-type"], "image/jpeg");
    assert_eq!(decode(&thumbnail.bytes().await.unwrap()).cols(), 480);
    for (path, status, named) in [
        ("/v1/results/987654", 404, "987654"),
        ("/v1/results/first", 400, "id"),
        ("/v1/tasks/headlight/results", 404, "headlight"),
        ("/v1/tasks/lwr_drive/results?limit=lots", 400, "limit"),
        ("/v1/tasks/lwr_drive/results?limit=5000", 400, "limit"),
        ("/v1/tasks/lwr_drive/results?newest=1", 400, "newest"),
    ] {
        let response = reqwest::get(server.http(path)).await.unwrap();
        assert_eq!(response.status(), status, "{path}");
        let body = response.text().await.unwrap();
        assert!(body.contains(named), "{path}: {body}");
    }
    let client = server.client().await;
    let (code, _, _) = refusal(client.get_inspection_result(987_654).await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound);

    // A restart keeps the tasks at their versions and the history; a deleted task goes with
    // its results.
    server.stop().await;
    let server = TestServer::start(config).await;
    let tasks = server.rovis_json(&["task", "list"]).await;
    assert!(
        tasks["tasks"]
            .as_array()
            .unwrap()
            .iter()
            .all(|task| task["version"] == 1),
        "{tasks}"
    );
    let history = server.rovis_json(&["task", "history", "lwr_drive"]).await;
    assert_eq!(history["kept"], 5, "{history}");
    assert_eq!(history["results"][0]["id"], ids[0].to_string());
    server.rovis(&["task", "delete", "lwr_drive"]).await;
    let client = server.client().await;
    let (code, _, _) = refusal(client.get_inspection_result(ids[0]).await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn monitors_on_trigger_inspect_once_per_trigger_and_say_when_they_fall_behind() {
    let server = TestServer::start(workcell_config()).await;
    server.wait_ready().await;
    let client = server.client().await;

    // A monitor in trigger mode through the CLI: three parts, each with its serial.
    let monitor = Command::new(binary("rovis"))
        .arg("--server")
        .arg(&server.grpc_url)
        .args([
            "--json",
            "monitor",
            "screw",
            "--camera",
            "workcell",
            "--on-trigger",
            "--count",
            "3",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let trigger = |label: &str| pb::TriggerRequest {
        camera_id: "workcell".into(),
        label: label.into(),
    };
    // Until the monitor has subscribed, nobody takes a trigger.
    let first = std::sync::Mutex::new(None);
    rovis_e2e::wait_until("the monitor to take a trigger", || async {
        let answer = client.trigger(trigger("serial-1")).await.unwrap();
        assert!(answer.monitors <= 1, "{answer:?}");
        if answer.monitors == 1 {
            *first.lock().unwrap() = Some(answer.trigger_id);
        }
        answer.monitors == 1
    })
    .await;
    let first = first.lock().unwrap().expect("the monitor took a trigger");
    for serial in ["serial-2", "serial-3"] {
        let answer = client.trigger(trigger(serial)).await.unwrap();
        assert_eq!(answer.monitors, 1);
    }
    let output = tokio::task::spawn_blocking(move || monitor.wait_with_output())
        .await
        .unwrap()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let results: Vec<Value> = String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    let labels: Vec<&str> = results
        .iter()
        .map(|result| result["triggerLabel"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["serial-1", "serial-2", "serial-3"]);
    let trigger_ids: Vec<u64> = results
        .iter()
        .map(|result| result["triggerId"].as_str().unwrap().parse().unwrap())
        .collect();
    assert_eq!(trigger_ids, [first, first + 1, first + 2]);
    let frames: Vec<u64> = results
        .iter()
        .map(|result| result["frameSequence"].as_str().unwrap().parse().unwrap())
        .collect();
    assert!(
        frames.windows(2).all(|pair| pair[0] < pair[1]),
        "{frames:?}"
    );
    for result in &results {
        assert_eq!(result["origin"], "INSPECTION_ORIGIN_TRIGGER");
        let source = result["source"].as_str().unwrap();
        assert_eq!(result["passed"], !must_fail("screw", source), "{result}");
    }
    let text = server
        .rovis(&["trigger", "workcell", "--label", "nobody"])
        .await;
    assert!(text.contains("0 monitor(s)"), "{text}");

    // Far more triggers than a monitor can keep up with: it ends the stream and says so,
    // rather than silently leaving parts uninspected.
    let mut stream = client
        .monitor_inspections(housing_on_trigger(0.0))
        .await
        .unwrap();
    for index in 0..200 {
        client
            .trigger(trigger(&format!("flood-{index}")))
            .await
            .unwrap();
    }
    let mut ended = None;
    while let Some(item) = stream.next().await {
        if let Err(status) = item {
            ended = Some(status);
            break;
        }
    }
    let status = ended.expect("the stream ends with an error");
    assert_eq!(status.code(), tonic::Code::ResourceExhausted);
    assert!(status.message().contains("triggers behind"), "{status:?}");

    // Refusals: a rate with on_trigger, an unknown camera, a label too long; HTTP with and
    // without a body.
    let (code, field, _) = refusal(
        client
            .monitor_inspections(housing_on_trigger(1.0))
            .await
            .unwrap_err(),
    );
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("max_rate_hz"))
    );
    let (code, _, message) = refusal(
        client
            .trigger(pb::TriggerRequest {
                camera_id: "line9".into(),
                label: String::new(),
            })
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::NotFound);
    assert!(message.contains("workcell"), "{message}");
    let (code, field, _) = refusal(client.trigger(trigger(&"x".repeat(200))).await.unwrap_err());
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("label"))
    );
    let http = reqwest::Client::new();
    let bare = http
        .post(server.http("/v1/cameras/workcell/trigger"))
        .send()
        .await
        .unwrap();
    assert_eq!(bare.status(), 200);
    let bare: Value = bare.json().await.unwrap();
    assert_eq!(bare["monitors"], 0, "{bare}");
    let wrong = http
        .post(server.http("/v1/cameras/workcell/trigger"))
        .header("content-type", "application/json")
        .body(r#"{"label": 5}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(wrong.status(), 400);
    assert!(wrong.text().await.unwrap().contains("label"));
    // A body that does not say it is JSON is what a cross-site form sends: refused.
    let form = http
        .post(server.http("/v1/cameras/workcell/trigger"))
        .body(r#"{"label": "A-17"}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(form.status(), 400);
    assert!(form.text().await.unwrap().contains("content-type"));

    // The overlay as JPEG: the size a README or an HMI can take.
    let folder = tempfile::tempdir().unwrap();
    let jpeg = folder.path().join("housing.jpg");
    let (status, _, _) = server
        .rovis_status(&[
            "inspect",
            "housing",
            "--camera",
            "workcell",
            "--overlay",
            jpeg.to_str().unwrap(),
        ])
        .await;
    assert!(status == 0 || status == 2);
    let bytes = std::fs::read(&jpeg).unwrap();
    assert_eq!(bytes[..2], [0xff, 0xd8]);
    assert!(bytes.len() < 1_500_000, "{} bytes", bytes.len());
    assert_eq!(decode(&bytes).cols(), 2304);

    // The same monitoring as Server-Sent Events, for web pages.
    let events =
        reqwest::get(server.http("/v1/tasks/lwr_drive/monitor?camera=workcell&max_results=2"))
            .await
            .unwrap();
    assert_eq!(events.status(), 200);
    assert!(
        events.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/event-stream")
    );
    let text = events.text().await.unwrap();
    let results: Vec<Value> = text
        .lines()
        .filter_map(|line| line.strip_prefix("data: "))
        .map(|data| serde_json::from_str(data).unwrap())
        .collect();
    assert_eq!(text.matches("event: result").count(), 2, "{text}");
    for result in &results {
        assert_eq!(result["task"], "lwr_drive");
        assert_eq!(result["origin"], "INSPECTION_ORIGIN_MONITOR");
        let source = result["source"].as_str().unwrap();
        assert_eq!(
            result["passed"],
            !must_fail("lwr_drive", source),
            "{result}"
        );
    }
    for (path, status, named) in [
        (
            "/v1/tasks/headlight/monitor?camera=workcell",
            404,
            "headlight",
        ),
        ("/v1/tasks/lwr_drive/monitor", 400, "camera"),
        (
            "/v1/tasks/lwr_drive/monitor?camera=workcell&eye=middle",
            400,
            "eye",
        ),
    ] {
        let response = reqwest::get(server.http(path)).await.unwrap();
        assert_eq!(response.status(), status, "{path}");
        assert!(response.text().await.unwrap().contains(named), "{path}");
    }
    server.stop().await;
}

/// Monitoring the workcell's housings on triggers (a rate besides is refused).
fn housing_on_trigger(max_rate_hz: f64) -> pb::MonitorInspectionsRequest {
    pb::MonitorInspectionsRequest {
        task: "housing".into(),
        camera: Some(pb::CameraRef {
            camera_id: "workcell".into(),
            eye: 0,
        }),
        on_trigger: true,
        max_rate_hz,
        ..Default::default()
    }
}

#[test]
fn tasks_in_the_tasks_folder_are_applied_at_start_and_a_bad_one_stops_rovisd() {
    let folder = tempfile::tempdir().unwrap();
    let tasks = folder.path().join("tasks");
    std::fs::create_dir(&tasks).unwrap();
    let data = folder.path().join("data");
    let screw = rovis_service::inspection::BUILT_IN_TASKS[1].1;
    // A stricter screw task of this cell (it needs the workcell's templates).
    std::fs::write(
        tasks.join("screw_strict.toml"),
        screw
            .replace("name = \"screw\"", "name = \"screw_strict\"")
            .replace("max = 320", "max = 305"),
    )
    .unwrap();
    std::fs::write(tasks.join("notes.txt"), "not a task").unwrap();
    // A changed built-in task: the folder wins, so its new version is the active one.
    std::fs::write(tasks.join("screw.toml"), screw_with_max(310)).unwrap();
    let config = folder.path().join("rovis.toml");
    std::fs::write(
        &config,
        format!(
            "[server]\ngrpc_addr = \"127.0.0.1:0\"\nhttp_addr = \"127.0.0.1:0\"\n\
             [storage]\ndata_dir = \"{}\"\n[inspection]\ntasks_dir = \"{}\"\n\
             [[cameras]]\nid = \"workcell\"\n[cameras.workcell]\n",
            data.display(),
            tasks.display()
        ),
    )
    .unwrap();
    let (mut child, grpc, _) =
        rovis_e2e::spawn_rovisd(&["--config".as_ref(), config.as_os_str()], Stdio::null());
    let list = Command::new(binary("rovis"))
        .args(["--server", &grpc, "--json", "task", "show", "screw_strict"])
        .output()
        .unwrap();
    let shown: Value = serde_json::from_slice(&list.stdout).unwrap();
    assert_eq!(shown["task"]["version"], 1, "{shown}");
    assert!(shown["document"].as_str().unwrap().contains("max = 305"));
    let screw = Command::new(binary("rovis"))
        .args(["--server", &grpc, "--json", "task", "show", "screw"])
        .output()
        .unwrap();
    let shown: Value = serde_json::from_slice(&screw.stdout).unwrap();
    assert_eq!(
        (&shown["task"]["version"], &shown["task"]["activeVersion"]),
        (&Value::from(2), &Value::from(2)),
        "{shown}"
    );
    assert!(shown["document"].as_str().unwrap().contains("max = 310"));
    let _ = child.kill();
    let _ = child.wait();

    // A broken file: rovisd does not start, and says which file and field.
    std::fs::write(
        tasks.join("z_broken.toml"),
        "name = \"broken\"\n[[steps]]\nname = \"a\"\nkind = \"locate\"\ntemplate = \"nowhere\"\n",
    )
    .unwrap();
    let failed = Command::new(binary("rovisd"))
        .arg("--config")
        .arg(&config)
        .output()
        .unwrap();
    assert!(!failed.status.success());
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(
        stderr.contains("z_broken.toml") && stderr.contains("steps[0].template"),
        "{stderr}"
    );
}

/// The screw task with another height limit, as a quality engineer changes a tolerance.
fn screw_with_max(max: u32) -> String {
    rovis_service::inspection::BUILT_IN_TASKS[1]
        .1
        .replace("max = 320", &format!("max = {max}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_new_version_is_a_draft_until_activated_and_a_running_monitor_follows_the_activation() {
    let server = TestServer::start(workcell_config()).await;
    server.wait_ready().await;
    let client = server.client().await;
    let folder = tempfile::tempdir().unwrap();
    let file = folder.path().join("screw.toml");
    std::fs::write(&file, screw_with_max(330)).unwrap();

    // Stored, not live: the CLI says so, and the line still runs version 1.
    let applied = server
        .rovis(&["task", "apply", file.to_str().unwrap()])
        .await;
    assert!(
        applied.contains("version 2") && applied.contains("draft"),
        "{applied}"
    );
    let listed = client.list_tasks().await.unwrap();
    let screw = listed
        .tasks
        .iter()
        .find(|task| task.name == "screw")
        .unwrap();
    assert_eq!(
        (screw.version, screw.active_version, screw.latest_version),
        (1, 1, 2)
    );
    let inspect = pb::InspectRequest {
        task: "screw".into(),
        source: Some(rovis_e2e::camera_source("workcell")),
        ..Default::default()
    };
    assert_eq!(client.inspect(inspect.clone()).await.unwrap().version, 1);
    let mut monitor = client
        .monitor_inspections(pb::MonitorInspectionsRequest {
            task: "screw".into(),
            camera: Some(pb::CameraRef {
                camera_id: "workcell".into(),
                eye: 0,
            }),
            ..Default::default()
        })
        .await
        .unwrap();
    let first = monitor.next().await.unwrap().unwrap();
    assert_eq!(first.version, 1);

    // Refusals change nothing: no version 0, a version the task does not have, no such task.
    let refused = |version: u32, task: &str| {
        let client = client.clone();
        let task = task.to_owned();
        async move {
            let request = pb::ActivateTaskRequest {
                name: task,
                version,
                ..Default::default()
            };
            refusal(client.activate_task(request).await.unwrap_err())
        }
    };
    let (code, field, _) = refused(0, "screw").await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("version"))
    );
    let (code, _, message) = refused(9, "screw").await;
    assert_eq!(code, tonic::Code::NotFound, "{message}");
    assert!(message.contains("no version 9"), "{message}");
    assert_eq!(refused(1, "headlight").await.0, tonic::Code::NotFound);
    let http = reqwest::Client::new();
    let missing = http
        .post(server.http("/v1/tasks/screw/activate"))
        .json(&serde_json::json!({"version": 7}))
        .send()
        .await
        .unwrap();
    assert_eq!(missing.status(), 404);
    assert_eq!(
        client
            .get_task("screw", 0)
            .await
            .unwrap()
            .task
            .unwrap()
            .version,
        1
    );

    // Activated over HTTP: inspections of version 0 and the running monitor run version 2.
    let activated = server
        .post_json(
            "/v1/tasks/screw/activate",
            &serde_json::json!({"version": 2}),
        )
        .await;
    assert_eq!(activated["task"]["version"], 2, "{activated}");
    assert_eq!(activated["previousVersion"], 1, "{activated}");
    assert_eq!(client.inspect(inspect.clone()).await.unwrap().version, 2);
    // A frame inspected while the activation came in may still be version 1; the next is not.
    let mut versions = Vec::new();
    while versions.last() != Some(&2) {
        let next = monitor.next().await.unwrap().unwrap();
        versions.push(next.version);
        assert!(versions.len() <= 3, "the monitor still runs {versions:?}");
    }
    assert_eq!(monitor.next().await.unwrap().unwrap().version, 2);
    drop(monitor);

    // Back to version 1 from the CLI: it says what was active before.
    let back = server.rovis(&["task", "activate", "screw", "1"]).await;
    assert!(
        back.contains("version 1 is active (was version 2)"),
        "{back}"
    );
    let again = server.rovis(&["task", "activate", "screw", "1"]).await;
    assert!(again.contains("already active"), "{again}");
    let shown = server.rovis(&["task", "show", "screw"]).await;
    assert!(
        shown.contains("version 1 (versions [1, 2], active 1)") && shown.contains("max = 320"),
        "{shown}"
    );

    // A template only a kept draft uses cannot go either: activating that draft again must
    // run it as it was written.
    server
        .rovis(&[
            "template",
            "create",
            "screw_base_recut",
            "--camera",
            "workcell",
            "--roi",
            "2894,1074,220,140",
        ])
        .await;
    std::fs::write(
        &file,
        screw_with_max(331).replace(
            "template = \"screw_base\"",
            "template = \"screw_base_recut\"",
        ),
    )
    .unwrap();
    server
        .rovis(&["task", "apply", "--activate", file.to_str().unwrap()])
        .await;
    std::fs::write(&file, screw_with_max(332)).unwrap();
    server
        .rovis(&["task", "apply", "--activate", file.to_str().unwrap()])
        .await;
    let (code, _, message) = refusal(
        client
            .delete_template("screw_base_recut")
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    assert!(message.contains("kept versions 3"), "{message}");
}

/// The issue's case: the LWR drive task with its position check opened wide enough to pass
/// anything.
fn lwr_wide_open() -> Vec<pb::ParameterOverride> {
    [
        ("min_score", "0"),
        ("tolerance_px", "10000"),
        ("tolerance_deg", "180"),
    ]
    .into_iter()
    .map(|(parameter, value)| pb::ParameterOverride {
        step: "lwr_position".into(),
        parameter: parameter.into(),
        value: value.into(),
    })
    .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn overrides_uploads_and_drafts_are_trials_answered_but_never_kept_or_counted() {
    let server = TestServer::start(workcell_config()).await;
    server.wait_ready().await;
    let client = server.client().await;
    let on_camera = pb::InspectRequest {
        task: "lwr_drive".into(),
        source: Some(rovis_e2e::camera_source("workcell")),
        ..Default::default()
    };
    // A camera frame run as stored is the line's verdict: kept and counted.
    let production = client.inspect(on_camera.clone()).await.unwrap();
    assert!(!production.trial, "{production:?}");
    assert!(production.result_id > 0);
    let kept_before = kept_results(&client, "lwr_drive").await;
    let metrics_before = server.get_text("/metrics").await;

    // Overrides: answered, marked, not kept.
    let overridden = client
        .inspect(pb::InspectRequest {
            overrides: lwr_wide_open(),
            ..on_camera.clone()
        })
        .await
        .unwrap();
    assert!(overridden.trial, "{overridden:?}");
    assert!(
        overridden.trial_reason.contains("lwr_position.min_score"),
        "{}",
        overridden.trial_reason
    );
    assert_eq!((overridden.result_id, overridden.not_kept), (0, false));

    // An uploaded frame: a trial unless its caller asks for a production verdict.
    let folder = tempfile::tempdir().unwrap();
    let frame = folder.path().join("frame.png");
    let png = reqwest::get(server.http("/v1/cameras/workcell/frame.png"))
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    std::fs::write(&frame, &png).unwrap();
    let image = frame.to_str().unwrap();
    let (_, stdout, _) = server
        .rovis_status(&["inspect", "lwr_drive", "--image", image])
        .await;
    assert!(stdout.contains("trial: an uploaded image"), "{stdout}");
    // (exit status 2 when the frame's assembly is a defective one: the verdict is all the same)
    let (_, stdout, stderr) = server
        .rovis_status(&[
            "--json",
            "inspect",
            "lwr_drive",
            "--image",
            image,
            "--production",
        ])
        .await;
    let kept_upload: Value = serde_json::from_str(&stdout).unwrap_or_else(|_| panic!("{stderr}"));
    assert!(
        // 64-bit integers are strings in proto3 JSON.
        kept_upload["resultId"]
            .as_str()
            .unwrap()
            .parse::<u64>()
            .unwrap()
            > 0,
        "{kept_upload}"
    );
    assert_eq!(kept_upload["trial"], false, "{kept_upload}");

    // A draft version asked for by number.
    let lwr = client.get_task("lwr_drive", 0).await.unwrap().document;
    let tolerance = lwr
        .lines()
        .find(|line| line.starts_with("tolerance_px"))
        .expect("the position step's tolerance")
        .to_owned();
    let stored = client
        .put_task(pb::PutTaskRequest {
            document: lwr.replacen(&tolerance, "tolerance_px = 9.0", 1),
            format: pb::TaskFormat::Toml as i32,
        })
        .await
        .unwrap()
        .task
        .unwrap();
    assert_eq!((stored.version, stored.active_version), (2, 1));
    let of_draft = client
        .inspect(pb::InspectRequest {
            version: 2,
            ..on_camera.clone()
        })
        .await
        .unwrap();
    assert!(
        of_draft.trial && of_draft.trial_reason.contains("not the active version 1"),
        "{of_draft:?}"
    );

    // A production verdict cannot be asked for what is only ever a trial.
    for request in [
        pb::InspectRequest {
            production: true,
            overrides: lwr_wide_open(),
            ..on_camera.clone()
        },
        pb::InspectRequest {
            production: true,
            version: 2,
            ..on_camera.clone()
        },
    ] {
        let (code, field, _) = refusal(client.inspect(request).await.unwrap_err());
        assert_eq!(
            (code, field.as_deref()),
            (tonic::Code::InvalidArgument, Some("production"))
        );
    }

    // Of all that, the history and the verdict metrics hold the one production upload.
    assert_eq!(kept_results(&client, "lwr_drive").await, kept_before + 1);
    let metrics_after = server.get_text("/metrics").await;
    assert_eq!(
        verdicts_counted(&metrics_after, "lwr_drive"),
        verdicts_counted(&metrics_before, "lwr_drive") + 1.0
    );
    let trials = |exposition: &str| {
        rovis_e2e::metric(exposition, "rovis_trial_inspections_total").unwrap_or_default()
    };
    assert_eq!(trials(&metrics_after), trials(&metrics_before) + 3.0);
}
