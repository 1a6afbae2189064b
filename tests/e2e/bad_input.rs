//! Bad input gets a precise error with the right code, and changes nothing.

use rovis_client::ClientError;
use rovis_e2e::{TestServer, config_with, mono_camera, synthetic_camera};
use rovis_proto::rovis::v1 as pb;

fn violations(error: &ClientError) -> Vec<String> {
    match error {
        ClientError::Status { violations, .. } => violations
            .iter()
            .map(|violation| violation.field.clone())
            .collect(),
        other => panic!("not a status: {other}"),
    }
}

#[tokio::test]
async fn grpc_refuses_bad_requests_with_codes_and_field_violations() {
    let folder = tempfile::tempdir().unwrap();
    let server = TestServer::start(config_with(vec![
        synthetic_camera("bumblebee"),
        mono_camera(folder.path()),
    ]))
    .await;
    let client = server.client().await;
    server.wait_ready().await;

    let unknown = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "fridge-cam".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(unknown.code(), Some(tonic::Code::NotFound));
    assert!(
        unknown.to_string().contains("bumblebee") && unknown.to_string().contains("recorded"),
        "names the known cameras: {unknown}"
    );

    let bad_eye = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            eye: 9,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(
        (bad_eye.code(), violations(&bad_eye)),
        (Some(tonic::Code::InvalidArgument), vec!["eye".to_owned()])
    );

    let bad_quality = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            encoding: pb::ImageEncoding::Jpeg as i32,
            jpeg_quality: 500,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(violations(&bad_quality), vec!["jpeg_quality".to_owned()]);

    let grey = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "bumblebee".into(),
            encoding: pb::ImageEncoding::RawGray8 as i32,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(violations(&grey), vec!["encoding".to_owned()]);

    let right_of_mono = client
        .get_frame(pb::GetFrameRequest {
            camera_id: "recorded".into(),
            eye: pb::Eye::Right as i32,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(violations(&right_of_mono), vec!["eye".to_owned()]);
    assert!(
        right_of_mono.to_string().contains("mono"),
        "{right_of_mono}"
    );

    for error in [
        client.get_pan_tilt("recorded").await.unwrap_err(),
        client.get_calibration("recorded").await.unwrap_err(),
        client
            .set_illumination("recorded", 100.0, 5000.0)
            .await
            .unwrap_err(),
        client.get_ground_truth("recorded").await.unwrap_err(),
    ] {
        assert_eq!(
            error.code(),
            Some(tonic::Code::FailedPrecondition),
            "{error}"
        );
    }

    let too_far = client
        .set_pan_tilt("bumblebee", 100.0, 15.0)
        .await
        .unwrap_err();
    assert_eq!(violations(&too_far), vec!["pose.pan_deg".to_owned()]);
    assert!(
        too_far.to_string().contains("-60 to 60"),
        "says what is allowed: {too_far}"
    );
    let not_a_number = client
        .set_pan_tilt("bumblebee", f64::NAN, 15.0)
        .await
        .unwrap_err();
    assert_eq!(violations(&not_a_number), vec!["pose.pan_deg".to_owned()]);
    assert_eq!(
        client
            .get_pan_tilt("bumblebee")
            .await
            .unwrap()
            .pose
            .unwrap()
            .pan_deg,
        0.0,
        "refused moves change nothing"
    );

    let dark = client
        .set_illumination("bumblebee", 0.0, 5000.0)
        .await
        .unwrap_err();
    assert_eq!(
        violations(&dark),
        vec!["illumination.illuminance_lux".to_owned()]
    );

    let negative_rate = client
        .stream_frames(pb::StreamFramesRequest {
            camera_id: "bumblebee".into(),
            max_rate_hz: -1.0,
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(violations(&negative_rate), vec!["max_rate_hz".to_owned()]);
    server.stop().await;
}

/// The refusal of a message over its size limit: tonic's own, before anything is decoded.
fn assert_over_the_limit(status: &tonic::Status) {
    assert!(
        matches!(
            status.code(),
            tonic::Code::OutOfRange | tonic::Code::ResourceExhausted
        ),
        "{:?}: {}",
        status.code(),
        status.message()
    );
}

#[tokio::test]
async fn oversized_requests_are_refused_by_the_message_limit() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    // A raw stub without the typed client's own limit, to get the oversized message onto the wire.
    let channel = server.channel().await;
    let mut raw = pb::camera_service_client::CameraServiceClient::new(channel.clone());
    let huge = pb::GetFrameRequest {
        camera_id: "x".repeat(65 * 1024 * 1024),
        ..Default::default()
    };
    let status = raw.get_frame(huge).await.unwrap_err();
    assert_over_the_limit(&status);
    assert!(
        status.message().contains("too large"),
        "{}",
        status.message()
    );
    // Health and reflection carry names only: held to the limit of requests without images.
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    let status = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "x".repeat(rovis_proto::guard::SMALL_REQUEST_BYTES + 1),
        })
        .await
        .unwrap_err();
    assert_over_the_limit(&status);
    // And the server is fine afterwards.
    let client = server.client().await;
    client.list_cameras().await.unwrap();
    assert_eq!(
        client.health().await.unwrap(),
        tonic_health::pb::health_check_response::ServingStatus::Serving
    );
    server.stop().await;
}
