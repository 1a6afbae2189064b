//! The holes the second hardening round found, each as the request that showed it: small
//! requests that asked for minutes of CPU or gigabytes of memory, work that ran on after its
//! caller left, and deleted tasks that left their series, monitors and history behind. Each
//! test failed before its fix (by a hang the test's own timeout turns into a failure, or by
//! what it finds left over).

use std::time::{Duration, Instant};

use rovis_proto::rovis::v1 as pb;

use crate::config::{CameraConfig, Config, InspectionConfig};
use crate::error::{ErrorCode, ServiceError};
use crate::service_tests::TestState;

/// Longer than any refused or cancelled request takes here, far shorter than the work they
/// asked for.
const PATIENCE: Duration = Duration::from_secs(60);

fn from_workcell(task: &str, overrides: &[(&str, &str, &str)]) -> pb::InspectRequest {
    pb::InspectRequest {
        task: task.into(),
        source: Some(pb::FrameSource {
            source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                camera_id: "workcell".into(),
                eye: 0,
            })),
        }),
        overrides: overrides
            .iter()
            .map(|(step, parameter, value)| pb::ParameterOverride {
                step: (*step).into(),
                parameter: (*parameter).into(),
                value: (*value).into(),
            })
            .collect(),
        ..Default::default()
    }
}

async fn inspect(
    test: &TestState,
    request: &pb::InspectRequest,
) -> Result<pb::InspectResponse, ServiceError> {
    tokio::time::timeout(
        PATIENCE,
        crate::inspection::inspect(&test.started.state, request),
    )
    .await
    .expect("answered well before the work it asked for would end")
}

/// The paths of an invalid-argument error's violations.
fn fields(error: &ServiceError) -> Vec<String> {
    match error {
        ServiceError::InvalidArgument { violations } => violations
            .iter()
            .map(|violation| violation.field.clone())
            .collect(),
        other => panic!("not an invalid argument: {other:?}"),
    }
}

/// The workcell camera and its shipped tasks, with these inspection settings.
async fn workcell_with(inspection: InspectionConfig) -> TestState {
    TestState::with_config(Config {
        cameras: vec![CameraConfig::workcell("workcell")],
        inspection,
        ..Config::default()
    })
    .await
}

/// PutTask of a TOML document.
async fn put(test: &TestState, document: String) -> Result<pb::PutTaskResponse, ServiceError> {
    crate::inspection::put_task(
        &test.started.state,
        &pb::PutTaskRequest {
            document,
            ..Default::default()
        },
    )
    .await
}

