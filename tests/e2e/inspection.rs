//! Assembly inspection through the CLI on synthetic headlamp assemblies: templates cut from the
//! nominal image (template selection), the paper's four tasks applied from deploy/tasks, and
//! offline testing of good and defective assemblies (uploaded images), with overrides, the
//! overlay, versions and refusals.

use std::path::{Path, PathBuf};

use opencv::core::Vector;
use opencv::imgcodecs;
use rovis_e2e::{TestServer, config_with, refusal, synthetic_camera};
use rovis_proto::rovis::v1 as pb;
use rovis_sim::headlamp::{HeadlampAssembly, Placement, TEMPLATES, Variation, headlamp};
use serde_json::Value;

const TASKS: [&str; 4] = ["housing", "screw", "lwr_drive", "bulb_holder"];

/// The task that must fail, and a word of its reason.
type Defect = (&'static str, &'static str);

fn deploy_tasks() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/tasks")
}

fn write_scene(assembly: &HeadlampAssembly, variation: &Variation, seed: u64, path: &Path) {
    let scene = headlamp(assembly, variation, seed).unwrap();
    let parameters = if path.extension().is_some_and(|extension| extension == "jpg") {
        Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, 95])
    } else {
        Vector::from_slice(&[imgcodecs::IMWRITE_PNG_COMPRESSION, 1])
    };
    assert!(imgcodecs::imwrite(&*path.to_string_lossy(), &scene.image, &parameters).unwrap());
}

