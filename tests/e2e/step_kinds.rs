//! ListStepKinds: the step kinds' parameter tables a task editor builds its forms from, over
//! gRPC and HTTP, and the ranges it publishes are the ones PutTask refuses at.

use rovis_e2e::{TestServer, config_with, refusal};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::CameraConfig;

const SCREW: &str = rovis_service::inspection::BUILT_IN_TASKS[1].1;

fn parameter<'a>(
    kinds: &'a pb::ListStepKindsResponse,
    kind: &str,
    name: &str,
) -> &'a pb::StepParameter {
    kinds
        .kinds
        .iter()
        .find(|info| info.name == kind)
        .and_then(|info| {
            info.parameters
                .iter()
                .find(|parameter| parameter.name == name)
        })
        .unwrap_or_else(|| panic!("no {kind}.{name} in {kinds:?}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_published_ranges_are_the_ones_put_task_refuses_at() {
    let server = TestServer::start(config_with(vec![CameraConfig::workcell("workcell")])).await;
    let client = server.client().await;
    let kinds = client.list_step_kinds().await.unwrap();
    let names: Vec<&str> = kinds.kinds.iter().map(|kind| kind.name.as_str()).collect();
    assert_eq!(names, rovis_vision::inspect::StepKind::KINDS);
    assert!(
        kinds
            .kinds
            .iter()
            .all(|kind| !kind.help.is_empty() && !kind.parameters.is_empty())
    );

    // The locate step's min_score: a number with a default, a range and help.
    let min_score = parameter(&kinds, "locate", "min_score");
    assert_eq!(min_score.r#type(), pb::ParameterType::Number);
    assert_eq!(
        (min_score.minimum, min_score.maximum),
        (Some(0.0), Some(1.0))
    );
    assert_eq!(
        (min_score.required, min_score.default_json.as_str()),
        (false, "0.6")
    );
    let template = parameter(&kinds, "locate", "template");
    assert_eq!(
        (template.r#type(), template.required),
        (pb::ParameterType::Template, true)
    );
    let rotation = parameter(&kinds, "locate", "rotation");
    assert_eq!(rotation.r#type(), pb::ParameterType::Table);
    let step = rotation
        .fields
        .iter()
        .find(|field| field.name == "step_deg")
        .unwrap();
    assert_eq!(step.unit, "deg");
    let fixture = parameter(&kinds, "height_range", "fixture");
    assert_eq!(fixture.step_kinds, ["locate", "fixture"]);
    // The thresholds on a step's value are marked, for an editor's "what keeps every graded
    // image right".
    assert_eq!(min_score.limit(), pb::ValueLimit::Lower);
    assert_eq!(
        parameter(&kinds, "height_range", "max").limit(),
        pb::ValueLimit::Upper
    );
    assert_eq!(
        parameter(&kinds, "height_range", "region").limit(),
        pb::ValueLimit::None
    );

    // The table's ends are PutTask's: the maximum is stored, just past it refused there.
    let max = min_score.maximum.unwrap();
    let at_max = SCREW.replace("min_score = 0.6", &format!("min_score = {max}"));
    let put = |document: String| pb::PutTaskRequest {
        document,
        format: pb::TaskFormat::Toml as i32,
    };
    client.put_task(put(at_max)).await.unwrap();
    let past = SCREW.replace("min_score = 0.6", &format!("min_score = {}", max + 0.01));
    let (code, field, message) = refusal(client.put_task(put(past)).await.unwrap_err());
    assert_eq!(code, tonic::Code::InvalidArgument, "{message}");
    assert_eq!(field.as_deref(), Some("steps[0].min_score"), "{message}");

    // Over HTTP, as the HMI's editor reads it: the same table in proto3 JSON.
    let json = server.get_json("/v1/step-kinds").await;
    let locate = json["kinds"]
        .as_array()
        .unwrap()
        .iter()
        .find(|kind| kind["name"] == "locate")
        .unwrap();
    let published = locate["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .find(|parameter| parameter["name"] == "min_score")
        .unwrap();
    assert_eq!(published["type"], "PARAMETER_TYPE_NUMBER", "{published}");
    assert_eq!(published["maximum"], max, "{published}");
    assert_eq!(published["defaultJson"], "0.6", "{published}");
}

/// What an editor reads (the task as JSON) and saves back unchanged is the same version: the
/// editor's documents are the CLI's.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_task_read_as_json_and_put_back_is_the_same_version() {
    let server = TestServer::start(config_with(vec![CameraConfig::workcell("workcell")])).await;
    let client = server.client().await;
    for (name, _) in rovis_service::inspection::BUILT_IN_TASKS {
        let toml = client.get_task(name, 0).await.unwrap();
        let json = server
            .get_json(&format!("/v1/tasks/{name}?format=json"))
            .await;
        let document = json["document"].as_str().unwrap();
        let parsed: serde_json::Value = serde_json::from_str(document).unwrap();
        assert_eq!(parsed["name"], *name, "{document}");
        let put = client
            .put_task(pb::PutTaskRequest {
                document: document.into(),
                format: pb::TaskFormat::Json as i32,
            })
            .await
            .unwrap();
        assert!(!put.changed, "{name}: {document}");
        let version = put.task.unwrap().version;
        assert_eq!(version, toml.task.unwrap().version, "{name}");
    }
    let refused = reqwest::get(server.http("/v1/tasks/screw?format=yaml"))
        .await
        .unwrap();
    assert_eq!(refused.status(), 400);
}
