//! The activation gate over a real rovisd: a golden set of plates with dark squares, a task
//! that counts them, and versions that would ship a defect (refused, with the image named),
//! reject a good part (refused unless the task's budget allows it), or judge every image as
//! expected (activated). Forcing past a refusal takes the admin role and a reason, and the
//! audit trail says so.

use rovis_client::{ClientOptions, RovisClient};
use rovis_e2e::{TestServer, config_with, named_tokens, plate, refusal, synthetic_camera};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::Role;

/// The plate task: at most `max` squares pass; `gate` is the document's `[gate]` table.
fn plate_task(max: u32, gate: &str) -> pb::PutTaskRequest {
    pb::PutTaskRequest {
        document: format!(
            "name = \"plate\"\n{gate}\n[[steps]]\nname = \"squares\"\nkind = \"blob_count\"\n\
             region = [0, 0, 128, 128]\nmin_area_px = 50\nmin_count = 1\nmax_count = {max}\n"
        ),
        format: pb::TaskFormat::Toml as i32,
    }
}

async fn holder(server: &TestServer, name: &str, reason: Option<&str>) -> RovisClient {
    server
        .client_with(ClientOptions {
            token: Some(format!("{name}-secret")),
            reason: reason.map(str::to_owned),
            ..ClientOptions::new(&server.grpc_url)
        })
        .await
}

fn activation(version: u32, dry_run: bool, force: bool) -> pb::ActivateTaskRequest {
    pb::ActivateTaskRequest {
        name: "plate".into(),
        version,
        dry_run,
        force,
        ..Default::default()
    }
}

/// The plate's golden set: 2 squares (good), 6 (a defect).
async fn grade_two_and_six(client: &RovisClient) {
    for (name, squares, expected_passed) in [("two", 2, true), ("six", 6, false)] {
        client
            .put_golden_image(pb::PutGoldenImageRequest {
                task: "plate".into(),
                name: name.into(),
                image: Some(plate(squares, 0)),
                expected_passed,
                ..Default::default()
            })
            .await
            .unwrap();
    }
}

/// The active version, as inspections of version 0 run it.
async fn active(client: &RovisClient) -> u32 {
    client
        .get_task("plate", 0)
        .await
        .unwrap()
        .task
        .unwrap()
        .active_version
}

