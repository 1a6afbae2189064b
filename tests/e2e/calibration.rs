//! Calibrate: OpenCV's real chessboard pairs through the CLI (from an image list and captured
//! from a recorded camera), the result stored for the camera and kept across restarts.

use futures::StreamExt;
use opencv::core::VectorToVec;
use rovis_e2e::{
    TestServer, config_with, copy_chessboard_pairs, refusal, sample_data, synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;
use rovis_service::config::{CameraConfig, FilesCameraConfig};

/// The 13 sample pairs, copied into `folder` for a files camera.
fn recorded_chessboards(folder: &std::path::Path) -> CameraConfig {
    copy_chessboard_pairs(folder);
    CameraConfig {
        files: Some(FilesCameraConfig {
            path: folder.to_owned(),
        }),
        synthetic: None,
        workcell: None,
        ..synthetic_camera("recorded")
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_sample_pairs_calibrate_under_a_pixel_through_the_cli() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let output = tempfile::tempdir().unwrap();
    let list = sample_data().join("stereo_calib.xml");
    let answer = server
        .rovis_json(&[
            "calibrate".as_ref(),
            "--pattern=9x6".as_ref(),
            "--square=0.025".as_ref(),
            "--list".as_ref(),
            list.as_os_str(),
            "-o".as_ref(),
            output.path().as_os_str(),
        ])
        .await;
    let verdicts = answer["pairs"].as_array().unwrap();
    assert_eq!(verdicts.len(), 13);
    assert!(
        verdicts.iter().all(|verdict| verdict["accepted"] == true),
        "{answer}"
    );
    let result = &answer["result"];
    assert_eq!(result["pairsUsed"], 13);
    for key in ["rmsPx", "epipolarErrorPx", "rectifiedRowErrorPx"] {
        let value = result[key].as_f64().unwrap();
        assert!(value > 0.0 && value < 1.0, "{key} = {value}");
    }
    assert_eq!(result["stored"], false);
    let written = std::fs::read_to_string(output.path().join("extrinsics.yml")).unwrap();
    assert!(written.contains("P2: !!opencv-matrix"), "{written}");
    // Human-readable, from a folder paired by name.
    let text = server
        .rovis(&[
            "calibrate".as_ref(),
            "--pattern=9x6".as_ref(),
            "--square=0.025".as_ref(),
            "--images".as_ref(),
            sample_data().as_os_str(),
        ])
        .await;
    assert!(text.contains("13 of 13 pairs used"), "{text}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_camera_calibrated_from_its_own_frames_keeps_the_result_across_restarts() {
    let folder = tempfile::tempdir().unwrap();
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![recorded_chessboards(folder.path())]);
    config.storage.data_dir = data.path().to_owned();
    let server = TestServer::start(config.clone()).await;
    let client = server.client().await;
    server.wait_ready().await;
    let (code, _, _) = refusal(client.get_calibration("recorded").await.unwrap_err());
    assert_eq!(code, tonic::Code::FailedPrecondition);
    let text = server
        .rovis(&[
            "calibrate",
            "--pattern=9x6",
            "--square=0.025",
            "--camera=recorded",
            "--pairs=8",
            "--interval-ms=1",
        ])
        .await;
    assert!(
        text.contains("stored as the camera's calibration"),
        "{text}"
    );
    let calibration = client
        .get_calibration("recorded")
        .await
        .unwrap()
        .calibration
        .unwrap();
    // Which 8 of the 13 sample pairs are captured depends on where the looping camera is when
    // calibration starts and on how many frames pass while each pair is examined: a full run
    // once stored 1.12 px (epipolar 0.44 px, rectified rows 0.07 px) from such a subset. All 13
    // stay under a pixel (the test above); any 8 under a pixel and a half.
    assert!(
        calibration.rms_reprojection_error_px > 0.0 && calibration.rms_reprojection_error_px < 1.5,
        "rms {} px from: {text}",
        calibration.rms_reprojection_error_px
    );
    assert!(
        calibration.source.contains("Calibrate RPC"),
        "{}",
        calibration.source
    );
    server.stop().await;

    let server = TestServer::start(config).await;
    let kept = server
        .client()
        .await
        .get_calibration("recorded")
        .await
        .unwrap()
        .calibration
        .unwrap();
    assert_eq!(kept.projection_right, calibration.projection_right);
    assert!(kept.source.contains("stored"), "{}", kept.source);
    server.stop().await;
}

#[tokio::test]
async fn bad_calibration_requests_are_refused_precisely() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let pattern = Some(pb::ChessboardPattern {
        columns: 9,
        rows: 6,
        square_m: 0.025,
    });
    let jpeg = |name: &str| pb::Image {
        encoding: pb::ImageEncoding::Jpeg as i32,
        width: 0,
        height: 0,
        data: std::fs::read(sample_data().join(name)).unwrap(),
    };
    let pair = |left: &str, right: &str| pb::StereoImagePair {
        name: left.into(),
        left: Some(jpeg(left)),
        right: Some(jpeg(right)),
    };
    let refused = |request: pb::CalibrateRequest| {
        let client = client.clone();
        async move { refusal(client.calibrate(request).await.unwrap_err()) }
    };
    let (code, _, message) = refused(pb::CalibrateRequest {
        pattern,
        capture_pairs: 3,
        camera_id: "bumblebee".into(),
        ..Default::default()
    })
    .await;
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    let (code, field, _) = refused(pb::CalibrateRequest {
        pattern: Some(pb::ChessboardPattern {
            columns: 0,
            rows: 6,
            square_m: 0.025,
        }),
        pairs: vec![pair("left01.jpg", "right01.jpg")],
        ..Default::default()
    })
    .await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("pattern.columns"))
    );
    // Different sizes in one pair: the photo and OpenCV's 3-channel detect_blob picture.
    let (code, field, _) = refused(pb::CalibrateRequest {
        pattern,
        pairs: vec![pb::StereoImagePair {
            name: "odd".into(),
            left: Some(jpeg("left01.jpg")),
            right: Some(pb::Image {
                encoding: pb::ImageEncoding::Png as i32,
                width: 0,
                height: 0,
                data: std::fs::read(sample_data().join("detect_blob.png")).unwrap(),
            }),
        }],
        ..Default::default()
    })
    .await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("pairs[0].right"))
    );
    let (code, field, _) = refused(pb::CalibrateRequest {
        pattern,
        ..Default::default()
    })
    .await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("pairs"))
    );
    // Two pairs, too few even if the (transposed) pattern were found: the stream reports each
    // pair, then that too few are usable.
    let mut stream = client
        .calibrate(pb::CalibrateRequest {
            pattern: Some(pb::ChessboardPattern {
                columns: 6,
                rows: 9,
                square_m: 0.025,
            }),
            pairs: vec![
                pair("left01.jpg", "right01.jpg"),
                pair("left02.jpg", "right02.jpg"),
            ],
            ..Default::default()
        })
        .await
        .unwrap();
    let mut verdicts = 0;
    let mut failure = None;
    while let Some(event) = stream.next().await {
        match event {
            Ok(event) => {
                let Some(pb::calibrate_response::Event::Pair(verdict)) = event.event else {
                    panic!("no result expected: {event:?}");
                };
                verdicts += 1;
                assert_eq!(verdict.total, 2);
                if !verdict.accepted {
                    assert!(verdict.reason.contains("6x9"), "{verdict:?}");
                }
            }
            Err(status) => failure = Some(status),
        }
    }
    assert_eq!(verdicts, 2);
    let failure = failure.expect("the stream ends with an error");
    assert_eq!(
        failure.code(),
        tonic::Code::FailedPrecondition,
        "{failure:?}"
    );
    assert!(
        failure.message().contains("at least 3"),
        "{}",
        failure.message()
    );
}

