//! Containers of the World Model through the CLI, gRPC and HTTP: the synthetic fridge's label
//! found and posed against the simulation's ground truth from several head poses and lights,
//! `rovis center` bringing it to the middle of the view, containers created from real images,
//! and every refusal.

use rovis_e2e::{
    TestServer, camera_source, config_with, container_request, image_source, refusal, sample_data,
    synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;
use serde_json::Value;

/// Turns the head and waits for the first frame taken at the new pose, so that "the newest
/// frame" of the next request shows it.
async fn turn_head(client: &rovis_client::RovisClient, pan_deg: f64, tilt_deg: f64) {
    let turned = client
        .set_pan_tilt("bumblebee", pan_deg, tilt_deg)
        .await
        .unwrap();
    wait_for_frame(client, turned.effective_from_sequence).await;
}

async fn wait_for_frame(client: &rovis_client::RovisClient, sequence: u64) {
    client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            eye: pb::Eye::Left as i32,
            encoding: pb::ImageEncoding::Jpeg as i32,
            jpeg_quality: 50,
            after_sequence: sequence.saturating_sub(1),
        })
        .await
        .unwrap();
}

fn point(value: &Value) -> (f64, f64) {
    (value["x"].as_f64().unwrap(), value["y"].as_f64().unwrap())
}

