//! Camera list, calibration, pan-tilt and ground truth.

use rovis_e2e::{TestServer, config_with, save_pair, synthetic_camera};
use rovis_proto::rovis::v1 as pb;

#[tokio::test]
async fn lists_bumblebee_with_its_properties() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    server.wait_ready().await;
    let cameras = server.client().await.list_cameras().await.unwrap().cameras;
    assert_eq!(cameras.len(), 1);
    let camera = &cameras[0];
    assert_eq!(
        (
            camera.id.as_str(),
            camera.driver.as_str(),
            camera.width,
            camera.height
        ),
        ("bumblebee", "synthetic", 1024, 768)
    );
    assert_eq!(
        camera.eyes,
        vec![pb::Eye::Left as i32, pb::Eye::Right as i32]
    );
    assert!(camera.has_pan_tilt && camera.has_calibration);
    assert_eq!(camera.frame_rate_hz, 20.0);
    let health = camera.health.clone().unwrap();
    assert_eq!(health.state, pb::CameraState::Streaming as i32);
    assert!(health.frames_captured >= 1);

    let json: serde_json::Value = server.get_json("/v1/cameras").await;
    assert_eq!(json["cameras"][0]["id"], "bumblebee");
    assert_eq!(
        json["cameras"][0]["eyes"][1], "EYE_RIGHT",
        "proto3 JSON names"
    );
    server.stop().await;
}

#[tokio::test]
async fn serves_the_exact_stereo_calibration() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let response = server
        .client()
        .await
        .get_calibration("bumblebee")
        .await
        .unwrap();
    // The same as OpenCV YAML, which reads back to the same numbers.
    let from_yaml = rovis_vision::stereo::calibration_files::from_opencv_yaml(
        &[&response.intrinsics_yml, &response.extrinsics_yml],
        None,
        "yaml",
    )
    .unwrap();
    assert_eq!((from_yaml.left.width, from_yaml.left.height), (1024, 768));
    assert_eq!(from_yaml.stereo.unwrap().translation.x, -0.12);
    let calibration = response.calibration.unwrap();
    let left = calibration.left.unwrap();
    assert_eq!(
        left.camera_matrix,
        vec![800.0, 0.0, 511.5, 0.0, 800.0, 383.5, 0.0, 0.0, 1.0]
    );
    assert_eq!(calibration.translation, vec![-0.12, 0.0, 0.0]);
    assert_eq!(calibration.projection_right[3], -800.0 * 0.12);
    assert_eq!(calibration.disparity_to_depth.len(), 16);
    assert_eq!(calibration.source, "synthetic (exact)");
    server.stop().await;
}

#[tokio::test]
async fn pan_tilt_moves_the_view_from_the_announced_frame() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let before = client.get_ground_truth("bumblebee").await.unwrap();
    let pose = client.get_pan_tilt("bumblebee").await.unwrap();
    assert_eq!(pose.pose.unwrap().tilt_deg, 15.0);
    assert_eq!(pose.limits.unwrap().max_pan_deg, 60.0);

    let moved = client.set_pan_tilt("bumblebee", 10.0, 15.0).await.unwrap();
    assert_eq!(moved.pose.unwrap().pan_deg, 10.0);
    let frame = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            eye: pb::Eye::Left as i32,
            after_sequence: moved.effective_from_sequence - 1,
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(
        frame.metadata.unwrap().pan_tilt.unwrap().pan_deg,
        10.0,
        "the frame shows the new pose"
    );
    let after = client.get_ground_truth("bumblebee").await.unwrap();
    let x = |truth: &pb::GetGroundTruthResponse| truth.objects[0].points[0].left_px.unwrap().x;
    assert!(
        x(&after) < x(&before) - 100.0,
        "panning right moves objects left in the image"
    );

    let http = reqwest::Client::new();
    let response = http
        .put(server.http("/v1/cameras/bumblebee/pan-tilt"))
        .json(&serde_json::json!({"panDeg": -5, "tiltDeg": 20}))
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), 200);
    let pose = http
        .get(server.http("/v1/cameras/bumblebee/pan-tilt"))
        .send()
        .await
        .unwrap()
        .json::<serde_json::Value>()
        .await
        .unwrap();
    assert_eq!(pose["pose"]["panDeg"], -5.0);
    server.stop().await;
}