/// A rendered view as an upload.
fn png(image: &opencv::core::Mat) -> pb::Image {
    let mut png = opencv::core::Vector::<u8>::new();
    opencv::imgcodecs::imencode(".png", image, &mut png, &opencv::core::Vector::new()).unwrap();
    pb::Image {
        data: png.to_vec(),
        encoding: pb::ImageEncoding::Png as i32,
        ..Default::default()
    }
}

/// The simulator's views of a board from an arm-carried Bumblebee eye (the synthetic camera's
/// own intrinsics), rendered and PNG-encoded, each with the robot's pose as reported.
fn hand_eye_samples(rig: &rovis_sim::hand_eye::HandEyeRig, seed: u64) -> Vec<pb::HandEyeSample> {
    rig.views(15, seed)
        .unwrap()
        .iter()
        .enumerate()
        .map(|(index, view)| {
            let image = rig
                .render(&view.camera_t_board, 2.0, seed + index as u64)
                .unwrap();
            pb::HandEyeSample {
                base_t_flange: Some(transform_message(&view.sample.base_t_flange)),
                image: Some(png(&image)),
                name: format!("pose {}", index + 1),
            }
        })
        .collect()
}

fn transform_message(pose: &nalgebra::Isometry3<f64>) -> pb::Transform {
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion());
    pb::Transform {
        translation: Some(pb::Point3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        rotation: Some(pb::Quaternion {
            w: q.w,
            x: q.i,
            y: q.j,
            z: q.k,
        }),
    }
}