fn distance(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

/// Where the container's box centre (ground truth) appears, and how far from the image centre.
fn true_centre_offset(truth: &pb::GetGroundTruthResponse) -> f64 {
    let centre = truth.containers[0]
        .r#box
        .as_ref()
        .unwrap()
        .center_m
        .unwrap();
    let (u, v) = (
        800.0 * centre.x / centre.z + 511.5,
        800.0 * centre.y / centre.z + 383.5,
    );
    distance((u, v), (511.5, 383.5))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_fridge_roi_matches_the_ground_truth_from_several_poses_and_lights() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let cases = [
        (0.0, 0.0, 570.0, 4000.0),
        (16.0, -8.0, 570.0, 4000.0),
        (-12.0, 10.0, 570.0, 4000.0),
        (6.0, 4.0, 40.0, 2800.0),
    ];
    for (pan, tilt, lux, kelvin) in cases {
        let lit = client
            .set_illumination("bumblebee", lux, kelvin)
            .await
            .unwrap();
        wait_for_frame(&client, lit.effective_from_sequence).await;
        turn_head(&client, pan, tilt).await;
        let context = format!("pan {pan}, tilt {tilt}, {lux} lx");
        let truth = client.get_ground_truth("bumblebee").await.unwrap();
        let expected = &truth.containers[0];
        assert_eq!(expected.name, "fridge");

        let answer = server
            .rovis_json(&[
                "roi",
                "--camera",
                "bumblebee",
                "--container",
                "fridge",
                "--margin",
                "0",
            ])
            .await;
        let detection = &answer["containerDetection"];
        assert_eq!(detection["posed"], true, "{context}: {answer}");
        for (corner, true_corner) in detection["markerCorners"]
            .as_array()
            .unwrap()
            .iter()
            .zip(&expected.marker_corners)
        {
            let off = distance(point(corner), (true_corner.x, true_corner.y));
            assert!(off < 1.0, "{context}: marker corner {off:.2} px off");
        }
        // The box's back face is on the label's wall; its front face is 0.85 m nearer the
        // camera, where the label's small angular error shows most.
        let corners = answer["boxCorners"].as_array().unwrap();
        assert_eq!(corners.len(), 8, "{context}");
        for (index, (corner, true_corner)) in corners.iter().zip(&expected.box_corners).enumerate()
        {
            let off = distance(point(corner), (true_corner.x, true_corner.y));
            let allowed = if index < 4 { 12.0 } else { 1.5 };
            assert!(
                off < allowed,
                "{context}: box corner {index} {off:.1} px off"
            );
        }
        // The ROI holds every object in the fridge, and its sides are near the truth's: a
        // side set by a front edge cut by the image border moves further than the edge's
        // corners (the edge crosses the border at a shallow angle).
        let roi = &answer["roi"];
        let true_roi = expected.roi.unwrap();
        let side = |name: &str| roi[name].as_i64().unwrap_or(0);
        let (left, top) = (side("x"), side("y"));
        let (right, bottom) = (left + side("width"), top + side("height"));
        let sides = [
            (left, i64::from(true_roi.x)),
            (top, i64::from(true_roi.y)),
            (right, i64::from(true_roi.x + true_roi.width)),
            (bottom, i64::from(true_roi.y + true_roi.height)),
        ];
        for (found, truth) in sides {
            assert!(
                (found - truth).abs() <= 30,
                "{context}: roi {roi} vs {true_roi:?}"
            );
        }
        for object in &truth.objects {
            let Some(bbox) = object.left_bbox else {
                continue;
            };
            assert!(
                left <= i64::from(bbox.x)
                    && top <= i64::from(bbox.y)
                    && right >= i64::from(bbox.x + bbox.width)
                    && bottom >= i64::from(bbox.y + bbox.height),
                "{context}: {} at {bbox:?} is outside the ROI {roi}",
                object.name
            );
        }
    }
}

/// The CLI's JSON lines of `rovis center`, one object per step.
async fn center_steps(server: &TestServer, extra: &[&str]) -> Vec<Value> {
    let mut arguments = vec!["--json", "center", "bumblebee", "fridge"];
    arguments.extend_from_slice(extra);
    server
        .rovis(&arguments)
        .await
        .lines()
        .map(|line| serde_json::from_str(line).expect("a JSON step per line"))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rovis_center_brings_an_off_centre_or_unseen_container_to_the_middle() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;

    // Off-centre, its label partly out of view at the top right.
    turn_head(&client, -24.0, 18.0).await;
    let before = client.get_ground_truth("bumblebee").await.unwrap();
    assert!(true_centre_offset(&before) > 250.0);
    let steps = center_steps(&server, &["--tolerance", "5"]).await;
    assert!(steps.len() <= 3, "{} steps: {steps:?}", steps.len());
    let last = steps.last().unwrap();
    assert_eq!(last["action"], "CENTERING_ACTION_CENTRED", "{last}");
    assert_eq!(last["done"], true);
    assert!(last["errorNormPx"].as_f64().unwrap() <= 5.0);
    let after = client.get_ground_truth("bumblebee").await.unwrap();
    assert!(
        true_centre_offset(&after) < 8.0,
        "{} px from the centre",
        true_centre_offset(&after)
    );
    assert!(steps[0]["found"].as_bool().unwrap());
    assert_eq!(steps[0]["action"], "CENTERING_ACTION_TURN");

    // Not in view at all: the search pattern finds it, then it is centred.
    turn_head(&client, 60.0, 40.0).await;
    let steps = center_steps(&server, &[]).await;
    assert!(!steps[0]["found"].as_bool().unwrap(), "{:?}", steps[0]);
    assert_eq!(steps[0]["action"], "CENTERING_ACTION_SEARCH");
    assert!(steps.len() <= 14, "{} steps", steps.len());
    assert_eq!(
        steps.last().unwrap()["action"],
        "CENTERING_ACTION_CENTRED",
        "{steps:?}"
    );
    let after = client.get_ground_truth("bumblebee").await.unwrap();
    assert!(true_centre_offset(&after) < 12.0);

    // A step budget too small to get there ends the loop and the CLI fails.
    turn_head(&client, 60.0, 40.0).await;
    let output = tokio::process::Command::new(rovis_e2e::binary("rovis"))
        .args([
            "--server",
            &server.grpc_url,
            "center",
            "bumblebee",
            "fridge",
        ])
        .args(["--max-steps", "1"])
        .output()
        .await
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("--max-steps"), "{stderr}");
}

