//! Quotas on what users store (`[storage]`): everything stored is held in memory and loaded
//! again at every start, so its count and size are bounded. A request past a quota is refused
//! before any work, says which key to raise, and stores nothing.

use rovis_e2e::{
    FRIDGE_ROI, TestServer, camera_source, config_with, container_request, refusal,
    synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;

fn rect(size: u32) -> Option<pb::Rect> {
    Some(pb::Rect {
        x: 10,
        y: 10,
        width: size,
        height: size,
    })
}

/// The refusal of a request past a quota: FAILED_PRECONDITION naming the key.
fn quota_refusal(error: rovis_client::ClientError, key: &str) {
    let (code, _, message) = refusal(error);
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    assert!(
        message.contains(key) && message.contains("delete one"),
        "{message}"
    );
}

#[tokio::test]
async fn templates_containers_and_examples_are_held_to_their_quotas() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.max_templates = 1;
    config.storage.max_template_pixels = 10_000;
    config.storage.max_containers = 1;
    config.storage.max_examples = 1;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let template = |name: &str, size: u32| pb::CreateTemplateRequest {
        name: name.into(),
        source: Some(camera_source("bumblebee")),
        rect: rect(size),
        ..Default::default()
    };

    // Templates: one of at most 100 x 100 pixels.
    let (code, field, message) = refusal(
        client
            .create_template(template("whole", 200))
            .await
            .unwrap_err(),
    );
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("rect")),
        "{message}"
    );
    assert!(message.contains("storage.max_template_pixels"), "{message}");
    client
        .create_template(template("first", 100))
        .await
        .unwrap();
    quota_refusal(
        client
            .create_template(template("second", 50))
            .await
            .unwrap_err(),
        "storage.max_templates",
    );
    let names: Vec<String> = client
        .list_templates()
        .await
        .unwrap()
        .templates
        .into_iter()
        .map(|template| template.name)
        .collect();
    assert_eq!(names, ["first"]);

    // Containers created through the API: one (the built-in fridge is not counted).
    let container = |name: &str| container_request(name, camera_source("bumblebee"));
    client.create_container(container("shelf")).await.unwrap();
    quota_refusal(
        client
            .create_container(container("tray"))
            .await
            .unwrap_err(),
        "storage.max_containers",
    );
    let mut containers: Vec<String> = client
        .list_containers()
        .await
        .unwrap()
        .containers
        .into_iter()
        .map(|container| container.name)
        .collect();
    containers.sort();
    assert_eq!(containers, ["fridge", "shelf"]);

    // Taught examples: one.
    let teach = || pb::TeachObjectClassRequest {
        source: Some(camera_source("bumblebee")),
        roi: Some(FRIDGE_ROI),
        object_class: pb::ObjectClass::Bottle as i32,
        ..Default::default()
    };
    client.teach_object_class(teach()).await.unwrap();
    quota_refusal(
        client.teach_object_class(teach()).await.unwrap_err(),
        "storage.max_examples",
    );
    let taught = client
        .list_object_examples()
        .await
        .unwrap()
        .examples
        .into_iter()
        .filter(|example| !example.built_in)
        .count();
    assert_eq!(taught, 1);
    server.stop().await;
}