pub(crate) fn isometry(transform: &pb::Transform) -> nalgebra::Isometry3<f64> {
    let (t, q) = (transform.translation.unwrap(), transform.rotation.unwrap());
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

/// The 9x6 board of 25 mm squares the simulator's calibration rigs render.
const BOARD: pb::ChessboardPattern = pb::ChessboardPattern {
    columns: 9,
    rows: 6,
    square_m: 0.025,
};

fn hand_eye_request(samples: Vec<pb::HandEyeSample>) -> pb::CalibrateHandEyeRequest {
    pb::CalibrateHandEyeRequest {
        camera_id: "bumblebee".into(),
        mount: pb::HandEyeMount::EyeInHand as i32,
        pattern: Some(BOARD),
        samples,
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hand_eye_from_uploaded_views_finds_an_arm_carried_camera_within_a_millimetre() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let rig = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeInHand,
        Vec::new(),
    );
    let events: Vec<pb::CalibrateHandEyeResponse> = client
        .calibrate_hand_eye(hand_eye_request(hand_eye_samples(&rig, 31)))
        .await
        .unwrap()
        .map(|event| event.unwrap())
        .collect()
        .await;
    assert_eq!(events.len(), 16);
    for (index, event) in events[..15].iter().enumerate() {
        let Some(pb::calibrate_hand_eye_response::Event::Sample(sample)) = &event.event else {
            panic!("{event:?}");
        };
        assert_eq!(
            (sample.index, sample.total, sample.found),
            (index as u32 + 1, 15, true)
        );
        assert_eq!(sample.name, format!("pose {}", index + 1));
    }
    let Some(pb::calibrate_hand_eye_response::Event::Result(result)) = &events[15].event else {
        panic!("{:?}", events[15]);
    };
    assert_eq!(
        (result.parent_frame.as_str(), result.child_frame.as_str()),
        ("flange", "bumblebee_optical")
    );
    let transform = result.transform.unwrap();
    let (t, q) = (transform.translation.unwrap(), transform.rotation.unwrap());
    let (mm, deg) = rig.error_of(&isometry(&transform));
    assert!(mm < 1.0 && deg < 0.1, "{mm} mm, {deg}°: {result:?}");
    assert!(
        result.sigma_translation_mm > 0.0 && result.sigma_translation_mm < 1.0,
        "{result:?}"
    );
    assert_eq!(result.covariance.len(), 36);
    assert_eq!(result.sample_rms_px.len(), 15);
    assert!(result.rms_px < 0.6, "{result:?}");
    // The ROS form carries the same numbers: x y z qx qy qz qw parent child.
    let ros: Vec<&str> = result.ros_static_transform.split(' ').collect();
    let numbers: Vec<f64> = ros[..7]
        .iter()
        .map(|value| value.parse().unwrap())
        .collect();
    for (got, want) in numbers.iter().zip([t.x, t.y, t.z, q.x, q.y, q.z, q.w]) {
        assert!((got - want).abs() < 1e-8, "{ros:?}");
    }
    assert_eq!(&ros[7..], &["flange", "bumblebee_optical"]);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_hand_eye_requests_are_refused_naming_the_sample() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let rig = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeInHand,
        Vec::new(),
    );
    let samples = hand_eye_samples(&rig, 41);
    let refused = |request: pb::CalibrateHandEyeRequest| {
        let client = client.clone();
        async move {
            match client.calibrate_hand_eye(request).await {
                Err(error) => refusal(error),
                Ok(stream) => {
                    let last = stream.collect::<Vec<_>>().await.pop().unwrap();
                    refusal(rovis_client::ClientError::from(last.unwrap_err()))
                }
            }
        }
    };
    // A quaternion that is not a rotation.
    let mut bad = samples.clone();
    bad[4]
        .base_t_flange
        .as_mut()
        .unwrap()
        .rotation
        .as_mut()
        .unwrap()
        .w *= 1.01;
    let (code, field, message) = refused(hand_eye_request(bad)).await;
    assert_eq!(code, tonic::Code::InvalidArgument, "{message}");
    assert_eq!(
        field.as_deref(),
        Some("samples[4].base_t_flange.rotation"),
        "{message}"
    );
    // Millimetres for metres.
    let mut bad = samples.clone();
    let translation = bad[2]
        .base_t_flange
        .as_mut()
        .unwrap()
        .translation
        .as_mut()
        .unwrap();
    translation.x *= 1000.0;
    translation.y *= 1000.0;
    translation.z *= 1000.0;
    let (_, field, message) = refused(hand_eye_request(bad)).await;
    assert_eq!(
        field.as_deref(),
        Some("samples[2].base_t_flange"),
        "{message}"
    );
    assert!(message.contains("millimetres"), "{message}");
    // A view without the board: named after its verdict.
    let mut bad = samples.clone();
    let blank = opencv::core::Mat::new_rows_cols_with_default(
        768,
        1024,
        opencv::core::CV_8UC1,
        opencv::core::Scalar::all(128.0),
    )
    .unwrap();
    let mut png = opencv::core::Vector::<u8>::new();
    opencv::imgcodecs::imencode(".png", &blank, &mut png, &opencv::core::Vector::new()).unwrap();
    bad[6].image.as_mut().unwrap().data = png.to_vec();
    let (_, field, message) = refused(hand_eye_request(bad)).await;
    assert_eq!(field.as_deref(), Some("samples[6].image"), "{message}");
    assert!(message.contains("no 9x6 chessboard found"), "{message}");
    // Too few: refused before any solve.
    let (_, field, message) = refused(hand_eye_request(samples[..4].to_vec())).await;
    assert_eq!(field.as_deref(), Some("samples"), "{message}");
    assert!(message.contains("4 samples, at least 5"), "{message}");
    // No mount.
    let mut request = hand_eye_request(samples.clone());
    request.mount = 0;
    let (code, field, _) = refused(request).await;
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("mount"))
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn rovis_hand_eye_reads_a_folder_of_views_and_poses_and_keeps_the_mount_across_restarts() {
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    let server = TestServer::start(config.clone()).await;
    let client = server.client().await;
    // No mount before a calibration stores one.
    assert!(
        client
            .get_calibration("bumblebee")
            .await
            .unwrap()
            .hand_eye
            .is_none()
    );
    let rig = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeInHand,
        Vec::new(),
    );
    let folder = tempfile::tempdir().unwrap();
    // Columns in another order than the documented one: the header names them.
    let mut csv = String::from("qw,qx,qy,qz,x,y,z,image\n");
    for (index, sample) in hand_eye_samples(&rig, 51).iter().enumerate() {
        let name = format!("view{index:02}.png");
        std::fs::write(
            folder.path().join(&name),
            &sample.image.as_ref().unwrap().data,
        )
        .unwrap();
        let pose = sample.base_t_flange.unwrap();
        let (t, q) = (pose.translation.unwrap(), pose.rotation.unwrap());
        csv += &format!(
            "{},{},{},{},{},{},{},{name}\n",
            q.w, q.x, q.y, q.z, t.x, t.y, t.z
        );
    }
    std::fs::write(folder.path().join("poses.csv"), csv).unwrap();
    let yaml = folder.path().join("hand_eye.yaml");
    let arguments = || {
        let mut arguments: Vec<std::ffi::OsString> = [
            "hand-eye",
            "--camera=bumblebee",
            "--mount=eye-in-hand",
            "--pattern=9x6",
            "--square=0.025",
            "--samples",
        ]
        .iter()
        .map(Into::into)
        .collect();
        arguments.push(folder.path().into());
        arguments.extend(["-o".into(), yaml.clone().into_os_string()]);
        arguments
    };
    let answer = server.rovis_json(&arguments()).await;
    assert_eq!(answer["samples"].as_array().unwrap().len(), 15, "{answer}");
    let translation = &answer["result"]["transform"]["translation"];
    let estimate = nalgebra::Vector3::new(
        translation["x"].as_f64().unwrap(),
        translation["y"].as_f64().unwrap(),
        translation["z"].as_f64().unwrap(),
    );
    let mm = (estimate - rig.truth.translation.vector).norm() * 1e3;
    assert!(mm < 1.0, "{mm} mm: {answer}");
    let written = std::fs::read_to_string(&yaml).unwrap();
    assert!(
        written.contains("parent_frame: flange\nchild_frame: bumblebee_optical\n"),
        "{written}"
    );
    assert_eq!(answer["result"]["stored"], false, "{answer}");
    let mut storing = arguments();
    storing.push("--store".into());
    let text = server.rovis(&storing).await;
    assert!(
        text.contains("flange_T_bumblebee_optical: translation ("),
        "{text}"
    );
    assert!(text.contains("ROS: static_transform_publisher "), "{text}");
    assert!(text.contains("stored as the camera's mount"), "{text}");
    let stored = client
        .get_calibration("bumblebee")
        .await
        .unwrap()
        .hand_eye
        .unwrap();
    assert_eq!(stored.ros_yaml, std::fs::read_to_string(&yaml).unwrap());
    let audit = client.list_audit_records(0, 100).await.unwrap();
    assert!(
        audit
            .records
            .iter()
            .any(|record| record.operation == "CalibrateHandEye"),
        "{audit:?}"
    );
    server.stop().await;
    // Read back from the database's YAML at start: the same transform to the digit.
    let server = TestServer::start(config).await;
    let kept = server
        .client()
        .await
        .get_calibration("bumblebee")
        .await
        .unwrap()
        .hand_eye
        .unwrap();
    assert_eq!(kept.ros_static_transform, stored.ros_static_transform);
    assert_eq!((kept.parent_frame.as_str(), kept.stored), ("flange", true));
    for (kept, stored) in kept.covariance.iter().zip(&stored.covariance) {
        assert!(
            (kept - stored).abs() <= 1e-12 * stored.abs().max(1e-30),
            "{kept} {stored}"
        );
    }
    server.stop().await;
}

