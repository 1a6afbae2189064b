//! SceneService: the World Model's objects in the robot's base frame.

use rovis_proto::rovis::v1 as pb;
use rovis_proto::rovis::v1::scene_service_client::SceneServiceClient;

rpcs! {
    scene: SceneServiceClient;

    /// The scene now: every object with its collision primitive, covariance and stale mark.
    unary get_scene() -> pb::GetSceneResponse = pb::GetSceneRequest {};
    /// A snapshot, then each change as it happens (a new snapshot after falling behind).
    stream watch_scene() -> pb::SceneChange = pb::WatchSceneRequest {};
    /// Removes one object (the robot took it away).
    unary forget_object(id: String) -> pb::ForgetObjectResponse = pb::ForgetObjectRequest { id };
    /// Removes every object.
    unary clear_scene() -> pb::ClearSceneResponse = pb::ClearSceneRequest {};
}
