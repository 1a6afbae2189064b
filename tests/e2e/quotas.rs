//! Quotas on what users store (`[storage]`): what is stored is loaded again at every start, so
//! its count and size are bounded. A request past a quota is refused before any work, says
//! which key to raise, and stores nothing. Templates are decoded only when an inspection uses
//! them, and held decoded within a pixel budget.

use rovis_e2e::{
    FRIDGE_ROI, TestServer, camera_source, config_with, container_request, metric, refusal,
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

    // Taught examples: one, also when several teachers ask at once (all of them pass the
    // check made before the segmentation; the one made where the example is stored holds).
    let teach = || pb::TeachObjectClassRequest {
        source: Some(camera_source("bumblebee")),
        roi: Some(FRIDGE_ROI),
        object_class: pb::ObjectClass::Bottle as i32,
        ..Default::default()
    };
    let answers =
        futures::future::join_all((0..6).map(|_| client.teach_object_class(teach()))).await;
    let mut refusals = answers
        .into_iter()
        .filter_map(Result::err)
        .collect::<Vec<_>>();
    assert_eq!(
        refusals.len(),
        5,
        "not exactly one of six teachers was served"
    );
    quota_refusal(refusals.remove(0), "storage.max_examples");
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

/// A 400 x 300 raw BGR upload of hashed noise: any 100 x 100 cut of it is found in it at
/// its own place, and nowhere else.
fn texture() -> pb::FrameSource {
    let pixels = (0..400 * 300 * 3u64)
        .map(|index| {
            let mut value = index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
            value ^= value >> 29;
            value = value.wrapping_mul(0xBF58_476D_1CE4_E5B9);
            (value >> 56) as u8
        })
        .collect();
    rovis_e2e::image_source(pb::Image {
        encoding: pb::ImageEncoding::RawBgr8 as i32,
        width: 400,
        height: 300,
        data: pixels,
    })
}

/// The value of an unlabelled gauge in `/metrics`.
async fn gauge(server: &TestServer, name: &str) -> f64 {
    metric(&server.get_text("/metrics").await, name)
        .unwrap_or_else(|| panic!("no {name} in /metrics"))
}

#[tokio::test]
async fn stored_templates_are_decoded_when_used_and_held_within_their_pixel_budget() {
    // Three 100 x 100 templates, room for two of them decoded.
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    config.storage.max_template_pixels = 10_000;
    config.storage.decoded_template_pixels = 25_000;
    let corners: [(&str, u32, u32); 3] = [("a", 20, 20), ("b", 150, 100), ("c", 280, 180)];
    let server = TestServer::start(config.clone()).await;
    let client = server.client().await;
    for (name, x, y) in corners {
        client
            .create_template(pb::CreateTemplateRequest {
                name: name.into(),
                source: Some(texture()),
                rect: Some(pb::Rect {
                    x,
                    y,
                    width: 100,
                    height: 100,
                }),
                ..Default::default()
            })
            .await
            .unwrap();
        let document = format!(
            "name = \"find_{name}\"\n[[steps]]\nname = \"{name}\"\nkind = \"locate\"\ntemplate = \"{name}\"\nradius_px = 20\nmin_score = 0.6\n"
        );
        client
            .put_task(pb::PutTaskRequest {
                document,
                format: pb::TaskFormat::Toml as i32,
            })
            .await
            .unwrap();
    }
    let budget = 25_000.0;
    let decoded = "rovis_templates_decoded_pixels";
    assert!(gauge(&server, decoded).await <= budget);

    // Every template is found where it was cut, in any order, however often it was dropped.
    let find = |name: &str| pb::InspectRequest {
        task: format!("find_{name}"),
        source: Some(texture()),
        ..Default::default()
    };
    async fn found_at(client: &rovis_client::RovisClient, request: pb::InspectRequest) -> pb::Rect {
        let answer = client.inspect(request).await.unwrap();
        assert!(answer.passed, "{answer:?}");
        answer.steps[0].region.unwrap()
    }
    for name in ["a", "b", "c", "a", "c", "b", "b", "a"] {
        let (_, x, y) = corners.iter().find(|corner| corner.0 == name).unwrap();
        let at = found_at(&client, find(name)).await;
        assert!(
            at.x.abs_diff(*x) <= 2 && at.y.abs_diff(*y) <= 2 && at.width == 100,
            "{name} found at {at:?}"
        );
        assert!(gauge(&server, decoded).await <= budget, "after {name}");
    }
    server.stop().await;

    // After a restart nothing is decoded until an inspection needs it; the templates are all
    // listed and served as they were stored.
    let server = TestServer::start(config).await;
    let client = server.client().await;
    assert_eq!(gauge(&server, decoded).await, 0.0);
    assert_eq!(client.list_templates().await.unwrap().templates.len(), 3);
    let stored = client.get_template("b").await.unwrap();
    let image = stored.image.unwrap();
    assert_eq!((image.width, image.height), (100, 100));
    assert_eq!(
        opencv::prelude::MatTraitConst::cols(&rovis_e2e::decode(&image.data)),
        100
    );
    let at = found_at(&client, find("c")).await;
    assert!(at.x.abs_diff(280) <= 2 && at.y.abs_diff(180) <= 2, "{at:?}");
    // The template, and the reduced copies its search derived from it, which count too.
    let held = gauge(&server, decoded).await;
    assert!(held > 10_000.0 && held <= budget, "{held}");
    server.stop().await;
}