/// Runs a hand-eye calibration of the Bumblebee from `rig`'s views and keeps it as its mount.
async fn store_mount(
    client: &rovis_client::RovisClient,
    rig: &rovis_sim::hand_eye::HandEyeRig,
    seed: u64,
    head_pose: Option<pb::PanTiltPose>,
) {
    let mut request = hand_eye_request(hand_eye_samples(rig, seed));
    request.head_pose = head_pose;
    request.mount = match rig.mount {
        rovis_vision::hand_eye::Mount::EyeInHand => pb::HandEyeMount::EyeInHand,
        rovis_vision::hand_eye::Mount::EyeToHand => pb::HandEyeMount::EyeToHand,
    } as i32;
    request.store = true;
    let events: Vec<pb::CalibrateHandEyeResponse> = client
        .calibrate_hand_eye(request)
        .await
        .unwrap()
        .map(|event| event.unwrap())
        .collect()
        .await;
    let Some(pb::calibrate_hand_eye_response::Event::Result(result)) =
        &events.last().unwrap().event
    else {
        panic!("{events:?}");
    };
    assert!(result.stored, "{result:?}");
}

pub(crate) fn matrix3(values: &[f64]) -> nalgebra::Matrix3<f64> {
    assert_eq!(values.len(), 9, "a 3x3 covariance");
    nalgebra::Matrix3::from_row_slice(values)
}

