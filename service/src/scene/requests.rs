//! SceneService's calls, shared by gRPC and HTTP.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;
use tokio::sync::broadcast::error::RecvError;

use crate::convert;
use crate::error::ServiceError;
use crate::runtime::streams::{self, StreamReceiver};
use crate::state::AppState;

pub async fn get_scene(state: &AppState) -> pb::GetSceneResponse {
    convert::scene_snapshot(&state.scene.snapshot().await)
}

/// WatchScene: the snapshot, then each change, until the client leaves or the server stops. A
/// watcher the changes outran (more than the buffer behind) is sent a new snapshot, which a
/// client applies as it applied the first.
pub fn watch_scene(state: Arc<AppState>) -> Result<StreamReceiver<pb::SceneChange>, ServiceError> {
    let permit = state.gate.open_stream()?;
    Ok(streams::spawn(permit, 16, move |sender| async move {
        let mut shutting_down = state.shutting_down.clone();
        let (snapshot, mut changes) = state.scene.watch().await;
        if sender
            .send(Ok(convert::scene_snapshot_change(&snapshot)))
            .await
            .is_err()
        {
            return;
        }
        loop {
            let received = tokio::select! {
                received = changes.recv() => received,
                () = sender.closed() => return,
                _ = shutting_down.wait_for(|stopping| *stopping) => return,
            };
            let message = match received {
                Ok(event) => convert::scene_change(&event),
                Err(RecvError::Lagged(missed)) => {
                    tracing::info!(missed, "a scene watcher fell behind; sending a snapshot");
                    let (snapshot, fresh) = state.scene.watch().await;
                    changes = fresh;
                    convert::scene_snapshot_change(&snapshot)
                }
                Err(RecvError::Closed) => return,
            };
            if sender.send(Ok(message)).await.is_err() {
                return;
            }
        }
    }))
}

pub async fn forget_object(
    state: &AppState,
    request: &pb::ForgetObjectRequest,
) -> Result<pb::ForgetObjectResponse, ServiceError> {
    if request.id.is_empty() {
        return Err(ServiceError::invalid(
            "id",
            "is required: a scene object's id (`bottle-3`), as GetScene lists them",
        ));
    }
    let actor = crate::runtime::gate::Caller::current().actor();
    let forgotten = state.scene.forget(&request.id, actor).await?;
    tracing::info!(object = %forgotten.id, "scene object forgotten");
    Ok(convert::scene_forgotten(&forgotten))
}

pub async fn clear_scene(state: &AppState) -> Result<pb::ClearSceneResponse, ServiceError> {
    let actor = crate::runtime::gate::Caller::current().actor();
    let removed = state.scene.clear(actor).await?;
    tracing::info!(removed, "scene cleared");
    Ok(convert::scene_cleared(removed))
}