#[tokio::test]
async fn the_gate_refuses_an_escape_and_a_false_reject_and_only_an_admin_forces_it() {
    let folder = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.auth.tokens = named_tokens(
        folder.path(),
        &[("qe", Role::Engineer), ("boss", Role::Admin)],
    );
    let server = TestServer::start(config).await;
    let qe = holder(&server, "qe", None).await;

    // Version 1: up to 3 squares pass. Its golden set: 2 squares (good), 6 (a defect).
    qe.put_task(plate_task(3, "")).await.unwrap();
    grade_two_and_six(&qe).await;
    let listed = qe.list_golden_images("plate").await.unwrap().images;
    assert_eq!(
        listed
            .iter()
            .map(|image| (image.name.as_str(), image.expected_passed, image.width))
            .collect::<Vec<_>>(),
        [("six", false, 128), ("two", true, 128)]
    );
    // A golden image that does not decode is refused by field, and nothing is stored.
    let (code, field, _) = refusal(
        qe.put_golden_image(pb::PutGoldenImageRequest {
            task: "plate".into(),
            name: "broken".into(),
            image: Some(pb::Image {
                encoding: pb::ImageEncoding::Png as i32,
                data: b"not a png".to_vec(),
                ..Default::default()
            }),
            expected_passed: true,
            ..Default::default()
        })
        .await
        .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::InvalidArgument);
    assert!(field.unwrap().starts_with("image"));
    assert_eq!(
        qe.list_golden_images("plate").await.unwrap().images.len(),
        2
    );

    // Version 2 lets 10 squares pass: the defect would ship. Refused, the image named.
    qe.put_task(plate_task(10, "")).await.unwrap();
    let error = qe
        .activate_task(activation(2, false, false))
        .await
        .unwrap_err();
    let (code, _, message) = refusal(error);
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    assert!(message.contains("1 escape(s)"), "{message}");
    assert_eq!(active(&qe).await, 1, "a refusal changes nothing");
    // The dry run gives the whole report, the same twice, beside the active version's verdict.
    let report = || async {
        qe.activate_task(activation(2, true, false))
            .await
            .unwrap()
            .gate
            .unwrap()
    };
    // Timings aside, the same report twice.
    let untimed = |mut report: pb::GateReport| {
        report.millis = 0.0;
        for verdict in &mut report.verdicts {
            for step in &mut verdict.steps {
                step.millis = 0.0;
            }
        }
        report
    };
    let (first, second) = (untimed(report().await), untimed(report().await));
    assert_eq!(
        (
            first.passed,
            first.images,
            first.escapes,
            first.false_rejects
        ),
        (false, 2, 1, 0)
    );
    let six = first.verdicts.iter().find(|v| v.image == "six").unwrap();
    assert_eq!(
        (six.problem.as_str(), six.passed, six.active_passed),
        ("escape", true, false)
    );
    assert_eq!(six.closest_step, "squares");
    assert_eq!(first, second, "the gate is deterministic");

    // Version 3 rejects the good plate: a false reject, refused with a budget of 0 ...
    qe.put_task(plate_task(1, "")).await.unwrap();
    let (code, _, message) = refusal(
        qe.activate_task(activation(3, false, false))
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::FailedPrecondition);
    assert!(
        message.contains("1 false reject(s) (budget 0)"),
        "{message}"
    );
    // ... and activated when the task allows one (version 4).
    qe.put_task(plate_task(1, "[gate]\nfalse_reject_budget = 1\n"))
        .await
        .unwrap();
    let activated = qe.activate_task(activation(4, false, false)).await.unwrap();
    assert!(activated.gate.unwrap().passed);
    assert_eq!(active(&qe).await, 4);

    // Forcing version 2 past the gate: not an engineer's, not without a reason.
    let (code, _, _) = refusal(
        qe.activate_task(activation(2, false, true))
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::PermissionDenied);
    let boss = holder(&server, "boss", None).await;
    let (code, field, _) = refusal(
        boss.activate_task(activation(2, false, true))
            .await
            .unwrap_err(),
    );
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("x-rovis-reason"))
    );
    assert_eq!(active(&qe).await, 4);
    let boss = holder(&server, "boss", Some("line stop: supplier part, ticket 7")).await;
    let forced = boss
        .activate_task(activation(2, false, true))
        .await
        .unwrap();
    assert!(forced.gate.unwrap().forced);
    assert_eq!(active(&qe).await, 2);
    let trail = boss.list_audit_records(0, 1000).await.unwrap().records;
    let last = trail.last().unwrap();
    assert_eq!(
        (
            last.operation.as_str(),
            last.who.as_str(),
            last.reason.as_str()
        ),
        (
            "ActivateTask",
            "token:boss",
            "line stop: supplier part, ticket 7"
        )
    );
    assert!(
        last.subject.contains("forced past the gate"),
        "{}",
        last.subject
    );
    server.stop().await;
}

/// A light 256x256 plate with a 32x32 patch of noise (a part) whose top-left corner is at
/// (100 + `shift`, 100).
fn marked(shift: u32) -> pb::Image {
    let (width, height) = (256u32, 256u32);
    let mut pixels = vec![200u8; (width * height * 3) as usize];
    for y in 0..32u32 {
        for x in 0..32u32 {
            let value = (y * 32 + x).wrapping_mul(2_654_435_761) >> 24;
            let at = (((100 + y) * width + 100 + shift + x) * 3) as usize;
            pixels[at..at + 3].fill(value as u8);
        }
    }
    pb::Image {
        encoding: pb::ImageEncoding::RawBgr8 as i32,
        width,
        height,
        data: pixels,
    }
}