/// An arm camera's 3D answer in the robot's base frame: its stored mount times the robot's
/// pose at capture places each of the scene's objects where the true mount times the same pose
/// puts its true position, within millimetres; the covariance there holds the mount's and the
/// robot's uncertainty on top of the stereo's. Without the pose the answer says it is needed;
/// a camera beside the robot on a pan-tilt head says why it has no base frame, and refuses a
/// robot pose it would not use.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_arm_camera_with_a_stored_mount_answers_in_the_base_frame() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let roi = rovis_e2e::scene_roi(&truth, 30);
    let request = |robot_pose: Option<pb::RobotPose>| pb::ReconstructRequest {
        source: Some(pb::reconstruct_request::Source::CameraId(
            "bumblebee".into(),
        )),
        roi: Some(roi),
        robot_pose,
        ..Default::default()
    };
    let unmounted = client.reconstruct(request(None)).await.unwrap();
    assert_eq!(unmounted.camera_frame, "bumblebee_optical");
    assert!(unmounted.base_t_camera.is_none());
    assert!(
        unmounted
            .base_frame_unavailable
            .contains("no hand-eye mount"),
        "{unmounted:?}"
    );

    let rig = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeInHand,
        Vec::new(),
    );
    store_mount(&client, &rig, 41, None).await;
    let without_pose = client.reconstruct(request(None)).await.unwrap();
    assert!(without_pose.base_t_camera.is_none());
    assert!(
        without_pose
            .base_frame_unavailable
            .contains("give robot_pose"),
        "{without_pose:?}"
    );

    let base_t_flange = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(0.42, -0.31, 0.88),
        nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
    );
    let pose = pb::RobotPose {
        base_t_flange: Some(transform_message(&base_t_flange)),
        ..Default::default()
    };
    let answer = client.reconstruct(request(Some(pose))).await.unwrap();
    let used = answer.base_t_camera.clone().expect("base_t_camera");
    assert_eq!(
        (used.parent_frame.as_str(), used.child_frame.as_str()),
        ("base", "bumblebee_optical")
    );
    assert_eq!(used.covariance.len(), 36);
    let base_t_camera = isometry(used.transform.as_ref().unwrap());
    assert_eq!(answer.objects.len(), truth.objects.len(), "{answer:?}");
    for object in &truth.objects {
        let true_camera = object.position_m.unwrap();
        let true_camera = nalgebra::Point3::new(true_camera.x, true_camera.y, true_camera.z);
        let point = |p: &pb::Point3| nalgebra::Point3::new(p.x, p.y, p.z);
        let found = answer
            .objects
            .iter()
            .min_by(|a, b| {
                let distance = |o: &pb::ReconstructedObject| {
                    (point(o.position_m.as_ref().unwrap()) - true_camera).norm()
                };
                distance(a).total_cmp(&distance(b))
            })
            .unwrap();
        let base = point(found.base_position_m.as_ref().expect("base_position_m"));
        let expected = base_t_flange * rig.truth * true_camera;
        let error = (base - expected).norm();
        assert!(
            error < 0.005,
            "{}: {:.2} mm off in the base frame",
            object.name,
            error * 1e3
        );
        // The answer's own transform maps the camera-frame position to the base one.
        let mapped = base_t_camera * point(found.position_m.as_ref().unwrap());
        assert!((mapped - base).norm() < 1e-9);
        let camera = matrix3(&found.covariance);
        assert!((camera[(2, 2)] - found.depth_sigma_m.powi(2)).abs() < 1e-15);
        let base_covariance = matrix3(&found.base_covariance);
        let rotation = base_t_camera.rotation.to_rotation_matrix().into_inner();
        let added = base_covariance - rotation * camera * rotation.transpose();
        let eigenvalues = added.symmetric_eigen().eigenvalues;
        assert!(
            eigenvalues.iter().all(|value| *value > 0.0),
            "the mount and the robot add uncertainty in every direction: {eigenvalues}"
        );
        for feature in &found.feature_points {
            assert_eq!(feature.covariance.len(), 9);
            let mapped = base_t_camera * point(feature.position_m.as_ref().unwrap());
            assert!((mapped - point(feature.base_position_m.as_ref().unwrap())).norm() < 1e-9);
        }
    }

    // Bad poses change nothing and name their field.
    let invalid = |field: &str| (tonic::Code::InvalidArgument, Some(field.to_owned()));
    let mut unnormalised = pose;
    unnormalised
        .base_t_flange
        .as_mut()
        .unwrap()
        .rotation
        .as_mut()
        .unwrap()
        .w *= 2.0;
    let (code, field, _) = refusal(
        client
            .reconstruct(request(Some(unnormalised)))
            .await
            .unwrap_err(),
    );
    assert_eq!((code, field), invalid("robot_pose.base_t_flange.rotation"));
    let mut millimetres = pose;
    millimetres
        .base_t_flange
        .as_mut()
        .unwrap()
        .translation
        .as_mut()
        .unwrap()
        .x = 420.0;
    let (code, field, message) = refusal(
        client
            .reconstruct(request(Some(millimetres)))
            .await
            .unwrap_err(),
    );
    assert_eq!(
        (code, field),
        invalid("robot_pose.base_t_flange"),
        "{message}"
    );
    let (code, field, _) = refusal(
        client
            .reconstruct(request(Some(pb::RobotPose {
                sigma_mm: -1.0,
                ..pose
            })))
            .await
            .unwrap_err(),
    );
    assert_eq!((code, field), invalid("robot_pose.sigma_mm"));

    // Beside the robot on a pan-tilt head: the stored transform holds at the head's pose during
    // calibration; without the head's chain there is no base frame. A robot pose it would not
    // use is refused.
    let beside = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeToHand,
        Vec::new(),
    );
    store_mount(&client, &beside, 43, Some(pb::PanTiltPose::default())).await;
    let on_head = client.reconstruct(request(None)).await.unwrap();
    assert!(on_head.base_t_camera.is_none());
    assert!(
        on_head
            .base_frame_unavailable
            .contains("axes are not calibrated"),
        "{on_head:?}"
    );
    let (code, field, message) =
        refusal(client.reconstruct(request(Some(pose))).await.unwrap_err());
    assert_eq!((code, field), invalid("robot_pose"), "{message}");
}

