//! DefineRoi from a container's 3D box: projected with the camera's calibration into either
//! eye, checked against the synthetic scene's ground truth.

use rovis_e2e::{
    TestServer, camera_source, config_with, mono_camera, object_named, refusal, synthetic_camera,
};
use rovis_proto::rovis::v1 as pb;

/// A box standing around the green bottle, from its ground-truth axis (the camera looks down
/// at 15°, so the box is tilted in the camera's frame).
fn box_around_green_bottle(
    truth: &pb::GetGroundTruthResponse,
) -> (pb::ContainerBox, &pb::GroundTruthObject) {
    let bottle = object_named(truth, "green_bottle");
    let point = |name: &str| {
        let position = bottle
            .points
            .iter()
            .find(|point| point.name == name)
            .unwrap()
            .position_m
            .unwrap();
        nalgebra::Vector3::new(position.x, position.y, position.z)
    };
    let (top, bottom) = (point("top_neck"), point("bottom"));
    let rotation =
        nalgebra::Rotation3::rotation_between(&nalgebra::Vector3::y(), &(bottom - top)).unwrap();
    let axis = rotation.scaled_axis();
    let center = (top + bottom) / 2.0;
    let as_point = |vector: nalgebra::Vector3<f64>| pb::Point3 {
        x: vector.x,
        y: vector.y,
        z: vector.z,
    };
    (
        pb::ContainerBox {
            center_m: Some(as_point(center)),
            rotation: Some(as_point(axis)),
            size_m: Some(pb::Point3 {
                x: bottle.width_m + 0.02,
                y: bottle.height_m + 0.02,
                z: bottle.width_m + 0.02,
            }),
        },
        bottle,
    )
}