/// The stored document of `task`'s newest version.
async fn document_of(test: &TestState, task: &str) -> String {
    crate::inspection::get_task(
        &test.started.state,
        &pb::GetTaskRequest {
            name: task.into(),
            version: 0,
            ..Default::default()
        },
    )
    .await
    .expect("a stored task")
    .document
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn small_requests_cannot_ask_for_gigabytes_or_minutes() {
    let test = workcell_with(InspectionConfig::default()).await;
    let active = || test.started.state.metrics.cpu_jobs_active.get();
    // A 2 MB TOML array as one value (it parsed into about 70x its size).
    let array = format!("[{}0]", "0,".repeat(1_000_000));
    let refused = inspect(
        &test,
        &from_workcell("housing", &[("ring", "radius_px", &array)]),
    )
    .await
    .unwrap_err();
    assert_eq!(fields(&refused), ["overrides[0].value"], "{refused}");
    // A Hough radius range of 20 million (minutes of CPU, a gigabyte per candidate scan).
    let refused = inspect(
        &test,
        &from_workcell(
            "housing",
            &[
                ("ring_intact", "max_radius_px", "20000000"),
                ("ring_intact", "votes", "5"),
            ],
        ),
    )
    .await
    .unwrap_err();
    assert_eq!(fields(&refused), ["steps[1].max_radius_px"], "{refused}");
    assert!(refused.to_string().contains("is not in"), "{refused}");
    // Inside the kind's range but beyond what the region can hold.
    let refused = inspect(
        &test,
        &from_workcell("housing", &[("ring_intact", "max_radius_px", "9000")]),
    )
    .await
    .unwrap_err();
    assert_eq!(fields(&refused), ["steps[1].max_radius_px"], "{refused}");
    assert!(refused.to_string().contains("diagonal"), "{refused}");
    // Within the region but far over the work budget: refused with the estimate and the key.
    let refused = inspect(
        &test,
        &from_workcell("housing", &[("ring_intact", "min_radius_px", "1")]),
    )
    .await;
    if let Err(error) = &refused {
        panic!("a radius range of the region is affordable: {error}");
    }
    // Hundreds of angles over the whole frame's radius: refused by the estimate.
    let refused = inspect(
        &test,
        &from_workcell(
            "lwr_drive",
            &[
                ("lwr_position", "radius_px", "2000"),
                (
                    "lwr_position",
                    "rotation",
                    "{ max_deg = 30.0, step_deg = 0.1 }",
                ),
            ],
        ),
    )
    .await
    .unwrap_err();
    let message = refused.to_string();
    assert!(
        message.contains("inspection.max_work_mpx") || message.contains("inspection.max_memory_mb"),
        "{message}"
    );
    // A job's answer is sent from inside it: its worker counts it done a moment later.
    let answered = Instant::now();
    while active() != 0 {
        assert!(answered.elapsed() < PATIENCE, "a job is left running");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

/// A task of many whole-frame segmentations, each a few hundred milliseconds: far longer in all
/// than its caller waits.
fn slow_task(steps: usize) -> String {
    let mut document = String::from("name = \"slow\"\n");
    for index in 0..steps {
        document.push_str(&format!(
            "[[steps]]\nname = \"all_{index}\"\nkind = \"hue_segment\"\nregion = [0, 0, 4608, 3288]\nmin_count = 0\nmax_count = 100\n"
        ));
    }
    document
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_inspection_stops_soon_after_its_caller_leaves() {
    let test = workcell_with(InspectionConfig {
        max_work_mpx: 1e6,
        ..InspectionConfig::default()
    })
    .await;
    let state = &test.started.state;
    put(&test, slow_task(12))
        .await
        .expect("the slow task is stored");
    // The caller waits 300 ms, then goes (as the gate's timeout drops a request).
    let request = from_workcell("slow", &[]);
    let left = tokio::time::timeout(
        Duration::from_millis(300),
        crate::inspection::inspect(state, &request),
    )
    .await;
    assert!(
        left.is_err(),
        "12 whole-frame segmentations took under 300 ms"
    );
    let gone = Instant::now();
    while state.metrics.cpu_jobs_active.get() != 0 {
        assert!(
            gone.elapsed() < Duration::from_secs(10),
            "the job still runs 10 s after its caller left"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let stopped_after = gone.elapsed();
    // The same task run to its end takes many times that.
    let whole = Instant::now();
    let finished = inspect(&test, &from_workcell("slow", &[]))
        .await
        .expect("it runs");
    let took = whole.elapsed();
    eprintln!(
        "cancel: the job ended {stopped_after:?} after its caller left; the whole task takes {took:?}, {:.0} ms a step",
        took.as_secs_f64() * 1e3 / finished.steps.len() as f64
    );
    assert!(
        stopped_after * 4 < took,
        "stopped after {stopped_after:?}, while the whole task takes {took:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_deleted_task_leaves_no_series_monitor_or_history_and_tasks_have_a_quota() {
    let test = workcell_with(InspectionConfig {
        // The four built-in tasks and one more.
        max_tasks: 5,
        ..InspectionConfig::default()
    })
    .await;
    let state = &test.started.state;
    let screw = document_of(&test, "screw").await;
    let named = |name: &str| screw.replace("name = \"screw\"", &format!("name = \"{name}\""));
    put(&test, named("churn")).await.expect("stored");
    let refused = put(&test, named("one_too_many")).await.unwrap_err();
    assert_eq!(refused.code(), ErrorCode::FailedPrecondition, "{refused}");
    assert!(
        refused.to_string().contains("inspection.max_tasks"),
        "{refused}"
    );
    // A new version of a stored task is no new task.
    put(&test, named("churn").replace("max = 320", "max = 321"))
        .await
        .expect("a new version");

    inspect(&test, &from_workcell("churn", &[]))
        .await
        .expect("inspected");
    let series = || {
        state
            .metrics
            .render()
            .expect("metrics")
            .lines()
            .filter(|line| line.contains("task=\"churn\""))
            .count()
    };
    assert!(series() > 0, "the task's inspections are counted");
    let mut monitor = crate::inspection::monitor(
        state.clone(),
        &pb::MonitorInspectionsRequest {
            task: "churn".into(),
            camera: Some(pb::CameraRef {
                camera_id: "workcell".into(),
                eye: 0,
            }),
            on_trigger: true,
            ..Default::default()
        },
    )
    .await
    .expect("a trigger monitor");

    crate::inspection::delete_task(
        state,
        &pb::DeleteTaskRequest {
            name: "churn".into(),
        },
    )
    .await
    .expect("deleted");
    let ended = tokio::time::timeout(PATIENCE, monitor.recv())
        .await
        .expect("the monitor ends when its task is deleted");
    let error = ended.expect("with a status").unwrap_err();
    assert!(matches!(error, ServiceError::TaskDeleted { .. }), "{error}");
    assert_eq!(error.code(), ErrorCode::NotFound);
    assert_eq!(series(), 0, "no series of the deleted task is left");

    // Created again under the name, it starts with an empty history.
    put(&test, named("churn")).await.expect("stored again");
    let history = crate::inspection::list_inspection_results(
        state,
        &pb::ListInspectionResultsRequest {
            task: "churn".into(),
            ..Default::default()
        },
    )
    .await
    .expect("its history");
    assert!(history.results.is_empty(), "{history:?}");
}

/// The shipped tasks, on the 14 MP frame they were cut from, cost a small share of the
/// default budget: the estimate's slack (it bounds the work's shape, not its time) must never
/// refuse a task the paper runs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shipped_tasks_are_far_within_the_default_budget() {
    use rovis_vision::inspect::cost::Budget;
    let test = workcell_with(InspectionConfig::default()).await;
    let state = &test.started.state;
    let templates = state.inspection.snapshot();
    let budget = InspectionConfig::default().budget();
    let tenth = Budget {
        work_mpx: budget.work_mpx / 10.0,
        memory_mb: budget.memory_mb / 10.0,
    };
    for (name, _) in crate::inspection::BUILT_IN_TASKS {
        let task = crate::inspection::document::from_toml(&document_of(&test, name).await)
            .and_then(|task| {
                crate::inspection::document::validated(task, |name| templates.contains_key(name))
            })
            .expect("it builds");
        let size = |name: &str| templates.get(name).map(|entry| entry.size());
        let frame = opencv::core::Size::new(4608, 3288);
        let over = task.over_budget(frame, size, &tenth);
        assert!(over.is_empty(), "{name}: {over:?}");
    }
}

/// A region reaching to the end of `i32` is refused by name: its right edge is computed in 64
/// bits (in 32 it overflowed, a panic in debug builds).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_region_at_the_end_of_i32_is_refused_not_overflowed() {
    let test = workcell_with(InspectionConfig::default()).await;
    let screw = document_of(&test, "screw").await;
    let far = screw
        .replace("name = \"screw\"", "name = \"far\"")
        .replace("[2934, 564, 140, 520]", "[2147483000, 564, 1000, 520]");
    assert_ne!(far, screw);
    let refused = put(&test, far).await.unwrap_err();
    assert_eq!(fields(&refused), ["steps[1].region"], "{refused}");
    let refused = inspect(
        &test,
        &from_workcell(
            "screw",
            &[("height", "region", "[2147483000, 2147483000, 1000, 1000]")],
        ),
    )
    .await
    .expect("a step whose region is off the image fails, the inspection answers");
    assert!(!refused.passed);
}
