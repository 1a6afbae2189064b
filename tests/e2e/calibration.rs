//! Calibrate: OpenCV's real chessboard pairs through the CLI (from an image list and captured
//! from a recorded camera), the result stored for the camera and kept across restarts.

use futures::StreamExt;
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