#[tokio::test]
async fn ground_truth_is_served_over_grpc_and_http() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let truth = server
        .client()
        .await
        .get_ground_truth("bumblebee")
        .await
        .unwrap();
    let bottles: Vec<_> = truth
        .objects
        .iter()
        .filter(|object| object.object_class == pb::ObjectClass::Bottle as i32)
        .collect();
    assert_eq!(bottles.len(), 2);
    assert!(
        truth
            .objects
            .iter()
            .any(|object| object.object_class == pb::ObjectClass::Handle as i32)
    );
    for bottle in bottles {
        let position = bottle.position_m.unwrap();
        assert!(
            (0.8..1.2).contains(&position.z),
            "about a metre away: {position:?}"
        );
        assert!(bottle.height_m > 0.2);
    }
    let json: serde_json::Value = server
        .get_json("/v1/debug/cameras/bumblebee/ground-truth")
        .await;
    assert_eq!(json["objects"][0]["objectClass"], "OBJECT_CLASS_BOTTLE");
    server.stop().await;
}

#[tokio::test]
async fn debug_endpoints_can_be_switched_off() {
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.server.debug_endpoints = false;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let error = client.get_ground_truth("bumblebee").await.unwrap_err();
    assert_eq!(error.code(), Some(tonic::Code::Unimplemented), "{error}");
    let error = client
        .set_illumination("bumblebee", 15.0, 2800.0)
        .await
        .unwrap_err();
    assert_eq!(error.code(), Some(tonic::Code::Unimplemented), "{error}");
    let response = reqwest::get(server.http("/v1/debug/cameras/bumblebee/ground-truth"))
        .await
        .unwrap();
    assert_eq!(response.status(), 404);
    client.list_cameras().await.unwrap();
    server.stop().await;
}

/// The CLI writes a camera's calibration as OpenCV YAML; a recorded stereo camera configured
/// with that folder serves the same calibration; a broken file stops the config by name.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_camera_serves_the_calibration_the_cli_wrote() {
    let work = tempfile::tempdir().unwrap();
    let calibration_dir = work.path().join("calibration");
    let frames_dir = work.path().join("frames");
    std::fs::create_dir_all(&frames_dir).unwrap();
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let printed = server
        .rovis(&[
            "calibration".as_ref(),
            "bumblebee".as_ref(),
            "-o".as_ref(),
            calibration_dir.as_os_str(),
        ])
        .await;
    assert!(printed.contains("extrinsics.yml"), "{printed}");
    let intrinsics = std::fs::read_to_string(calibration_dir.join("intrinsics.yml")).unwrap();
    assert!(
        intrinsics.starts_with("%YAML:1.0\n---\nimage_width: 1024\n"),
        "{intrinsics}"
    );
    let original = client
        .get_calibration("bumblebee")
        .await
        .unwrap()
        .calibration
        .unwrap();
    save_pair(&client, "bumblebee", &frames_dir).await;
    server.stop().await;

    let recorded = |calibration: &std::path::Path| rovis_service::config::CameraConfig {
        files: Some(rovis_service::config::FilesCameraConfig {
            path: frames_dir.clone(),
        }),
        synthetic: None,
        workcell: None,
        calibration: Some(calibration.to_owned()),
        ..synthetic_camera("recorded")
    };
    let server = TestServer::start(config_with(vec![recorded(&calibration_dir)])).await;
    let served = server
        .client()
        .await
        .get_calibration("recorded")
        .await
        .unwrap()
        .calibration
        .unwrap();
    assert_eq!(served.left, original.left);
    assert_eq!(served.right, original.right);
    assert_eq!(served.translation, original.translation);
    assert_eq!(served.projection_right, original.projection_right);
    assert_eq!(served.disparity_to_depth, original.disparity_to_depth);
    server.stop().await;

    // A file without Q is refused when the config is loaded, naming the camera's key and Q.
    let broken = work.path().join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("intrinsics.yml"), &intrinsics).unwrap();
    let extrinsics = std::fs::read_to_string(calibration_dir.join("extrinsics.yml")).unwrap();
    std::fs::write(
        broken.join("extrinsics.yml"),
        extrinsics.replace("\nQ:", "\nQQ:"),
    )
    .unwrap();
    let error = config_with(vec![recorded(&broken)])
        .validate()
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("cameras[0].calibration") && error.contains("Q: is missing"),
        "{error}"
    );
    // And a synthetic camera may not be given one.
    let mut synthetic = synthetic_camera("bumblebee");
    synthetic.calibration = Some(calibration_dir.clone());
    let error = config_with(vec![synthetic])
        .validate()
        .unwrap_err()
        .to_string();
    assert!(error.contains("exactly"), "{error}");
}