/// A files camera without calibration or head that replays OpenCV's cluttered box scene.
fn box_scene_camera(folder: &std::path::Path) -> rovis_service::config::CameraConfig {
    for name in ["a.png", "b.png"] {
        std::fs::copy(sample_data().join("box_in_scene.png"), folder.join(name)).unwrap();
    }
    rovis_service::config::CameraConfig {
        files: Some(rovis_service::config::FilesCameraConfig {
            path: folder.to_owned(),
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("shelfcam")
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_container_made_from_a_real_image_is_found_listed_kept_and_deleted() {
    let data = tempfile::tempdir().unwrap();
    let frames = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![
        synthetic_camera("bumblebee"),
        box_scene_camera(frames.path()),
    ]);
    config.storage.data_dir = data.path().to_owned();
    let server = TestServer::start(config.clone()).await;
    server.wait_ready().await;
    let model = sample_data().join("box.png");
    let scene = sample_data().join("box_in_scene.png");
    let created = server
        .rovis_json(&[
            "container",
            "create",
            "cereal",
            "--image",
            model.to_str().unwrap(),
            "--size-m",
            "0.12,0.17",
            "--box-center",
            "0,0,0.03",
            "--box-size",
            "0.12,0.17,0.06",
            "--description",
            "the book on the shelf",
        ])
        .await;
    assert_eq!(created["container"]["origin"], "CONTAINER_ORIGIN_STORED");
    assert!(created["container"]["modelFeatures"].as_u64().unwrap() >= 40);

    // In an uploaded image: found where the box is, without a pose (no calibration).
    let found = server
        .rovis_json(&[
            "container",
            "detect",
            "cereal",
            "--image",
            scene.to_str().unwrap(),
        ])
        .await;
    assert_eq!(found["found"], true, "{found}");
    let corner = point(&found["detection"]["markerCorners"][0]);
    assert!(distance(corner, (119.0, 161.0)) < 4.0, "{corner:?}");
    assert_eq!(found["detection"]["posed"], false);
    assert!(
        found["poseNote"]
            .as_str()
            .unwrap()
            .contains("no calibration")
    );
    // The same scene from an uncalibrated camera: detection says why there is no pose, and an
    // ROI (which needs the pose) is refused as a precondition.
    let from_camera = server
        .rovis_json(&["container", "detect", "cereal", "--camera", "shelfcam"])
        .await;
    assert_eq!(from_camera["found"], true);
    assert!(
        from_camera["poseNote"]
            .as_str()
            .unwrap()
            .contains("camera 'shelfcam' has no calibration")
    );
    let client = server.client().await;
    let roi = pb::DefineRoiRequest {
        source: Some(camera_source("shelfcam")),
        container_name: "cereal".into(),
        ..Default::default()
    };
    let (code, _, message) = refusal(client.define_roi(roi).await.unwrap_err());
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");

    // A wrong model is not found in the scene; the CLI says why and fails.
    let wrong = sample_data().join("pic1.png");
    server
        .rovis(&[
            "container",
            "create",
            "poster",
            "--image",
            wrong.to_str().unwrap(),
            "--size-m",
            "0.3,0.2",
            "--box-center",
            "0,0,-0.1",
            "--box-size",
            "0.3,0.2,0.2",
        ])
        .await;
    let output = tokio::process::Command::new(rovis_e2e::binary("rovis"))
        .args([
            "--server",
            &server.grpc_url,
            "container",
            "detect",
            "poster",
        ])
        .args(["--image", scene.to_str().unwrap()])
        .output()
        .await
        .unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("matches"));

    // Kept across a restart, with the built-in fridge; then deleted for good.
    server.stop().await;
    let server = TestServer::start(config.clone()).await;
    let listed = server.rovis_json(&["container", "list"]).await;
    let names: Vec<&str> = listed["containers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|container| container["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["cereal", "fridge", "poster"]);
    let shown = tempfile::tempdir().unwrap();
    let model_copy = shown.path().join("model.png");
    server
        .rovis(&[
            "container",
            "show",
            "cereal",
            "-o",
            model_copy.to_str().unwrap(),
        ])
        .await;
    let decoded = rovis_e2e::decode(&std::fs::read(&model_copy).unwrap());
    assert_eq!(
        (
            opencv::prelude::MatTraitConst::cols(&decoded),
            opencv::prelude::MatTraitConst::rows(&decoded)
        ),
        (324, 223)
    );
    server.rovis(&["container", "delete", "cereal"]).await;
    server.stop().await;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let (code, _, _) = refusal(client.get_container("cereal").await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound);
}

/// The field an INVALID_ARGUMENT refusal names; fails the test on any other answer.
fn invalid_field<T: std::fmt::Debug>(result: Result<T, rovis_client::ClientError>) -> String {
    let (code, field, message) = refusal(result.unwrap_err());
    assert_eq!(code, tonic::Code::InvalidArgument, "{message}");
    field.unwrap_or_default()
}

/// A grey card with one dark rectangle: four corners, nothing SIFT can recognise it by.
fn plain_image() -> pb::FrameSource {
    use opencv::core::{CV_8UC3, Mat, Rect, Scalar, Vector};
    let mut card = Mat::new_rows_cols_with_default(300, 400, CV_8UC3, Scalar::all(128.0)).unwrap();
    opencv::imgproc::rectangle(
        &mut card,
        Rect::new(100, 100, 200, 100),
        Scalar::all(20.0),
        -1,
        opencv::imgproc::LINE_8,
        0,
    )
    .unwrap();
    let mut png = Vector::<u8>::new();
    opencv::imgcodecs::imencode(".png", &card, &mut png, &Vector::new()).unwrap();
    image_source(pb::Image {
        encoding: pb::ImageEncoding::Png as i32,
        data: png.iter().collect(),
        ..Default::default()
    })
}

fn uploaded(path: &str) -> pb::FrameSource {
    image_source(pb::Image {
        encoding: pb::ImageEncoding::Png as i32,
        data: std::fs::read(sample_data().join(path)).unwrap(),
        ..Default::default()
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_container_requests_are_refused_precisely_and_change_nothing() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let code_of = |error| refusal(error);

    // Unknown names.
    let detect = pb::DetectContainerRequest {
        source: Some(camera_source("bumblebee")),
        container: "garage".into(),
        ..Default::default()
    };
    let (code, _, message) = code_of(client.detect_container(detect).await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound);
    assert!(message.contains("known containers: fridge"), "{message}");
    let roi = pb::DefineRoiRequest {
        source: Some(camera_source("bumblebee")),
        container_name: "garage".into(),
        ..Default::default()
    };
    assert_eq!(
        code_of(client.define_roi(roi).await.unwrap_err()).0,
        tonic::Code::NotFound
    );
    let center = |container: &str, tolerance_px: f64, max_steps: u32| pb::CenterContainerRequest {
        camera_id: "bumblebee".into(),
        container: container.into(),
        tolerance_px,
        max_steps,
    };
    let (code, _, _) = code_of(
        client
            .center_container(center("garage", 0.0, 0))
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::NotFound);
    assert_eq!(
        invalid_field(client.center_container(center("fridge", -1.0, 0)).await),
        "tolerance_px"
    );
    assert_eq!(
        invalid_field(client.center_container(center("fridge", 0.0, 500)).await),
        "max_steps"
    );

    // An ROI from a container needs a camera, and only one way of giving the ROI.
    let from_upload = pb::DefineRoiRequest {
        source: Some(uploaded("box_in_scene.png")),
        container_name: "fridge".into(),
        ..Default::default()
    };
    assert_eq!(
        invalid_field(client.define_roi(from_upload).await),
        "source"
    );
    let both = pb::DefineRoiRequest {
        source: Some(camera_source("bumblebee")),
        container_name: "fridge".into(),
        click: Some(pb::Point2 { x: 10.0, y: 10.0 }),
        ..Default::default()
    };
    assert_eq!(
        invalid_field(client.define_roi(both).await),
        "container_name"
    );

    // Creation: unsafe names, a model without texture, a region outside the image, a missing
    // box, a taken name; then the built-in container cannot be deleted.
    for name in ["../etc", "Fridge", "", "a b"] {
        assert_eq!(
            invalid_field(
                client
                    .create_container(container_request(name, uploaded("box.png")))
                    .await
            ),
            "name"
        );
    }
    let plain = container_request("plain", plain_image());
    let (code, field, message) = code_of(client.create_container(plain).await.unwrap_err());
    assert_eq!(code, tonic::Code::InvalidArgument, "{message}");
    assert_eq!(field.as_deref(), Some("source"));
    assert!(message.contains("at least 40 are needed"), "{message}");
    let outside = pb::CreateContainerRequest {
        region: Some(pb::Rect {
            x: 300,
            y: 200,
            width: 100,
            height: 100,
        }),
        ..container_request("outside", uploaded("box.png"))
    };
    assert_eq!(
        invalid_field(client.create_container(outside).await),
        "region"
    );
    let no_box = pb::CreateContainerRequest {
        r#box: None,
        ..container_request("nobox", uploaded("box.png"))
    };
    assert_eq!(invalid_field(client.create_container(no_box).await), "box");
    let flat_marker = pb::CreateContainerRequest {
        marker_width_m: 0.0,
        ..container_request("flat", uploaded("box.png"))
    };
    assert_eq!(
        invalid_field(client.create_container(flat_marker).await),
        "marker_width_m"
    );
    let (code, _, _) = code_of(
        client
            .create_container(container_request("fridge", uploaded("box.png")))
            .await
            .unwrap_err(),
    );
    assert_eq!(code, tonic::Code::AlreadyExists);
    let (code, _, message) = code_of(client.delete_container("fridge").await.unwrap_err());
    assert_eq!(code, tonic::Code::FailedPrecondition);
    assert!(message.contains("built into rovisd"), "{message}");
    let listed = client.list_containers().await.unwrap();
    assert_eq!(listed.containers.len(), 1, "nothing was created");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn containers_over_http() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    server.wait_ready().await;
    let http = reqwest::Client::new();
    let listed = server.get_json("/v1/containers").await;
    assert_eq!(listed["containers"][0]["name"], "fridge");
    assert!(listed["containers"][0]["modelFeatures"].as_u64().unwrap() >= 40);
    let model = http
        .get(server.http("/v1/containers/fridge/model.png"))
        .send()
        .await
        .unwrap();
    assert_eq!(model.headers()["content-type"], "image/png");
    let image = rovis_e2e::decode(&model.bytes().await.unwrap());
    assert_eq!(opencv::prelude::MatTraitConst::cols(&image), 600);

    let detected: Value = server
        .post_json(
            "/v1/containers/fridge/detect",
            &serde_json::json!({
                "source": {"camera": {"cameraId": "bumblebee"}},
                "returnOverlay": true
            }),
        )
        .await;
    assert_eq!(detected["found"], true, "{detected}");
    assert_eq!(detected["detection"]["posed"], true);
    assert!(!detected["overlay"]["data"].as_str().unwrap().is_empty());

    let roi: Value = server
        .post_json(
            "/v1/roi",
            &serde_json::json!({
                "source": {"camera": {"cameraId": "bumblebee"}},
                "containerName": "fridge"
            }),
        )
        .await;
    assert_eq!(roi["containerDetection"]["container"], "fridge", "{roi}");

    let deleted = http
        .delete(server.http("/v1/containers/fridge"))
        .send()
        .await
        .unwrap();
    assert_eq!(deleted.status(), 409);
    let unknown = http
        .get(server.http("/v1/containers/garage"))
        .send()
        .await
        .unwrap();
    assert_eq!(unknown.status(), 404);
    let body: Value = unknown.json().await.unwrap();
    assert_eq!(body["code"], "NOT_FOUND");
}