/// The rig's rendered views of its board for CalibratePanTilt, each at its head pose.
pub(crate) fn pan_tilt_samples(
    rig: &rovis_sim::pan_tilt::PanTiltRig,
    count: usize,
    seed: u64,
) -> Vec<pb::PanTiltSample> {
    rig.views(count, seed)
        .unwrap()
        .iter()
        .enumerate()
        .map(|(index, view)| {
            let image = rig.render(view, 2.0, seed + index as u64).unwrap();
            pb::PanTiltSample {
                pose: Some(pb::PanTiltPose {
                    pan_deg: view.sample.pose.pan_deg,
                    tilt_deg: view.sample.pose.tilt_deg,
                }),
                image: Some(png(&image)),
                name: format!("view {}", index + 1),
            }
        })
        .collect()
}

/// The synthetic camera's mount beside the robot, calibrated and stored from rendered views
/// at the head's present pose (the rig's truth is the mount there): that pose and the rig.
pub(crate) async fn mount_beside_the_robot(
    client: &rovis_client::RovisClient,
    seed: u64,
) -> (pb::PanTiltPose, rovis_sim::hand_eye::HandEyeRig) {
    let at = client
        .get_pan_tilt("bumblebee")
        .await
        .unwrap()
        .pose
        .unwrap();
    let beside = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeToHand,
        Vec::new(),
    );
    store_mount(client, &beside, seed, Some(at)).await;
    (at, beside)
}

/// Turns the synthetic camera's head, and waits until its newest pair is one taken at the
/// new pose.
pub(crate) async fn turn_head(
    client: &rovis_client::RovisClient,
    pan_deg: f64,
    tilt_deg: f64,
) -> pb::SetPanTiltResponse {
    let set = client
        .set_pan_tilt("bumblebee", pan_deg, tilt_deg)
        .await
        .unwrap();
    client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            eye: pb::Eye::Right as i32,
            after_sequence: set.effective_from_sequence - 1,
            ..Default::default()
        })
        .await
        .unwrap();
    set
}

/// The chain a result's axes describe.
fn chain_of(result: &pb::PanTiltResult) -> rovis_vision::pan_tilt::chain::PanTiltChain {
    let axis = |axis: &pb::HeadAxis| {
        let (d, p) = (axis.direction.unwrap(), axis.point_m.unwrap());
        rovis_vision::pan_tilt::chain::Axis::new(
            nalgebra::Vector3::new(d.x, d.y, d.z),
            nalgebra::Vector3::new(p.x, p.y, p.z),
        )
    };
    rovis_vision::pan_tilt::chain::PanTiltChain {
        pan: axis(result.pan_axis.as_ref().unwrap()),
        tilt: axis(result.tilt_axis.as_ref().unwrap()),
    }
}