fn position_task(gate: &str) -> pb::PutTaskRequest {
    pb::PutTaskRequest {
        document: format!(
            "name = \"plate\"\n{gate}\n[[steps]]\nname = \"part\"\nkind = \"position\"\n\
             template = \"part\"\nradius_px = 40\ntolerance_px = 10\n"
        ),
        format: pb::TaskFormat::Toml as i32,
    }
}

#[tokio::test]
async fn a_verdict_too_close_to_its_limit_refuses_the_activation_until_the_task_allows_it() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    client
        .create_template(pb::CreateTemplateRequest {
            name: "part".into(),
            source: Some(rovis_e2e::image_source(marked(0))),
            rect: Some(pb::Rect {
                x: 100,
                y: 100,
                width: 32,
                height: 32,
            }),
            ..Default::default()
        })
        .await
        .unwrap();
    client.put_task(position_task("")).await.unwrap();
    // Both plates must pass: in place, and 9 px off with a tolerance of 10.
    for (name, shift) in [("nominal", 0), ("shifted", 9)] {
        client
            .put_golden_image(pb::PutGoldenImageRequest {
                task: "plate".into(),
                name: name.into(),
                image: Some(marked(shift)),
                expected_passed: true,
                ..Default::default()
            })
            .await
            .unwrap();
    }
    // A version that wants a margin of 0.2: the shifted plate passes at about 0.1.
    client
        .put_task(position_task("[gate]\nmin_margin = 0.2\n"))
        .await
        .unwrap();
    let (code, _, message) = refusal(
        client
            .activate_task(activation(2, false, false))
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::FailedPrecondition);
    assert!(message.contains("1 too close to a limit"), "{message}");
    let report = client
        .activate_task(activation(2, true, false))
        .await
        .unwrap()
        .gate
        .unwrap();
    let shifted = report
        .verdicts
        .iter()
        .find(|v| v.image == "shifted")
        .unwrap();
    assert_eq!(
        (shifted.problem.as_str(), shifted.passed),
        ("near_limit", true)
    );
    assert_eq!(shifted.closest_step, "part");
    let margin = shifted.closest_margin.unwrap();
    assert!(
        (margin - 0.1).abs() < 0.03,
        "displaced 9 px of 10: {margin}"
    );
    // The default minimum (0.05) lets it through.
    client.put_task(position_task("")).await.unwrap();
    let activated = client
        .activate_task(activation(3, false, false))
        .await
        .unwrap();
    assert!(activated.gate.unwrap().passed);
    server.stop().await;
}

#[tokio::test]
async fn a_version_that_measures_a_golden_image_otherwise_is_refused_though_its_verdict_holds() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    client.put_task(plate_task(3, "")).await.unwrap();
    let golden = |expected_steps: Vec<pb::ExpectedStep>| pb::PutGoldenImageRequest {
        task: "plate".into(),
        name: "two".into(),
        image: Some(plate(2, 0)),
        expected_passed: true,
        expected_steps,
        ..Default::default()
    };
    let expect = |step: &str, value: f64, tolerance: f64| pb::ExpectedStep {
        step: step.into(),
        value,
        tolerance,
    };
    // Expectations of a step the task lacks, or with a negative tolerance: refused by field.
    for (bad, field) in [
        (expect("nope", 2.0, 0.0), "expected_steps[0].step"),
        (expect("squares", 2.0, -1.0), "expected_steps[0].tolerance"),
        (expect("squares", f64::NAN, 0.0), "expected_steps[0].value"),
    ] {
        let (code, got, _) = refusal(
            client
                .put_golden_image(golden(vec![bad]))
                .await
                .unwrap_err(),
        );
        assert_eq!(
            (code, got.as_deref()),
            (tonic::Code::InvalidArgument, Some(field))
        );
    }
    assert!(
        client
            .list_golden_images("plate")
            .await
            .unwrap()
            .images
            .is_empty()
    );
    let stored = client
        .put_golden_image(golden(vec![expect("squares", 2.0, 0.0)]))
        .await
        .unwrap()
        .image
        .unwrap();
    assert_eq!(stored.expected_steps, [expect("squares", 2.0, 0.0)]);

    // Version 2 looks at the left half only: one square, still a pass, but not the 2 expected.
    let half = plate_task(3, "")
        .document
        .replace("region = [0, 0, 128, 128]", "region = [0, 0, 30, 128]");
    client
        .put_task(pb::PutTaskRequest {
            document: half,
            format: pb::TaskFormat::Toml as i32,
        })
        .await
        .unwrap();
    let report = client
        .activate_task(activation(2, true, false))
        .await
        .unwrap()
        .gate
        .unwrap();
    assert!(
        !report.passed && report.drifted == 1 && report.escapes == 0,
        "{report:?}"
    );
    let verdict = &report.verdicts[0];
    assert!(
        verdict.passed && verdict.problem == "value_drift",
        "{verdict:?}"
    );
    assert_eq!(
        (verdict.drifts[0].step.as_str(), verdict.drifts[0].value),
        ("squares", Some(1.0))
    );
    let (code, _, message) = refusal(
        client
            .activate_task(activation(2, false, false))
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    assert!(
        message.contains("1 measured off their expected values"),
        "{message}"
    );
    assert_eq!(active(&client).await, 1);
}

