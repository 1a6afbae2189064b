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
    /// `storage.max_scene_objects`.
    max_objects: usize,
}

impl SceneKeeper {
    /// The scene as stored; rows that do not read back are skipped with a warning. A scene
    /// stored with more than `max_objects` (the limit was lowered) is trimmed at its next
    /// change.
    pub fn load(store: Arc<Store>, max_objects: usize) -> Result<Self, store::StoreError> {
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
            max_objects,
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
        let mut changes = observed.changes;
        changes.extend(scene.evict_beyond(self.max_objects));
        let revision = kept.revision + changes.len() as u64;
        if !changes.is_empty() {
            let (stored, next_id) = (changes.clone(), scene.next_id());
            self.store
                .run(move |connection| store::scene::apply(connection, &stored, next_id, revision))
                .await
                .map_err(ServiceError::from_store)?;
        }
        self.publish(&mut kept, scene, changes);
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

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Matrix3, Vector3};
    use opencv::core::Rect;
    use rovis_vision::frames::UncertainPoint;
    use rovis_vision::scene::{Primitive, Shape};
    use rovis_vision::segment::ObjectClass;
    use rovis_vision::stereo::camera_model::PinholeIntrinsics;

    use super::*;

    fn glass(x: f64) -> Observation {
        let at = Vector3::new(x, 0.0, 0.8);
        Observation {
            class: ObjectClass::Glass,
            position: UncertainPoint {
                position: at,
                covariance: Matrix3::identity() * 4e-6,
            },
            primitive: Primitive {
                shape: Shape::Cylinder {
                    radius_m: 0.03,
                    height_m: 0.1,
                },
                pose: Isometry3::translation(at.x, at.y + 0.05, at.z),
            },
        }
    }

    /// At its limit the scene drops what it saw least recently, tells the watchers why, and a
    /// restart finds the same objects.
    #[tokio::test]
    async fn a_full_scene_drops_the_least_recently_seen_and_keeps_that_across_a_restart() {
        let directory = tempfile::tempdir().unwrap();
        let keeper = Arc::new(
            SceneKeeper::load(Arc::new(Store::open(directory.path()).unwrap()), 2).unwrap(),
        );
        let (_, mut events) = keeper.watch().await;
        // Views that searched nowhere, so that nothing is missed: only new objects.
        let nowhere = View {
            camera_id: "bumblebee".into(),
            base_t_camera: Isometry3::identity(),
            intrinsics: PinholeIntrinsics::centred(640, 480, 500.0),
            searched: Rect::new(0, 0, 1, 1),
            time_ms: 0,
        };
        for (time_ms, x) in [(1, -0.2), (2, 0.0), (3, 0.2)] {
            let view = View {
                time_ms,
                ..nowhere.clone()
            };
            keeper.observe(view, vec![glass(x)]).await.unwrap();
        }
        let ids = |snapshot: Snapshot| -> Vec<String> {
            snapshot
                .objects
                .into_iter()
                .map(|object| object.id)
                .collect()
        };
        assert_eq!(ids(keeper.snapshot().await), ["glass-1", "glass-2"]);
        let mut removed = Vec::new();
        while let Ok(event) = events.try_recv() {
            if let Change::Removed { id, reason } = event.change {
                removed.push((id, reason));
            }
        }
        assert_eq!(removed.len(), 1, "{removed:?}");
        assert_eq!(removed[0].0, "glass-0");
        assert!(removed[0].1.contains("at most 2 objects"), "{removed:?}");
        drop(keeper);
        let restarted =
            SceneKeeper::load(Arc::new(Store::open(directory.path()).unwrap()), 2).unwrap();
        assert_eq!(ids(restarted.snapshot().await), ["glass-1", "glass-2"]);
    }
}
