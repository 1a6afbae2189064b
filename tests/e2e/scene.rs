//! The World Model's scene: a head scanning the fridge from five poses leaves exactly the
//! objects in it, each once and within millimetres of the truth in the base frame; the scene
//! is watched, forgotten object by object, cleared, and kept across a restart.

use futures::StreamExt;
use nalgebra::{Isometry3, Vector3};
use rovis_e2e::{TestServer, config_with, refusal, synthetic_camera};
use rovis_proto::rovis::v1 as pb;
use rovis_vision::pan_tilt::PanTilt;

use crate::calibration::{
    isometry, mount_beside_the_robot, pan_tilt_request, pan_tilt_samples, turn_head,
};

/// The synthetic head turns the camera about its left eye's optical centre, so the chain it
/// is calibrated as is the ideal one; beside the robot at `at`, the camera is where the rig's
/// true mount says.
fn true_base_t_camera(mount: &Isometry3<f64>, at: PanTilt, pose: PanTilt) -> Isometry3<f64> {
    let head_t_camera = |pose: PanTilt| {
        Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            nalgebra::UnitQuaternion::from_rotation_matrix(&pose.camera_to_head()),
        )
    };
    mount * head_t_camera(at).inverse() * head_t_camera(pose)
}

fn pan_tilt(pose: &pb::PanTiltPose) -> PanTilt {
    PanTilt {
        pan_deg: pose.pan_deg,
        tilt_deg: pose.tilt_deg,
    }
}