/// A draft document judged over the golden set before it is saved (the editor's view): the
/// same report a stored version gets, nothing stored or activated, and only as a dry run.
#[tokio::test]
async fn a_draft_is_judged_over_the_golden_set_without_being_stored() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    client.put_task(plate_task(3, "")).await.unwrap();
    grade_two_and_six(&client).await;
    let draft = |max: u32| pb::ActivateTaskRequest {
        name: "plate".into(),
        dry_run: true,
        draft_document: plate_task(max, "").document,
        draft_format: pb::TaskFormat::Toml as i32,
        ..Default::default()
    };
    // Ten squares would let the defect through: an escape on `six`, each image's steps given.
    let answer = client.activate_task(draft(10)).await.unwrap();
    let report = answer.gate.unwrap();
    assert!(!report.passed, "{report:?}");
    assert_eq!((report.version, report.active_version), (0, 1));
    assert_eq!(
        (report.images, report.escapes, report.false_rejects),
        (2, 1, 0)
    );
    let six = report.verdicts.iter().find(|v| v.image == "six").unwrap();
    assert_eq!(
        (six.problem.as_str(), six.passed, six.active_passed),
        ("escape", true, false)
    );
    assert_eq!(six.steps[0].value, Some(6.0));
    // Five keeps both right; nothing was stored or activated by either.
    assert!(
        client
            .activate_task(draft(5))
            .await
            .unwrap()
            .gate
            .unwrap()
            .passed
    );
    let shown = client.get_task("plate", 0).await.unwrap();
    assert_eq!(
        (shown.versions.clone(), active(&client).await),
        (vec![1], 1)
    );
    // Only as a dry run, by the request's task, and checked as PutTask checks it.
    for (request, field) in [
        (
            pb::ActivateTaskRequest {
                dry_run: false,
                ..draft(5)
            },
            "dry_run",
        ),
        (
            pb::ActivateTaskRequest {
                name: "other".into(),
                ..draft(5)
            },
            "draft_document",
        ),
        (
            pb::ActivateTaskRequest {
                draft_document: plate_task(5, "")
                    .document
                    .replace("min_count = 1", "min_count = 9"),
                ..draft(5)
            },
            "steps[0].max_count",
        ),
    ] {
        let (code, got, message) = refusal(client.activate_task(request).await.unwrap_err());
        assert_eq!(
            (code, got.as_deref()),
            (tonic::Code::InvalidArgument, Some(field)),
            "{message}"
        );
    }
    assert_eq!(client.get_task("plate", 0).await.unwrap().versions, vec![1]);
}
