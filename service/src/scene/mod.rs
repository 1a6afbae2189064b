//! The World Model's scene as rovisd keeps it (SceneService): the vision crate's association
//! and fusion (`rovis_vision::scene`) behind one lock, each change written to the store before
//! it is applied and sent to the watchers, so that no watcher sees a change a restart would
//! undo, and changes reach every watcher in the order they were made.

pub mod requests;

use std::sync::Arc;

use rovis_vision::scene::{Change, Observation, Scene, SceneObject, View};
use tokio::sync::{Mutex, broadcast};

use crate::error::ServiceError;
use crate::model::scene::{Event, Snapshot};
use crate::store::audit::Actor;
use crate::store::{self, Store};

/// Changes a watcher may fall behind by before it is sent a fresh snapshot instead.
const WATCH_BUFFER: usize = 256;

#[derive(Debug)]
struct Kept {
    scene: Scene,
    revision: u64,
}

impl Kept {
    fn snapshot(&self) -> Snapshot {
        Snapshot {
            revision: self.revision,
            objects: self.scene.objects().to_vec(),
        }
    }
}

#[derive(Debug)]
pub struct SceneKeeper {
    kept: Mutex<Kept>,
    store: Arc<Store>,
    events: broadcast::Sender<Event>,
}

impl SceneKeeper {
    /// The scene as stored; rows that do not read back are skipped with a warning.
    pub fn load(store: Arc<Store>) -> Result<Self, store::StoreError> {
        let stored = store.with(|connection| store::scene::load(connection))?;
        for (id, reason) in &stored.unreadable {
            tracing::warn!(object = %id, %reason, "stored scene object unreadable, ignored");
        }
        if !stored.objects.is_empty() {
            tracing::info!(objects = stored.objects.len(), "scene restored");
        }
        Ok(Self {
            kept: Mutex::new(Kept {
                scene: Scene::restored(stored.objects, stored.next_id),
                revision: stored.revision,
            }),
            store,
            events: broadcast::channel(WATCH_BUFFER).0,
        })
    }

    /// Takes in one view: the ids the observations were merged into or created as, in order.
    pub async fn observe(
        self: &Arc<Self>,
        view: View,
        observations: Vec<Observation>,
    ) -> Result<Vec<String>, ServiceError> {
        let keeper = self.clone();
        uninterrupted(async move { keeper.observe_now(view, observations).await }).await
    }

    async fn observe_now(
        &self,
        view: View,
        observations: Vec<Observation>,
    ) -> Result<Vec<String>, ServiceError> {
        let mut kept = self.kept.lock().await;
        let mut scene = kept.scene.clone();
        let observed = scene.observe(&view, observations);
        let revision = kept.revision + observed.changes.len() as u64;
        if !observed.changes.is_empty() {
            let (changes, next_id) = (observed.changes.clone(), scene.next_id());
            self.store
                .run(move |connection| store::scene::apply(connection, &changes, next_id, revision))
                .await
                .map_err(ServiceError::from_store)?;
        }
        self.publish(&mut kept, scene, observed.changes);
        Ok(observed.ids)
    }

    pub async fn snapshot(&self) -> Snapshot {
        self.kept.lock().await.snapshot()
    }

    /// The scene now and every change after it: taken under the lock, so none is missed or
    /// seen twice.
    pub async fn watch(&self) -> (Snapshot, broadcast::Receiver<Event>) {
        let kept = self.kept.lock().await;
        (kept.snapshot(), self.events.subscribe())
    }

    pub async fn forget(
        self: &Arc<Self>,
        id: &str,
        actor: Actor,
    ) -> Result<SceneObject, ServiceError> {
        let (keeper, id) = (self.clone(), id.to_owned());
        uninterrupted(async move { keeper.forget_now(&id, actor).await }).await
    }

    async fn forget_now(&self, id: &str, actor: Actor) -> Result<SceneObject, ServiceError> {
        let mut kept = self.kept.lock().await;
        let mut scene = kept.scene.clone();
        let forgotten = scene
            .forget(id)
            .ok_or_else(|| ServiceError::UnknownSceneObject { id: id.to_owned() })?;
        let revision = kept.revision + 1;
        let key = id.to_owned();
        self.store
            .run(move |connection| store::scene::forget(connection, &key, revision, &actor))
            .await
            .map_err(ServiceError::from_store)?;
        let change = Change::Removed {
            id: forgotten.id.clone(),
            reason: "ForgetObject".into(),
        };
        self.publish(&mut kept, scene, vec![change]);
        Ok(forgotten)
    }

    /// Removes every object; how many there were.
    pub async fn clear(self: &Arc<Self>, actor: Actor) -> Result<usize, ServiceError> {
        let keeper = self.clone();
        uninterrupted(async move { keeper.clear_now(actor).await }).await
    }

    async fn clear_now(&self, actor: Actor) -> Result<usize, ServiceError> {
        let mut kept = self.kept.lock().await;
        let mut scene = kept.scene.clone();
        let removed = scene.clear();
        let revision = kept.revision + removed.len() as u64;
        self.store
            .run(move |connection| store::scene::clear(connection, revision, &actor))
            .await
            .map_err(ServiceError::from_store)?;
        let changes = removed
            .iter()
            .map(|object| Change::Removed {
                id: object.id.clone(),
                reason: "ClearScene".into(),
            })
            .collect();
        self.publish(&mut kept, scene, changes);
        Ok(removed.len())
    }

    /// Makes `scene` the kept one (its changes stored) and tells the watchers, in order.
    fn publish(&self, kept: &mut Kept, scene: Scene, changes: Vec<Change>) {
        kept.scene = scene;
        for change in changes {
            kept.revision += 1;
            // No watcher is not an error.
            let _ = self.events.send(Event {
                revision: kept.revision,
                change,
            });
        }
    }
}

/// Runs a change of the scene to its end even when its caller goes away (a client that hangs
/// up mid-Reconstruct): a write committed to the store whose publication was dropped would part
/// the kept scene from the stored one until the next restart.
async fn uninterrupted<T: Send + 'static>(
    change: impl Future<Output = Result<T, ServiceError>> + Send + 'static,
) -> Result<T, ServiceError> {
    tokio::spawn(change)
        .await
        .map_err(|error| ServiceError::Internal(format!("a scene change failed: {error}")))?
}
