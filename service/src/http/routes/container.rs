//! The HTTP operations of ContainerService (`mod.rs` joins every table).

use super::*;
use crate::http::container;

pub(super) fn operations() -> Vec<Operation> {
    vec![
        operation(
            Get,
            "/v1/containers",
            As("ListContainers"),
            "ListContainers",
            None,
            Message("ListContainersResponse"),
            get(container::list),
        ),
        operation(
            Post,
            "/v1/containers",
            As("CreateContainer"),
            "CreateContainer",
            Some(Message("CreateContainerRequest")),
            Message("CreateContainerResponse"),
            post(container::create),
        ),
        operation(
            Get,
            "/v1/containers/{name}",
            As("GetContainer"),
            "One container",
            None,
            Message("Container"),
            get(container::one),
        ),
        operation(
            Delete,
            "/v1/containers/{name}",
            As("DeleteContainer"),
            "DeleteContainer (created ones only)",
            None,
            Message("DeleteContainerResponse"),
            delete(container::delete),
        ),
        operation(
            Get,
            "/v1/containers/{name}/model.png",
            As("GetContainer"),
            "The container's model image",
            None,
            PNG,
            get(container::model_png),
        ),
        operation(
            Post,
            "/v1/containers/{name}/detect",
            As("DetectContainer"),
            "DetectContainer",
            Some(Message("DetectContainerRequest")),
            Message("DetectContainerResponse"),
            post(container::detect),
        ),
        operation(
            Post,
            "/v1/containers/{name}/center",
            As("CenterContainer"),
            "CenterContainer as Server-Sent Events: a `step` event per frame looked at (CenterContainerStep), the last with `done`; an `error` event on failure",
            Some(Message("CenterContainerRequest")),
            Media("text/event-stream"),
            post(container::center),
        ),
    ]
}