pub(crate) fn pan_tilt_request(samples: Vec<pb::PanTiltSample>) -> pb::CalibratePanTiltRequest {
    pb::CalibratePanTiltRequest {
        camera_id: "bumblebee".into(),
        pattern: Some(BOARD),
        samples,
        ..Default::default()
    }
}

/// CalibratePanTilt from views of a board at head poses finds the simulated FRIEND head's
/// off-centre axes within millimetres over its whole range and keeps them across a restart;
/// a camera beside the robot calibrated at one head pose then answers in the base frame at
/// any other, its base_T_camera carried there by the chain.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_calibrated_head_carries_the_base_frame_to_every_head_pose() {
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    let server = TestServer::start(config.clone()).await;
    let client = server.client().await;
    let rig = rovis_sim::pan_tilt::PanTiltRig::standard();
    let events: Vec<pb::CalibratePanTiltResponse> = client
        .calibrate_pan_tilt(pb::CalibratePanTiltRequest {
            store: true,
            ..pan_tilt_request(pan_tilt_samples(&rig, 12, 21))
        })
        .await
        .unwrap()
        .map(|event| event.unwrap())
        .collect()
        .await;
    assert_eq!(events.len(), 13);
    let Some(pb::calibrate_pan_tilt_response::Event::Result(result)) = &events[12].event else {
        panic!("{:?}", events[12]);
    };
    assert!(result.stored);
    let (mm, deg) = rig.error_of(&chain_of(result));
    assert!(
        mm < 2.0 && deg < 0.1,
        "{mm} mm, {deg}° over the range: {result:?}"
    );
    let (pan_offset, tilt_offset) = rig.truth.offsets_m();
    assert!(
        (result.pan_offset_mm - pan_offset * 1e3).abs() < 2.0,
        "{result:?}"
    );
    assert!(
        (result.tilt_offset_mm - tilt_offset * 1e3).abs() < 2.0,
        "{result:?}"
    );
    assert_eq!(result.covariance.len(), 64);
    assert_eq!(result.sample_rms_px.len(), 12);
    assert!(
        result.worst_sigma_translation_mm > 0.0 && result.worst_sigma_translation_mm < 2.0,
        "{result:?}"
    );

    // Kept across a restart.
    server.stop().await;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let kept = client
        .get_calibration("bumblebee")
        .await
        .unwrap()
        .head
        .expect("the head");
    let (kept_chain, chain) = (chain_of(&kept), chain_of(result));
    assert!((kept_chain.pan.point - chain.pan.point).norm() < 1e-12);
    assert!(kept_chain.tilt.direction.angle(&chain.tilt.direction) < 1e-12);

    // A mount beside the robot, its views taken at the head's present pose.
    let (at, _) = mount_beside_the_robot(&client, 47).await;
    let mount = client
        .get_calibration("bumblebee")
        .await
        .unwrap()
        .hand_eye
        .unwrap();
    assert_eq!(mount.head_pose, Some(at));
    let mount = isometry(mount.transform.as_ref().unwrap());
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let request = pb::ReconstructRequest {
        source: Some(pb::reconstruct_request::Source::CameraId(
            "bumblebee".into(),
        )),
        roi: Some(rovis_e2e::scene_roi(&truth, 30)),
        ..Default::default()
    };
    let base_t_camera = |response: &pb::ReconstructResponse| {
        isometry(
            response
                .base_t_camera
                .as_ref()
                .expect("base_t_camera")
                .transform
                .as_ref()
                .unwrap(),
        )
    };
    // At the calibration's own pose the chain moves nothing.
    let here = client.reconstruct(request.clone()).await.unwrap();
    assert!((base_t_camera(&here).translation.vector - mount.translation.vector).norm() < 1e-9);
    // At another pose: the mount carried there by the chain.
    let set = turn_head(&client, at.pan_deg + 10.0, at.tilt_deg - 5.0).await;
    let there = client.reconstruct(request).await.unwrap();
    assert!(there.frame_sequence >= set.effective_from_sequence);
    assert_eq!(there.head_pose, set.pose, "the pose base_t_camera holds at");
    let pose = |p: &pb::PanTiltPose| rovis_vision::pan_tilt::PanTilt {
        pan_deg: p.pan_deg,
        tilt_deg: p.tilt_deg,
    };
    let expected = mount
        * chain.head_t_camera(pose(&at)).inverse()
        * chain.head_t_camera(pose(set.pose.as_ref().unwrap()));
    let used = base_t_camera(&there);
    assert!(
        (used.translation.vector - expected.translation.vector).norm() < 1e-6,
        "{used} vs {expected}"
    );
    assert!(used.rotation.angle_to(&expected.rotation) < 1e-6);
    assert!(!there.objects.is_empty());
    for object in &there.objects {
        assert_eq!(object.base_covariance.len(), 9, "{object:?}");
    }
}

