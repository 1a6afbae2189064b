//! The HTTP operations of SceneService (`mod.rs` joins every table).

use super::*;
use crate::http::scene;

pub(super) fn operations() -> Vec<Operation> {
    vec![
        operation(
            Get,
            "/v1/scene",
            As("GetScene"),
            "GetScene: the World Model's objects in the base frame (collision primitives, covariances, stale marks)",
            None,
            Message("GetSceneResponse"),
            get(scene::scene),
        ),
        operation(
            Get,
            "/v1/scene/picture.svg",
            As("GetScene"),
            "The scene as a picture: a top and a side view of every object's primitive over a millimetre grid, stale ones dashed",
            None,
            Media("image/svg+xml"),
            get(scene::picture),
        ),
        operation(
            Get,
            "/v1/scene/watch",
            As("WatchScene"),
            "WatchScene as Server-Sent Events: a `change` event per SceneChange, a snapshot first",
            None,
            Media("text/event-stream"),
            get(scene::watch),
        ),
        operation(
            Delete,
            "/v1/scene/objects/{id}",
            As("ForgetObject"),
            "ForgetObject: removes one object from the scene (404 for an id it has not)",
            None,
            Message("ForgetObjectResponse"),
            delete(scene::forget),
        ),
        operation(
            Delete,
            "/v1/scene",
            As("ClearScene"),
            "ClearScene: removes every object (ids are never reused)",
            None,
            Message("ClearSceneResponse"),
            delete(scene::clear),
        ),
    ]
}
