//! Conversions of scene.proto's messages: the World Model's objects and changes.

use rovis_proto::rovis::v1 as pb;
use rovis_vision::scene::{Change, SceneObject, Shape};

use super::{object_class, point3, row_major, timestamp_ms, transform_message};
use crate::model::camera::BASE_FRAME;
use crate::model::scene::{Event, Snapshot};

pub fn scene_object(object: &SceneObject) -> pb::SceneObject {
    let (kind, dimensions) = match object.primitive.shape {
        // SolidPrimitive's order: CYLINDER_HEIGHT, CYLINDER_RADIUS.
        Shape::Cylinder { radius_m, height_m } => (
            pb::collision_primitive::Kind::Cylinder,
            vec![height_m, radius_m],
        ),
        Shape::Box { size_m } => (
            pb::collision_primitive::Kind::Box,
            size_m.iter().copied().collect(),
        ),
    };
    pb::SceneObject {
        id: object.id.clone(),
        class_name: object.class.name().to_owned(),
        object_class: object_class(object.class) as i32,
        position_m: Some(point3(&object.position.position)),
        covariance: row_major(&object.position.covariance),
        primitive: Some(pb::CollisionPrimitive {
            kind: kind as i32,
            dimensions,
            pose: Some(transform_message(&object.primitive.pose)),
        }),
        observations: object.observations,
        stale: object.is_stale(),
        misses: object.misses,
        source_camera: object.source_camera.clone(),
        first_seen: Some(timestamp_ms(object.first_seen_ms)),
        last_seen: Some(timestamp_ms(object.last_seen_ms)),
    }
}

pub fn scene_snapshot(snapshot: &Snapshot) -> pb::GetSceneResponse {
    pb::GetSceneResponse {
        frame_id: BASE_FRAME.to_owned(),
        objects: snapshot.objects.iter().map(scene_object).collect(),
        revision: snapshot.revision,
    }
}

pub fn scene_snapshot_change(snapshot: &Snapshot) -> pb::SceneChange {
    pb::SceneChange {
        change: Some(pb::scene_change::Change::Snapshot(scene_snapshot(snapshot))),
        revision: snapshot.revision,
    }
}

pub fn scene_change(event: &Event) -> pb::SceneChange {
    use pb::scene_change::Change as Message;
    let change = match &event.change {
        Change::Added(object) => Message::Added(scene_object(object)),
        Change::Updated(object) => Message::Updated(scene_object(object)),
        Change::Removed { id, reason } => Message::Removed(pb::RemovedObject {
            id: id.clone(),
            reason: reason.clone(),
        }),
    };
    pb::SceneChange {
        change: Some(change),
        revision: event.revision,
    }
}

pub fn scene_forgotten(object: &SceneObject) -> pb::ForgetObjectResponse {
    pb::ForgetObjectResponse {
        forgotten: Some(scene_object(object)),
    }
}

pub fn scene_cleared(removed: usize) -> pb::ClearSceneResponse {
    pb::ClearSceneResponse {
        removed: removed as u32,
    }
}