fn point(p: &pb::Point3) -> Vector3<f64> {
    Vector3::new(p.x, p.y, p.z)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_head_scanning_the_fridge_leaves_each_object_once_within_3_mm_in_the_base_frame() {
    let data = tempfile::tempdir().unwrap();
    let mut config = config_with(vec![synthetic_camera("bumblebee")]);
    config.storage.data_dir = data.path().to_owned();
    let server = TestServer::start(config.clone()).await;
    let client = server.client().await;

    // The head's chain and the camera's mount beside the robot, calibrated and stored.
    let head = rovis_sim::pan_tilt::PanTiltRig {
        truth: rovis_vision::pan_tilt::chain::PanTiltChain::ideal(),
        ..rovis_sim::pan_tilt::PanTiltRig::standard()
    };
    let events: Vec<_> = client
        .calibrate_pan_tilt(pb::CalibratePanTiltRequest {
            store: true,
            ..pan_tilt_request(pan_tilt_samples(&head, 12, 31))
        })
        .await
        .unwrap()
        .map(|event| event.unwrap())
        .collect()
        .await;
    assert!(
        matches!(
            &events.last().unwrap().event,
            Some(pb::calibrate_pan_tilt_response::Event::Result(result)) if result.stored
        ),
        "{events:?}"
    );
    let (at, beside) = mount_beside_the_robot(&client, 53).await;
    server.wait_ready().await;

    let mut watch = client.watch_scene().await.unwrap();
    let first = watch.next().await.unwrap().unwrap();
    let Some(pb::scene_change::Change::Snapshot(empty)) = &first.change else {
        panic!("{first:?}");
    };
    assert!(
        empty.objects.is_empty() && empty.frame_id == "base",
        "{empty:?}"
    );

    // Five head poses; the truth of each in the base frame through the true mount and head.
    let mut truths: Vec<(String, pb::ObjectClass, Vector3<f64>)> = Vec::new();
    for (pan, tilt) in [
        (0.0, 0.0),
        (4.0, 2.0),
        (-4.0, -2.0),
        (3.0, -3.0),
        (-3.0, 3.0),
    ] {
        let set = turn_head(&client, at.pan_deg + pan, at.tilt_deg + tilt).await;
        let truth = client.get_ground_truth("bumblebee").await.unwrap();
        let pose = pan_tilt(set.pose.as_ref().unwrap());
        let base_t_camera = true_base_t_camera(&beside.truth, pan_tilt(&at), pose);
        let answer = client
            .reconstruct(pb::ReconstructRequest {
                source: Some(pb::reconstruct_request::Source::CameraId(
                    "bumblebee".into(),
                )),
                roi: Some(rovis_e2e::scene_roi(&truth, 30)),
                ..Default::default()
            })
            .await
            .unwrap();
        assert_eq!(answer.head_pose, set.pose);
        assert_eq!(answer.objects.len(), truth.objects.len(), "{answer:?}");
        for object in &answer.objects {
            assert!(!object.scene_object_id.is_empty(), "{object:?}");
        }
        for object in &truth.objects {
            let in_base =
                base_t_camera.transform_point(&point(object.position_m.as_ref().unwrap()).into());
            match truths.iter_mut().find(|(name, ..)| *name == object.name) {
                // The same object from every pose: the truth chain is consistent.
                Some((_, _, kept)) => assert!((*kept - in_base.coords).norm() < 1e-6),
                None => truths.push((object.name.clone(), object.object_class(), in_base.coords)),
            }
        }
    }

    let scene = client.get_scene().await.unwrap();
    assert_eq!(scene.frame_id, "base");
    assert_eq!(
        scene.objects.len(),
        truths.len(),
        "no duplicates: {scene:?}"
    );
    for (name, class, truth) in &truths {
        let found: Vec<_> = scene
            .objects
            .iter()
            .filter(|object| object.object_class() == *class)
            .map(|object| {
                (
                    object,
                    (point(object.position_m.as_ref().unwrap()) - truth).norm(),
                )
            })
            .filter(|(_, error)| *error < 0.003)
            .collect();
        let [(object, error)] = found[..] else {
            panic!("{name} ({class:?}) at {truth} is not once within 3 mm: {scene:?}");
        };
        assert_eq!(object.observations, 5, "{name}: {object:?}");
        assert!(!object.stale, "{object:?}");
        assert_eq!(object.covariance.len(), 9);
        let primitive = object.primitive.as_ref().unwrap();
        let pose = isometry(primitive.pose.as_ref().unwrap());
        match class {
            pb::ObjectClass::Handle => {
                assert_eq!(primitive.kind(), pb::collision_primitive::Kind::Box);
                assert_eq!(primitive.dimensions.len(), 3);
                // A handle's middle is its box's centre.
                assert!(
                    (pose.translation.vector - truth).norm() < 0.003,
                    "{name}: {primitive:?}"
                );
            }
            _ => {
                assert_eq!(primitive.kind(), pb::collision_primitive::Kind::Cylinder);
                let (height, radius) = (primitive.dimensions[0], primitive.dimensions[1]);
                assert!(radius > 0.01 && radius < 0.08, "{name}: {primitive:?}");
                // The top neck is the top of the cylinder: on its axis, half its height from
                // the centre.
                let top = pose * nalgebra::Point3::new(0.0, 0.0, height / 2.0);
                assert!((top.coords - truth).norm() < 0.004, "{name}: {primitive:?}");
            }
        }
        println!("{name}: {:.2} mm from the truth over 5 views", error * 1e3);
    }

    // The picture an HMI shows: every object in both views (written for a person to look at).
    let picture = server.get_text("/v1/scene/picture.svg").await;
    assert!(picture.starts_with("<svg"), "{picture}");
    assert_eq!(picture.matches("<polygon").count(), 2 * truths.len());
    for object in &scene.objects {
        assert!(
            picture.contains(&format!(">{}<", object.id)),
            "{}",
            object.id
        );
    }
    let artifacts = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    std::fs::write(artifacts.join("scene.svg"), &picture).unwrap();

    // The watcher saw each object added once, then merged four times.
    let mut added = 0;
    let mut updated = 0;
    while added + updated < 5 * truths.len() {
        let change = watch.next().await.unwrap().unwrap();
        match change.change {
            Some(pb::scene_change::Change::Added(_)) => added += 1,
            Some(pb::scene_change::Change::Updated(_)) => updated += 1,
            other => panic!("{other:?}"),
        }
    }
    assert_eq!((added, updated), (truths.len(), 4 * truths.len()));

    // A look that leaves the scene alone.
    let look = client
        .reconstruct(pb::ReconstructRequest {
            source: Some(pb::reconstruct_request::Source::CameraId(
                "bumblebee".into(),
            )),
            roi: Some(rovis_e2e::scene_roi(
                &client.get_ground_truth("bumblebee").await.unwrap(),
                30,
            )),
            leave_scene: true,
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(
        look.objects
            .iter()
            .all(|object| object.scene_object_id.is_empty())
    );
    assert_eq!(client.get_scene().await.unwrap().revision, scene.revision);

    // Forgetting: one object, then an unknown and an empty id refused.
    let gone = scene.objects[0].id.clone();
    let forgotten = client.forget_object(gone.clone()).await.unwrap();
    assert_eq!(forgotten.forgotten.unwrap().id, gone);
    let removed = watch.next().await.unwrap().unwrap();
    assert!(
        matches!(&removed.change, Some(pb::scene_change::Change::Removed(r)) if r.id == gone && r.reason == "ForgetObject"),
        "{removed:?}"
    );
    let (code, _, message) = refusal(client.forget_object(gone.clone()).await.unwrap_err());
    assert_eq!(code, tonic::Code::NotFound, "{message}");
    assert!(
        message.contains(&gone) && message.contains("GetScene"),
        "{message}"
    );
    let (code, field, _) = refusal(client.forget_object(String::new()).await.unwrap_err());
    assert_eq!(
        (code, field.as_deref()),
        (tonic::Code::InvalidArgument, Some("id"))
    );
    let kept = client.get_scene().await.unwrap();
    assert_eq!(kept.objects.len(), truths.len() - 1);

    // Kept across a restart, ids and all; then cleared.
    server.stop().await;
    let server = TestServer::start(config).await;
    let client = server.client().await;
    let restored = client.get_scene().await.unwrap();
    assert_eq!(restored, kept);
    let cleared = client.clear_scene().await.unwrap();
    assert_eq!(cleared.removed as usize, truths.len() - 1);
    assert!(client.get_scene().await.unwrap().objects.is_empty());
}