/// CalibratePanTilt and the head pose of a hand-eye calibration refuse what they cannot use,
/// naming the field, and keep nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_pan_tilt_requests_are_refused_naming_the_field() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    let rig = rovis_sim::pan_tilt::PanTiltRig::standard();
    let refused = |request: pb::CalibratePanTiltRequest| {
        let client = client.clone();
        async move {
            let stream = match client.calibrate_pan_tilt(request).await {
                Err(status) => return refusal(status),
                Ok(stream) => stream,
            };
            let last = stream.collect::<Vec<_>>().await.pop().unwrap();
            refusal(rovis_client::ClientError::from(last.unwrap_err()))
        }
    };
    let samples = pan_tilt_samples(&rig, 8, 23);
    let invalid = |field: &str| (tonic::Code::InvalidArgument, Some(field.to_owned()));
    let (code, field, message) = refused(pan_tilt_request(samples[..4].to_vec())).await;
    assert_eq!((code, field), invalid("samples"), "{message}");
    let mut flat = samples.clone();
    for sample in &mut flat {
        sample.pose.as_mut().unwrap().tilt_deg = 5.0;
    }
    let (code, field, message) = refused(pan_tilt_request(flat)).await;
    assert_eq!((code, field), invalid("samples"));
    assert!(message.contains("tilt"), "{message}");
    let mut nan = samples.clone();
    nan[2].pose.as_mut().unwrap().pan_deg = f64::NAN;
    let (code, field, _) = refused(pan_tilt_request(nan)).await;
    assert_eq!((code, field), invalid("samples[2].pose.pan_deg"));
    let (code, field, _) = refused(pan_tilt_request(Vec::new())).await;
    assert_eq!((code, field), invalid("samples"));
    assert!(
        client
            .get_calibration("bumblebee")
            .await
            .unwrap()
            .head
            .is_none()
    );

    // Through the CLI: a folder of the views and poses.csv (image,pan,tilt), a missing column
    // named before anything is sent.
    let folder = tempfile::tempdir().unwrap();
    let mut csv = String::from("tilt,image,pan\n");
    for (index, sample) in samples.iter().enumerate() {
        let name = format!("view{index:02}.png");
        std::fs::write(
            folder.path().join(&name),
            &sample.image.as_ref().unwrap().data,
        )
        .unwrap();
        let pose = sample.pose.unwrap();
        csv.push_str(&format!("{},{name},{}\n", pose.tilt_deg, pose.pan_deg));
    }
    std::fs::write(folder.path().join("poses.csv"), &csv).unwrap();
    let folder_text = folder.path().to_str().unwrap();
    let answer = server
        .rovis_json(&[
            "calibrate-head",
            "--camera=bumblebee",
            "--pattern=9x6",
            "--square=0.025",
            "--samples",
            folder_text,
        ])
        .await;
    assert_eq!(answer["samples"].as_array().unwrap().len(), 8, "{answer}");
    let result: pb::PanTiltResult = serde_json::from_value(answer["result"].clone()).unwrap();
    let (mm, deg) = rig.error_of(&chain_of(&result));
    assert!(
        mm < 3.0 && deg < 0.15,
        "{mm} mm, {deg}° from 8 views: {answer}"
    );
    assert!(!result.stored);
    std::fs::write(
        folder.path().join("poses.csv"),
        "image,pan\nview00.png,1.0\n",
    )
    .unwrap();
    let (status, _, stderr) = server
        .rovis_status(&[
            "calibrate-head",
            "--camera=bumblebee",
            "--pattern=9x6",
            "--square=0.025",
            "--samples",
            folder_text,
        ])
        .await;
    assert_ne!(status, 0);
    assert!(stderr.contains("no column 'tilt'"), "{stderr}");

    // A mount beside the robot on this head needs the head's pose; an arm camera takes none.
    let beside = rovis_sim::hand_eye::HandEyeRig::standard(
        rovis_vision::hand_eye::Mount::EyeToHand,
        Vec::new(),
    );
    let mut hand_eye = hand_eye_request(hand_eye_samples(&beside, 49));
    hand_eye.mount = pb::HandEyeMount::EyeToHand as i32;
    let (code, field, message) = refusal(
        client
            .calibrate_hand_eye(hand_eye.clone())
            .await
            .unwrap_err(),
    );
    assert_eq!((code, field), invalid("head_pose"), "{message}");
    hand_eye.mount = pb::HandEyeMount::EyeInHand as i32;
    hand_eye.head_pose = Some(pb::PanTiltPose::default());
    let (code, field, _) = refusal(client.calibrate_hand_eye(hand_eye).await.unwrap_err());
    assert_eq!((code, field), invalid("head_pose"));
}