/// Templates from the nominal image and the four tasks, through the CLI.
async fn set_up(server: &TestServer, folder: &Path) {
    let nominal = folder.join("nominal.png");
    write_scene(&HeadlampAssembly::GOOD, &Variation::NONE, 1, &nominal);
    // The templates of deploy/tasks, where they are cut from the nominal image.
    for spec in TEMPLATES {
        let rect = spec.rect;
        let roi = format!("{},{},{},{}", rect.x, rect.y, rect.width, rect.height);
        server
            .rovis(&[
                "template",
                "create",
                spec.name,
                "--image",
                nominal.to_str().unwrap(),
                "--roi",
                &roi,
            ])
            .await;
    }
    for task in TASKS {
        let file = deploy_tasks().join(format!("{task}.toml"));
        let applied = server
            .rovis(&["task", "apply", file.to_str().unwrap()])
            .await;
        assert!(applied.contains("version 1"), "{applied}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offline_testing_passes_a_good_assembly_and_fails_a_defect_by_its_task_and_exit_code() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let folder = tempfile::tempdir().unwrap();
    set_up(&server, folder.path()).await;

    // Offline testing through the CLI on uploaded files: a good assembly passes every task
    // (exit 0) and a defective one fails its task (exit 2) with the reason. Which defect each
    // task rejects, under play and light, is the vision scene tests' to judge
    // (vision/tests/scenes/headlamp.rs); the camera's whole cycle there too.
    let good = HeadlampAssembly::GOOD;
    let cases: Vec<(&str, HeadlampAssembly, Option<Defect>)> = vec![
        ("good", good, None),
        (
            "screw",
            HeadlampAssembly {
                screw_height_px: 380.0,
                ..good
            },
            Some(("screw", "outside 270..320")),
        ),
        (
            "lwr-rotated",
            HeadlampAssembly {
                lwr: Placement::Rotated(7.0),
                ..good
            },
            Some(("lwr_drive", "rotated")),
        ),
    ];
    for (seed, (label, assembly, defect)) in cases.iter().enumerate() {
        let image = folder.path().join(format!("{label}.jpg"));
        write_scene(assembly, &Variation::WORKCELL, 300 + seed as u64, &image);
        for task in TASKS {
            let (status, stdout, stderr) = server
                .rovis_status(&[
                    "--json",
                    "inspect",
                    task,
                    "--image",
                    image.to_str().unwrap(),
                ])
                .await;
            let answer: Value = serde_json::from_str(&stdout)
                .unwrap_or_else(|_| panic!("{label}/{task}: status {status}, {stdout} {stderr}"));
            let expect_fail = defect.is_some_and(|(name, _)| name == task);
            assert_eq!(answer["passed"], !expect_fail, "{label}/{task}: {answer}");
            assert_eq!(status, if expect_fail { 2 } else { 0 }, "{label}/{task}");
            assert_eq!(answer["trial"], true, "{label}/{task}: {answer}");
            let steps = answer["steps"].as_array().unwrap();
            assert!(steps.iter().all(|step| step["millis"].as_f64().is_some()));
            if let Some((_, reason)) = defect.filter(|_| expect_fail) {
                let failed = steps.iter().find(|step| step["passed"] == false).unwrap();
                assert!(
                    failed["reason"].as_str().unwrap().contains(reason),
                    "{label}/{task}: {failed}"
                );
            }
        }
    }

    // Offline testing is trials: answered, never the line's verdict, so counted apart from
    // the per-task verdict series.
    let metrics = server.get_text("/metrics").await;
    assert_eq!(
        rovis_e2e::metric(&metrics, "rovis_trial_inspections_total"),
        Some(12.0),
        "{metrics}"
    );
    assert!(
        !metrics.contains("rovis_inspections_total{"),
        "a trial was counted as a verdict: {metrics}"
    );

    // Offline testing with a parameter changed: the tall screw passes a wider range, and the
    // overlay shows the verdicts.
    let tall = folder.path().join("screw.jpg");
    let overlay = folder.path().join("verdict.png");
    let (status, stdout, _) = server
        .rovis_status(&[
            "inspect",
            "screw",
            "--image",
            tall.to_str().unwrap(),
            "--set",
            "height.max=400",
            "--overlay",
            overlay.to_str().unwrap(),
        ])
        .await;
    assert_eq!(status, 0, "{stdout}");
    assert!(stdout.starts_with("PASS"), "{stdout}");
    let picture = rovis_e2e::decode(&std::fs::read(&overlay).unwrap());
    assert_eq!(opencv::prelude::MatTraitConst::cols(&picture), 2304);

    // A pass rule: only the base decides, the height is measured and shown but not counted.
    let screw = std::fs::read_to_string(deploy_tasks().join("screw.toml")).unwrap();
    let measured = folder.path().join("screw_measured.toml");
    std::fs::write(
        &measured,
        screw
            .replace("name = \"screw\"", "name = \"screw_measured\"")
            .replace(
                "\n[[steps]]\nname = \"base\"",
                "\n[pass]\nsteps = [\"base\"]\n\n[[steps]]\nname = \"base\"",
            ),
    )
    .unwrap();
    server
        .rovis(&["task", "apply", measured.to_str().unwrap()])
        .await;
    let (status, stdout, _) = server
        .rovis_status(&[
            "--json",
            "inspect",
            "screw_measured",
            "--image",
            tall.to_str().unwrap(),
        ])
        .await;
    let answer: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(
        (status, answer["passed"].as_bool()),
        (0, Some(true)),
        "{answer}"
    );
    assert_eq!(answer["steps"][0]["decides"], true, "{answer}");
    assert_eq!(answer["steps"][1]["passed"], false, "{answer}");
    assert_eq!(answer["steps"][1]["decides"], false, "{answer}");
    let human = server
        .rovis(&[
            "inspect",
            "screw_measured",
            "--image",
            tall.to_str().unwrap(),
        ])
        .await;
    assert!(human.contains("(not counted)"), "{human}");

    // An image of another size than the templates' is refused, not judged.
    let small = folder.path().join("small.png");
    let nominal = headlamp(&HeadlampAssembly::GOOD, &Variation::NONE, 1)
        .unwrap()
        .image;
    let mut quarter = opencv::core::Mat::default();
    opencv::imgproc::resize(
        &nominal,
        &mut quarter,
        opencv::core::Size::new(1152, 822),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )
    .unwrap();
    assert!(imgcodecs::imwrite(&*small.to_string_lossy(), &quarter, &Vector::new()).unwrap());
    let (status, _, stderr) = server
        .rovis_status(&["inspect", "housing", "--image", small.to_str().unwrap()])
        .await;
    assert_eq!(status, 1, "{stderr}");
    assert!(
        stderr.contains("1152x822") && stderr.contains("4608x3288"),
        "{stderr}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn task_documents_are_versioned_validated_and_guard_their_templates() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let folder = tempfile::tempdir().unwrap();
    set_up(&server, folder.path()).await;
    let client = server.client().await;

    // A changed document is version 2; the same document again changes nothing.
    let screw = std::fs::read_to_string(deploy_tasks().join("screw.toml")).unwrap();
    let changed = screw.replace("max = 320", "max = 330");
    let put = |document: String| pb::PutTaskRequest {
        document,
        format: pb::TaskFormat::Toml as i32,
    };
    let second = client.put_task(put(changed.clone())).await.unwrap();
    assert_eq!((second.task.unwrap().version, second.changed), (2, true));
    let again = client.put_task(put(changed)).await.unwrap();
    assert_eq!((again.task.unwrap().version, again.changed), (2, false));
    let shown = client.get_task("screw", 1).await.unwrap();
    assert!(shown.document.contains("max = 320"));
    assert_eq!(shown.versions, [1, 2]);

    // Every problem of a bad document at once, by path; nothing stored.
    let broken = screw
        .replace("template = \"screw_base\"", "template = \"screw_bolt\"")
        .replace("min = 270", "min = 999")
        .replace("fixture = \"base\"", "fixture = \"nowhere\"");
    let error = client.put_task(put(broken.clone())).await.unwrap_err();
    let rovis_client::ClientError::Status {
        code, violations, ..
    } = error
    else {
        panic!("expected a status");
    };
    assert_eq!(code, tonic::Code::InvalidArgument);
    let paths: Vec<&str> = violations
        .iter()
        .map(|violation| violation.field.as_str())
        .collect();
    assert_eq!(
        paths,
        ["steps[1].max", "steps[0].template", "steps[1].fixture"],
        "{violations:?}"
    );
    let file = folder.path().join("broken.toml");
    std::fs::write(&file, broken).unwrap();
    let (status, _, stderr) = server
        .rovis_status(&["task", "apply", file.to_str().unwrap()])
        .await;
    assert_eq!(status, 1);
    assert!(stderr.contains("steps[0].template"), "{stderr}");
    assert_eq!(
        client.get_task("screw", 0).await.unwrap().versions,
        [1, 2],
        "nothing stored"
    );

    // A template a task uses cannot go; unknown names are NOT_FOUND; bad names refused.
    let (code, _, message) = refusal(client.delete_template("ring").await.unwrap_err());
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    assert!(message.contains("used by task"), "{message}");
    let inspect = |task: &str| pb::InspectRequest {
        task: task.into(),
        source: Some(rovis_e2e::camera_source("bumblebee")),
        ..Default::default()
    };
    let (code, _, _) = refusal(client.inspect(inspect("headlight")).await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound);
    let bad_override = pb::InspectRequest {
        overrides: vec![pb::ParameterOverride {
            step: "nope".into(),
            parameter: "max".into(),
            value: "1".into(),
        }],
        ..inspect("screw")
    };
    let (code, field, _) = refusal(client.inspect(bad_override).await.unwrap_err());
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("overrides[0]"))
    );
    // The camera's 1024x768 frames are not what the screw task was made for.
    let (code, field, message) = refusal(client.inspect(inspect("screw")).await.unwrap_err());
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("source"))
    );
    assert!(message.contains("4608x3288"), "{message}");
    // A region the reference image does not hold is refused when the task is stored.
    let (code, field, _) = refusal(
        client
            .put_task(put(
                screw.replace("[2934, 564, 140, 520]", "[4500, 564, 140, 520]")
            ))
            .await
            .unwrap_err(),
    );
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("steps[1].region"))
    );
    let outside = pb::CreateTemplateRequest {
        name: "outside".into(),
        source: Some(rovis_e2e::camera_source("bumblebee")),
        rect: Some(pb::Rect {
            x: 1000,
            y: 700,
            width: 100,
            height: 100,
        }),
        ..Default::default()
    };
    let (code, field, _) = refusal(client.create_template(outside).await.unwrap_err());
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("rect"))
    );
    let taken = pb::CreateTemplateRequest {
        name: "ring".into(),
        source: Some(rovis_e2e::camera_source("bumblebee")),
        rect: Some(pb::Rect {
            x: 0,
            y: 0,
            width: 100,
            height: 100,
        }),
        ..Default::default()
    };
    let (code, _, _) = refusal(client.create_template(taken).await.unwrap_err());
    assert_eq!(code, tonic::Code::AlreadyExists);

    // HTTP: tasks as JSON documents, listed; the task's name must match the path.
    let http = reqwest::Client::new();
    let json = serde_json::json!({
        "name": "bulb_count",
        "steps": [{"kind": "blob_count", "name": "blobs", "region": [2994, 1804, 520, 520],
                   "min_area_px": 500, "min_count": 1, "max_count": 20}]
    });
    let stored = http
        .put(server.http("/v1/tasks/bulb_count"))
        .json(&json)
        .send()
        .await
        .unwrap();
    assert_eq!(stored.status(), 200, "{:?}", stored.text().await);
    let mismatch = http
        .put(server.http("/v1/tasks/other"))
        .json(&json)
        .send()
        .await
        .unwrap();
    assert_eq!(mismatch.status(), 400);
    let listed = server.get_json("/v1/tasks").await;
    let names: Vec<&str> = listed["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|task| task["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["bulb_count", "bulb_holder", "housing", "lwr_drive", "screw"]
    );
    let templates = server.get_json("/v1/templates").await;
    assert_eq!(templates["templates"].as_array().unwrap().len(), 4);
    assert_eq!(
        templates["templates"][0]["sha256"].as_str().unwrap().len(),
        64
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn task_verify_judges_a_graded_set_of_forty_assemblies_without_a_mistake() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let folder = tempfile::tempdir().unwrap();
    set_up(&server, folder.path()).await;
    let graded = folder.path().join("graded");
    std::fs::create_dir_all(&graded).unwrap();
    // 20 good and 20 defective LWR drives: displaced 15–60 px in any direction, turned 3–10°
    // either way, or missing; the housing's play and the light differ in every image.
    let mut labels = String::from("# image, label\n");
    for index in 0..40u32 {
        let step = f64::from(index);
        let lwr = match index % 8 {
            0 | 2 | 4 | 6 => Placement::Correct,
            1 | 7 => {
                let (length, angle) = (15.0 + (step * 7.3) % 45.0, step * 0.9);
                Placement::Displaced(length * angle.cos(), length * angle.sin())
            }
            3 => Placement::Rotated(if index % 16 == 3 {
                3.0 + step % 7.0
            } else {
                -(3.0 + step % 7.0)
            }),
            _ => Placement::Missing,
        };
        let name = format!("assembly-{index:02}.jpg");
        let assembly = HeadlampAssembly {
            lwr,
            ..HeadlampAssembly::GOOD
        };
        write_scene(
            &assembly,
            &Variation::WORKCELL,
            500 + u64::from(index),
            &graded.join(&name),
        );
        let label = if lwr == Placement::Correct {
            "pass"
        } else {
            "fail"
        };
        labels.push_str(&format!("{name},{label}\n"));
    }
    std::fs::write(graded.join("labels.csv"), &labels).unwrap();
    let report = server
        .rovis_json(&[
            "task",
            "verify",
            "lwr_drive",
            "--images",
            graded.to_str().unwrap(),
        ])
        .await;
    assert_eq!(report["images"], 40);
    assert_eq!(report["accuracy"], 1.0, "{report}");
    assert_eq!(
        (
            report["passGood"].as_u64(),
            report["failDefective"].as_u64()
        ),
        (Some(20), Some(20))
    );
    assert!(report["wrong"].as_array().unwrap().is_empty());

    // A mislabelled image is reported with why the task judged it so, and the CLI fails.
    let flipped = graded.join("flipped.csv");
    std::fs::write(&flipped, "assembly-00.jpg,pass\nassembly-01.jpg,pass\n").unwrap();
    let (status, stdout, _) = server
        .rovis_status(&[
            "task",
            "verify",
            "lwr_drive",
            "--images",
            graded.to_str().unwrap(),
            "--labels",
            flipped.to_str().unwrap(),
        ])
        .await;
    assert_eq!(status, 2, "{stdout}");
    assert!(stdout.contains("accuracy 50.0 %"), "{stdout}");
    assert!(
        stdout.contains("wrong: assembly-01.jpg (labelled pass, judged fail)"),
        "{stdout}"
    );
    assert!(stdout.contains("displaced"), "{stdout}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rovis_monitor_inspects_a_line_cameras_frames_as_they_come() {
    // A camera replaying a good and a broken housing in turn, once a second.
    let frames = tempfile::tempdir().unwrap();
    write_scene(
        &HeadlampAssembly::GOOD,
        &Variation::WORKCELL,
        701,
        &frames.path().join("a-good.jpg"),
    );
    let broken = HeadlampAssembly {
        ring_damaged: true,
        ..HeadlampAssembly::GOOD
    };
    write_scene(
        &broken,
        &Variation::WORKCELL,
        702,
        &frames.path().join("b-broken.jpg"),
    );
    let line = rovis_service::config::CameraConfig {
        frame_rate_hz: Some(1.0),
        files: Some(rovis_service::config::FilesCameraConfig {
            path: frames.path().to_owned(),
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("line")
    };
    let server = TestServer::start(config_with(vec![line])).await;
    let folder = tempfile::tempdir().unwrap();
    set_up(&server, folder.path()).await;
    let (status, stdout, stderr) = server
        .rovis_status(&[
            "--json", "monitor", "housing", "--camera", "line", "--count", "4",
        ])
        .await;
    assert_eq!(status, 0, "{stderr}");
    let results: Vec<Value> = stdout
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    assert_eq!(results.len(), 4, "{stdout}");
    let sequences: Vec<u64> = results
        .iter()
        .map(|result| result["frameSequence"].as_str().unwrap().parse().unwrap())
        .collect();
    assert!(
        sequences.windows(2).all(|pair| pair[0] < pair[1]),
        "{sequences:?}"
    );
    let verdicts: Vec<bool> = results
        .iter()
        .map(|result| result["passed"].as_bool().unwrap())
        .collect();
    assert!(
        verdicts.contains(&true) && verdicts.contains(&false),
        "{verdicts:?}"
    );
    for result in results.iter().filter(|result| result["passed"] == false) {
        assert!(result.to_string().contains("damaged"), "{result}");
    }
    // Refused before the stream starts: an unknown task, a camera that is not there.
    let (status, _, stderr) = server
        .rovis_status(&["monitor", "headlight", "--camera", "line"])
        .await;
    assert_eq!(status, 1);
    assert!(stderr.contains("unknown task"), "{stderr}");
    let (status, _, stderr) = server
        .rovis_status(&["monitor", "housing", "--camera", "nowhere"])
        .await;
    assert_eq!(status, 1);
    assert!(stderr.contains("unknown camera"), "{stderr}");
}