fn contains(roi: &pb::Rect, u: f64, v: f64) -> bool {
    f64::from(roi.x) <= u
        && u < f64::from(roi.x + roi.width)
        && f64::from(roi.y) <= v
        && v < f64::from(roi.y + roi.height)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_container_box_gives_the_roi_the_object_is_found_in_in_both_eyes() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let client = server.client().await;
    server.wait_ready().await;
    let truth = client.get_ground_truth("bumblebee").await.unwrap();
    let (container, bottle) = box_around_green_bottle(&truth);
    let request = |eye: pb::Eye| pb::DefineRoiRequest {
        source: Some(pb::FrameSource {
            source: Some(pb::frame_source::Source::Camera(pb::CameraRef {
                camera_id: "bumblebee".into(),
                eye: eye as i32,
            })),
        }),
        container: Some(container),
        margin_px: 10,
        ..Default::default()
    };
    let left = client.define_roi(request(pb::Eye::Left)).await.unwrap();
    let roi = left.roi.unwrap();
    let bbox = bottle.left_bbox.unwrap();
    assert!(
        roi.x <= bbox.x
            && roi.y <= bbox.y
            && roi.x + roi.width >= bbox.x + bbox.width
            && roi.y + roi.height >= bbox.y + bbox.height,
        "{roi:?} must hold the bottle's box {bbox:?}"
    );
    assert!(
        roi.width * roi.height < 3 * bbox.width * bbox.height,
        "{roi:?} vs {bbox:?}"
    );
    assert_eq!(left.box_corners.len(), 8);
    assert!(!left.clipped);
    assert!(left.object_bbox.is_none() && left.hue_interval.is_none());
    // The closed loop finds the bottle in it.
    let found = client
        .segment_and_recognize(pb::SegmentAndRecognizeRequest {
            source: Some(camera_source("bumblebee")),
            roi: Some(roi),
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(found.objects[0].class_name, "bottle", "{found:?}");
    // The right eye sees it shifted by the disparity; its ROI holds the right-eye points.
    let right = client.define_roi(request(pb::Eye::Right)).await.unwrap();
    let right_roi = right.roi.unwrap();
    assert!(right_roi.x < roi.x, "{right_roi:?} vs {roi:?}");
    for point in &bottle.points {
        let pixel = point.right_px.unwrap();
        assert!(
            contains(&right_roi, pixel.x, pixel.y),
            "{} at {pixel:?}",
            point.name
        );
    }

    // The CLI: the same ROI.
    let center = container.center_m.unwrap();
    let size = container.size_m.unwrap();
    let rotation = container.rotation.unwrap();
    let text = server
        .rovis(&[
            "roi".to_owned(),
            "--camera=bumblebee".to_owned(),
            "--margin=10".to_owned(),
            format!("--box-center={},{},{}", center.x, center.y, center.z),
            format!("--box-size={},{},{}", size.x, size.y, size.z),
            format!(
                "--box-rotation={},{},{}",
                rotation.x, rotation.y, rotation.z
            ),
        ])
        .await;
    assert!(
        text.contains(&format!(
            "ROI {},{},{},{} (container box)",
            roi.x, roi.y, roi.width, roi.height
        )),
        "{text}"
    );
}

#[tokio::test]
async fn bad_container_requests_are_refused_precisely() {
    let folder = tempfile::tempdir().unwrap();
    let server = TestServer::start(config_with(vec![
        synthetic_camera("bumblebee"),
        mono_camera(folder.path()),
    ]))
    .await;
    let client = server.client().await;
    let shelf = pb::ContainerBox {
        center_m: Some(pb::Point3 {
            x: 0.0,
            y: 0.0,
            z: 1.0,
        }),
        rotation: None,
        size_m: Some(pb::Point3 {
            x: 0.4,
            y: 0.3,
            z: 0.3,
        }),
    };
    let request = |container: pb::ContainerBox| pb::DefineRoiRequest {
        source: Some(camera_source("bumblebee")),
        container: Some(container),
        ..Default::default()
    };
    let refused = |request: pb::DefineRoiRequest| {
        let client = client.clone();
        async move { refusal(client.define_roi(request).await.unwrap_err()) }
    };
    let invalid = |field: &str| (tonic::Code::InvalidArgument, Some(field.to_owned()));
    let mut both = request(shelf);
    both.click = Some(pb::Point2 { x: 10.0, y: 10.0 });
    let (code, field, _) = refused(both).await;
    assert_eq!((code, field), invalid("container"));
    let mut flat = shelf;
    flat.size_m.as_mut().unwrap().y = 0.0;
    let (code, field, _) = refused(request(flat)).await;
    assert_eq!((code, field), invalid("container.size_m"));
    let mut nowhere = shelf;
    nowhere.center_m = None;
    let (code, field, _) = refused(request(nowhere)).await;
    assert_eq!((code, field), invalid("container.center_m"));
    let mut infinite = shelf;
    infinite.rotation = Some(pb::Point3 {
        x: f64::INFINITY,
        y: 0.0,
        z: 0.0,
    });
    let (code, field, _) = refused(request(infinite)).await;
    assert_eq!((code, field), invalid("container.rotation"));
    let mut behind = shelf;
    behind.center_m.as_mut().unwrap().z = -2.0;
    let (code, _, message) = refused(request(behind)).await;
    assert_eq!(code, tonic::Code::NotFound, "{message}");
    assert!(message.contains("pan-tilt"), "{message}");
    let mut uploaded = request(shelf);
    uploaded.source = Some(pb::FrameSource {
        source: Some(pb::frame_source::Source::Image(pb::Image::default())),
    });
    let (code, field, _) = refused(uploaded).await;
    assert_eq!((code, field), invalid("source"));
    let mut uncalibrated = request(shelf);
    uncalibrated.source = Some(camera_source("recorded"));
    let (code, _, message) = refused(uncalibrated).await;
    assert_eq!(code, tonic::Code::FailedPrecondition, "{message}");
    let (code, field, _) = refused(pb::DefineRoiRequest {
        source: Some(camera_source("bumblebee")),
        ..Default::default()
    })
    .await;
    assert_eq!((code, field), invalid("click"));
}
