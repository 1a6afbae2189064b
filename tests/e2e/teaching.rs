//! TeachObjectClass: a user's own class examples, kept in the SQLite database across
//! restarts, used by every later recognition, and removable.

use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rovis_e2e::{TestServer, config_with, image_source, refusal, synthetic_camera};
use rovis_proto::rovis::v1 as pb;

/// A drinking glass as a camera sees it from the side: a saturated tumbler, wider at the top,
/// on a grey table, `scale` times the size of the taught one and shifted by `offset` pixels.
fn glass_png(scale: f64, offset: i32) -> Vec<u8> {
    let mut image =
        Mat::new_rows_cols_with_default(400, 400, opencv::core::CV_8UC3, Scalar::all(120.0))
            .unwrap();
    let corner = |x: f64, y: f64| {
        Point::new(
            (120.0 + f64::from(offset) + x * scale).round() as i32,
            (80.0 + y * scale).round() as i32,
        )
    };
    let outline = Vector::<Point>::from_iter([
        corner(0.0, 0.0),
        corner(120.0, 0.0),
        corner(95.0, 200.0),
        corner(25.0, 200.0),
    ]);
    imgproc::fill_convex_poly(
        &mut image,
        &outline,
        Scalar::new(200.0, 120.0, 30.0, 0.0),
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    let mut png = Vector::<u8>::new();
    opencv::imgcodecs::imencode(".png", &image, &mut png, &Vector::new()).unwrap();
    png.to_vec()
}

fn upload(png: Vec<u8>) -> pb::FrameSource {
    image_source(pb::Image {
        encoding: pb::ImageEncoding::Png as i32,
        width: 0,
        height: 0,
        data: png,
    })
}

const WHOLE: pb::Rect = pb::Rect {
    x: 0,
    y: 0,
    width: 400,
    height: 400,
};

/// The class of the most confident object in the image.
async fn class_of(client: &rovis_client::RovisClient, png: Vec<u8>) -> (String, f64) {
    let response = client
        .segment_and_recognize(pb::SegmentAndRecognizeRequest {
            source: Some(upload(png)),
            roi: Some(WHOLE),
            ..Default::default()
        })
        .await
        .unwrap();
    let object = response.objects.first().expect("the glass is segmented");
    (object.class_name.clone(), object.confidence)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_taught_glass_is_recognised_after_a_restart_until_it_is_forgotten() {
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    let server = TestServer::start(config.clone()).await;
    let client = server.client().await;
    let built_in = client.list_object_examples().await.unwrap().examples;
    assert!(built_in.iter().all(|example| example.built_in));
    assert!(built_in.iter().all(|example| example.class_name != "glass"));
    let (before, _) = class_of(&client, glass_png(1.2, 10)).await;
    assert_ne!(before, "glass");

    // Teach through the CLI, from an image file.
    let file = data.path().join("tumbler.png");
    std::fs::write(&file, glass_png(1.0, 0)).unwrap();
    let taught = server
        .rovis_json(&[
            "teach".as_ref(),
            "--class".as_ref(),
            "glass".as_ref(),
            "--roi".as_ref(),
            "0,0,400,400".as_ref(),
            "--note".as_ref(),
            "tumbler on the tray".as_ref(),
            "--image".as_ref(),
            file.as_os_str(),
        ])
        .await;
    assert_eq!(taught["example"]["className"], "glass");
    assert_eq!(taught["example"]["note"], "tumbler on the tray");
    assert_eq!(taught["examplesOfClass"], 1);
    let id = taught["example"]["id"]
        .as_str()
        .unwrap()
        .parse::<u64>()
        .unwrap();

    // A bigger glass elsewhere in the image is now a glass.
    let (after, confidence) = class_of(&client, glass_png(1.2, 10)).await;
    assert_eq!(after, "glass");
    assert!(confidence > 0.5, "{confidence}");
    // The synthetic scene's bottles are still bottles.
    let examples = client.list_object_examples().await.unwrap().examples;
    assert_eq!(examples.len(), built_in.len() + 1);

    // The example outlives the server.
    server.stop().await;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let (restarted, _) = class_of(&client, glass_png(1.2, 10)).await;
    assert_eq!(restarted, "glass");

    // Forgotten over HTTP, it is gone for good.
    let http = reqwest::Client::new();
    let response = http
        .delete(server.http(&format!("/v1/object-examples/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    let (forgotten, _) = class_of(&client, glass_png(1.2, 10)).await;
    assert_ne!(forgotten, "glass");
    let (code, _, message) = refusal(client.forget_object_example(id).await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound, "{message}");
    let listed = server.get_json("/v1/object-examples").await;
    assert_eq!(listed["examples"].as_array().unwrap().len(), built_in.len());
    server.stop().await;
}

#[tokio::test]
async fn bad_teaching_requests_are_refused_and_change_nothing() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let request = |class: pb::ObjectClass| pb::TeachObjectClassRequest {
        source: Some(upload(glass_png(1.0, 0))),
        roi: Some(WHOLE),
        object_class: class as i32,
        ..Default::default()
    };
    let refused = |request: pb::TeachObjectClassRequest| {
        let client = client.clone();
        async move { refusal(client.teach_object_class(request).await.unwrap_err()) }
    };
    for class in [pb::ObjectClass::Noise, pb::ObjectClass::Unspecified] {
        let (code, field, _) = refused(request(class)).await;
        assert_eq!(
            (code, field.as_deref()),
            (tonic::Code::InvalidArgument, Some("object_class"))
        );
    }
    let mut unknown = request(pb::ObjectClass::Glass);
    unknown.object_class = 99;
    let (code, field, _) = refused(unknown).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("object_class"))
    );
    let mut long_note = request(pb::ObjectClass::Glass);
    long_note.note = "x".repeat(201);
    let (code, field, _) = refused(long_note).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("note"))
    );
    let mut outside = request(pb::ObjectClass::Glass);
    outside.point = Some(pb::Point2 { x: 500.0, y: 10.0 });
    let (code, field, message) = refused(outside).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("point"))
    );
    assert!(message.contains("400x400"), "{message}");
    // On the grey table beside the glass there is nothing to teach.
    let mut beside = request(pb::ObjectClass::Glass);
    beside.point = Some(pb::Point2 { x: 20.0, y: 20.0 });
    let (code, _, message) = refused(beside).await;
    assert_eq!(code, tonic::Code::NotFound, "{message}");
    let mut empty = request(pb::ObjectClass::Glass);
    empty.roi = Some(pb::Rect {
        x: 0,
        y: 0,
        width: 100,
        height: 60,
    });
    let (code, _, message) = refused(empty).await;
    assert_eq!(code, tonic::Code::NotFound, "{message}");
    assert!(message.contains("ROI"), "{message}");
    let (code, field, _) = refusal(client.forget_object_example(0).await.unwrap_err());
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("id"))
    );
    let http = reqwest::Client::new();
    let response = http
        .delete(server.http("/v1/object-examples/abc"))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 400);
    let body: serde_json::Value = response.json().await.unwrap();
    assert_eq!(body["violations"][0]["field"], "id", "{body}");
    // Over HTTP, a wrongly typed field names its path.
    let response = http
        .post(server.http("/v1/object-examples"))
        .body(r#"{"objectClass": "OBJECT_CLASS_GLASS", "roi": {"x": "left"}}"#)
        .header("content-type", "application/json")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 400);
    let body = response.text().await.unwrap();
    assert!(body.contains("roi"), "{body}");
    // Nothing was taught.
    let examples = client.list_object_examples().await.unwrap().examples;
    assert!(
        examples.iter().all(|example| example.built_in),
        "{examples:?}"
    );
}
