//! Reconstruct: the synthetic camera's objects in 3D through the CLI and HTTP, from the camera
//! and from an uploaded pair with its calibration files, against the ground truth.

use rovis_e2e::{
    TestServer, click_inside, config_with, mono_camera, object_named, refusal, save_pair,
    scene_roi, synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;

/// Live frames carry fresh noise; the unit test holds 6 mm on fixed seeds.
const TOLERANCE_M: f64 = 0.008;

fn distance(json: &serde_json::Value, truth: &pb::Point3) -> f64 {
    let axis = |name: &str| json[name].as_f64().unwrap_or(0.0);
    ((axis("x") - truth.x).powi(2) + (axis("y") - truth.y).powi(2) + (axis("z") - truth.z).powi(2))
        .sqrt()
}

fn rect_text(rect: &pb::Rect) -> String {
    format!("{},{},{},{}", rect.x, rect.y, rect.width, rect.height)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_scene_is_reconstructed_from_the_camera_and_from_uploaded_files() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let roi = rect_text(&scene_roi(&truth, 30));
    let answer = server
        .rovis_json(&["reconstruct", "--camera", "bumblebee", "--roi", &roi])
        .await;
    let objects = answer["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 3, "{answer}");
    assert!(
        answer["unmatched"].as_array().is_none_or(Vec::is_empty),
        "{answer}"
    );
    for object in &truth.objects {
        let bbox = object.left_bbox.unwrap();
        let found = objects
            .iter()
            .find(|found| {
                let left = &found["leftBbox"];
                (left["x"].as_i64().unwrap() - i64::from(bbox.x)).abs() < 10
                    && (left["y"].as_i64().unwrap() - i64::from(bbox.y)).abs() < 10
            })
            .unwrap_or_else(|| panic!("{} not reconstructed: {answer}", object.name));
        let error = distance(&found["positionM"], &object.position_m.unwrap());
        assert!(error < TOLERANCE_M, "{}: {error} m off", object.name);
        let size = if object.height_m > 0.0 && object.object_class == pb::ObjectClass::Bottle as i32
        {
            (found["heightM"].as_f64().unwrap() - object.height_m).abs()
        } else {
            (found["widthM"].as_f64().unwrap() - object.width_m).abs()
        };
        assert!(size < TOLERANCE_M, "{}: size {size} m off", object.name);
        for point in found["featurePoints"].as_array().unwrap() {
            assert!(point["right"]["u"].as_f64().unwrap() < point["left"]["u"].as_f64().unwrap());
            assert!(point["positionM"]["z"].as_f64().unwrap() > 0.5);
        }
    }
    // The same over HTTP.
    let response: serde_json::Value = server
        .post_json(
            "/v1/reconstruct",
            &serde_json::json!({"cameraId": "bumblebee", "roi": scene_roi(&truth, 30)}),
        )
        .await;
    assert!(
        !response["objects"].as_array().unwrap().is_empty(),
        "{response}"
    );
    assert!(response.get("rightView").is_none(), "only when asked");
    // With the rectified right image the right boxes and points belong to.
    let response: serde_json::Value = server.post_json("/v1/reconstruct", &serde_json::json!({"cameraId": "bumblebee", "roi": scene_roi(&truth, 30), "returnRightView": true})).await;
    let view = &response["rightView"];
    assert_eq!(view["encoding"], "IMAGE_ENCODING_JPEG");
    assert_eq!(
        (view["width"].as_u64(), view["height"].as_u64()),
        (Some(1024), Some(768))
    );
    assert!(view["data"].as_str().unwrap().starts_with("/9j/"), "a JPEG");
    for object in response["objects"].as_array().unwrap() {
        let right = &object["rightBbox"];
        assert!(right["x"].as_u64().unwrap_or(0) + right["width"].as_u64().unwrap() <= 1024);
        assert!(right["y"].as_u64().unwrap_or(0) + right["height"].as_u64().unwrap() <= 768);
    }

    // Uploaded: the pair as files and the calibration the CLI writes, with a click.
    let folder = tempfile::tempdir().unwrap();
    let calibration = folder.path().join("calibration");
    server
        .rovis(&[
            "calibration".as_ref(),
            "bumblebee".as_ref(),
            "-o".as_ref(),
            calibration.as_os_str(),
        ])
        .await;
    let (left, right) = save_pair(&client, "bumblebee", folder.path()).await;
    let bottle = object_named(&truth, "green_bottle");
    let click = click_inside(&bottle.left_bbox.unwrap());
    let answer = server
        .rovis_json(&[
            "reconstruct".as_ref(),
            "--left".as_ref(),
            left.as_os_str(),
            "--right".as_ref(),
            right.as_os_str(),
            "--calibration".as_ref(),
            calibration.as_os_str(),
            "--click".as_ref(),
            click.as_ref(),
        ])
        .await;
    let found = &answer["objects"][0];
    assert_eq!(found["className"], "bottle", "{answer}");
    let error = distance(&found["positionM"], &bottle.position_m.unwrap());
    assert!(error < TOLERANCE_M, "uploaded: {error} m off");
    server.stop().await;
}

#[tokio::test]
async fn objects_missing_on_the_right_are_reported_and_bad_requests_refused() {
    let folder = tempfile::tempdir().unwrap();
    let server = TestServer::start(config_with(vec![
        synthetic_camera("bumblebee"),
        mono_camera(folder.path()),
    ]))
    .await;
    let client = server.client().await;
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let roi = scene_roi(&truth, 30);
    let calibration = client.get_calibration("bumblebee").await.unwrap();
    let pair = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            ..Default::default()
        })
        .await
        .unwrap();
    let image = |eye: pb::Eye| {
        pair.images
            .iter()
            .find(|image| image.eye == eye as i32)
            .unwrap()
            .image
            .clone()
    };
    let files = |extrinsics: &str| {
        vec![
            pb::CalibrationFile {
                name: "intrinsics.yml".into(),
                text: calibration.intrinsics_yml.clone(),
            },
            pb::CalibrationFile {
                name: "extrinsics.yml".into(),
                text: extrinsics.to_owned(),
            },
        ]
    };
    let uploaded = |left: Option<pb::Image>, right: Option<pb::Image>, extrinsics: &str| {
        pb::ReconstructRequest {
            source: Some(pb::reconstruct_request::Source::Uploaded(
                pb::UploadedStereoPair {
                    left,
                    right,
                    calibration: files(extrinsics),
                },
            )),
            roi: Some(roi),
            ..Default::default()
        }
    };
    // The left image twice: nothing sits at a positive disparity, so every object is unmatched.
    let same = client
        .reconstruct(uploaded(
            image(pb::Eye::Left),
            image(pb::Eye::Left),
            &calibration.extrinsics_yml,
        ))
        .await
        .unwrap();
    assert!(same.objects.is_empty(), "{same:?}");
    assert_eq!(same.unmatched.len(), 3, "{same:?}");
    assert!(
        same.unmatched
            .iter()
            .all(|object| !object.reason.is_empty())
    );

    let refused = |request: pb::ReconstructRequest| {
        let client = client.clone();
        async move { refusal(client.reconstruct(request).await.unwrap_err()) }
    };
    let invalid = |field: &str| (tonic::Code::InvalidArgument, Some(field.to_owned()));
    let broken = calibration.extrinsics_yml.replace("\nQ:", "\nQQ:");
    let (code, field, _) = refused(uploaded(
        image(pb::Eye::Left),
        image(pb::Eye::Right),
        &broken,
    ))
    .await;
    assert_eq!((code, field), invalid("uploaded.calibration.Q"));
    let (code, field, _) = refused(uploaded(
        image(pb::Eye::Left),
        None,
        &calibration.extrinsics_yml,
    ))
    .await;
    assert_eq!((code, field), invalid("uploaded.right"));
    let (code, field, _) = refused(pb::ReconstructRequest {
        source: Some(pb::reconstruct_request::Source::CameraId("recorded".into())),
        roi: Some(roi),
        ..Default::default()
    })
    .await;
    assert_eq!((code, field), invalid("camera_id"));
    let (code, field, _) = refused(pb::ReconstructRequest {
        source: Some(pb::reconstruct_request::Source::CameraId(
            "bumblebee".into(),
        )),
        ..Default::default()
    })
    .await;
    assert_eq!((code, field), invalid("roi"));
    let (code, field, _) = refused(pb::ReconstructRequest {
        roi: Some(roi),
        ..Default::default()
    })
    .await;
    assert_eq!((code, field), invalid("source"));
}
