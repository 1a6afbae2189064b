//! The World Model's containers: the synthetic fridge (built in while a synthetic camera is
//! configured), those of the config file's `[[containers]]`, and those created through the API
//! (kept in the store). Each entry holds its model's SIFT features, computed once (when it is
//! configured or created, and for a stored one at its first detection), so a detection costs
//! only the frame's side.

use std::collections::BTreeMap;
use std::sync::{Arc, RwLock};

use opencv::imgcodecs;
use rovis_vision::container::ContainerGeometry;

use crate::config::Config;
use crate::error::ServiceError;
use crate::model::container::{ContainerEntry, Origin};
use crate::store::containers::StoredContainer;
use crate::store::{self, Store};

#[derive(Debug)]
pub struct Containers {
    store: Arc<Store>,
    entries: RwLock<BTreeMap<String, Arc<ContainerEntry>>>,
    /// Orders concurrent creations and deletions (store write, then map update).
    writes: tokio::sync::Mutex<()>,
}

impl Containers {
    /// Loads every container (blocking; at startup). A configured model that cannot be read or
    /// has too little texture stops the server with the key to fix; a stored one that no longer
    /// decodes is skipped with an error in the log.
    pub fn load(config: &Config, store: Arc<Store>) -> Result<Self, String> {
        let mut entries = BTreeMap::new();
        #[cfg(feature = "sim")]
        if config
            .cameras
            .iter()
            .any(|camera| camera.synthetic.is_some())
        {
            let label = rovis_sim::fridge_label().map_err(|error| error.to_string())?;
            let fridge = crate::containers::entry::create(
                "fridge".into(),
                "the FRIEND fridge of the synthetic cameras: a label on its back wall, the box its cavity".into(),
                Origin::BuiltIn,
                rovis_sim::fridge_geometry(),
                &label,
            )
            .map_err(|error| error.to_string())?;
            entries.insert(fridge.name.clone(), Arc::new(fridge));
        }
        for (index, container) in config.containers.iter().enumerate() {
            let key = format!("containers[{index}].model");
            let path = container.model.to_string_lossy().into_owned();
            let image = imgcodecs::imread(&path, imgcodecs::IMREAD_COLOR)
                .ok()
                .filter(|image| !opencv::prelude::MatTraitConst::empty(image))
                .ok_or_else(|| format!("{key}: {path} is not a readable PNG or JPEG image"))?;
            let entry = crate::containers::entry::create(
                container.name.clone(),
                container.description.clone(),
                Origin::Config,
                container.geometry(),
                &image,
            )
            .map_err(|error| format!("{key}: {error}"))?;
            if entries.contains_key(&entry.name) {
                return Err(format!(
                    "containers[{index}].name: '{}' is built into rovisd; choose another name",
                    entry.name
                ));
            }
            entries.insert(entry.name.clone(), Arc::new(entry));
        }
        let stored = store
            .with(|connection| store::containers::all(connection))
            .map_err(|error| error.to_string())?;
        for row in stored {
            if entries.contains_key(&row.name) {
                tracing::warn!(
                    container = %row.name,
                    "a stored container has the name of a configured one; the configured one wins"
                );
                continue;
            }
            match from_stored(&row, &store) {
                Ok(entry) => {
                    entries.insert(entry.name.clone(), Arc::new(entry));
                }
                Err(error) => {
                    tracing::error!(container = %row.name, %error, "stored container skipped");
                }
            }
        }
        Ok(Self {
            store,
            entries: RwLock::new(entries),
            writes: tokio::sync::Mutex::new(()),
        })
    }

    pub fn get(&self, name: &str) -> Result<Arc<ContainerEntry>, ServiceError> {
        let entries = self.read();
        entries
            .get(name)
            .cloned()
            .ok_or_else(|| ServiceError::UnknownContainer {
                name: name.to_owned(),
                known: entries.keys().cloned().collect(),
            })
    }

    pub fn all(&self) -> Vec<Arc<ContainerEntry>> {
        self.read().values().cloned().collect()
    }

    /// Stores a new container and makes it available; ALREADY_EXISTS when the name is taken.
    pub async fn add(
        &self,
        mut entry: ContainerEntry,
        max_stored: usize,
    ) -> Result<Arc<ContainerEntry>, ServiceError> {
        let _write = self.writes.lock().await;
        if self.read().contains_key(&entry.name) {
            return Err(ServiceError::ContainerExists { name: entry.name });
        }
        // Again under the lock: two creations racing for the last place.
        self.check_quota(max_stored)?;
        let row = to_stored(&entry);
        let actor = crate::runtime::gate::Caller::current().actor();
        let stored = self
            .store
            .run(move |connection| store::containers::add(connection, &row, &actor))
            .await
            .map_err(ServiceError::from_store)?
            .ok_or_else(|| ServiceError::ContainerExists {
                name: entry.name.clone(),
            })?;
        entry.created_at_ms = stored.created_at_ms;
        let entry = Arc::new(entry);
        self.write().insert(entry.name.clone(), entry.clone());
        Ok(entry)
    }

    /// QuotaReached when `max_stored` containers created through the API are held (built-in
    /// and configured ones are not counted).
    pub fn check_quota(&self, max_stored: usize) -> Result<(), ServiceError> {
        let stored = self
            .read()
            .values()
            .filter(|entry| entry.origin == Origin::Stored)
            .count();
        if stored >= max_stored {
            return Err(ServiceError::QuotaReached {
                what: "containers created through the API",
                limit: max_stored,
                key: "storage.max_containers",
            });
        }
        Ok(())
    }

    /// Deletes a stored container; built-in and configured ones are refused.
    pub async fn remove(&self, name: &str) -> Result<Arc<ContainerEntry>, ServiceError> {
        let _write = self.writes.lock().await;
        let entry = self.get(name)?;
        if entry.origin != Origin::Stored {
            return Err(ServiceError::ContainerReadOnly {
                name: name.to_owned(),
                origin: entry.origin.describe(),
            });
        }
        let key = name.to_owned();
        let actor = crate::runtime::gate::Caller::current().actor();
        self.store
            .run(move |connection| store::containers::remove(connection, &key, &actor))
            .await
            .map_err(ServiceError::from_store)?;
        self.write().remove(name);
        Ok(entry)
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, BTreeMap<String, Arc<ContainerEntry>>> {
        self.entries
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, BTreeMap<String, Arc<ContainerEntry>>> {
        self.entries
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

fn to_stored(entry: &ContainerEntry) -> StoredContainer {
    let local = &entry.geometry.box_in_marker;
    StoredContainer {
        name: entry.name.clone(),
        description: entry.description.clone(),
        model_png: entry.model_png.clone(),
        marker_width_m: entry.geometry.marker_width_m,
        marker_height_m: entry.geometry.marker_height_m,
        box_center_m: local.center_m.into(),
        box_rotation: local.rotation.into(),
        box_size_m: local.size_m.into(),
        model_features: Some(entry.model_features as u32),
        created_at_ms: entry.created_at_ms,
    }
}

/// A stored container, featured lazily. Rows stored before the feature count was kept are
/// featured once here and their count written back, so the next start needs no SIFT either.
fn from_stored(row: &StoredContainer, store: &Store) -> Result<ContainerEntry, String> {
    let geometry = ContainerGeometry {
        marker_width_m: row.marker_width_m,
        marker_height_m: row.marker_height_m,
        box_in_marker: rovis_vision::container::box_roi::BoxPose {
            center_m: row.box_center_m.into(),
            rotation: row.box_rotation.into(),
            size_m: row.box_size_m.into(),
        },
    };
    let stored = |features: usize| {
        ContainerEntry::stored(
            row.name.clone(),
            row.description.clone(),
            geometry,
            row.model_png.clone(),
            features,
            row.created_at_ms,
        )
        .map_err(|error| format!("model image: {error}"))
    };
    if let Some(features) = row.model_features {
        return stored(features as usize);
    }
    let mut entry = stored(0)?;
    let features = crate::containers::entry::marker(&entry)
        .map_err(|error| error.to_string())?
        .feature_count();
    entry.model_features = features;
    if let Err(error) =
        store.with(|connection| store::containers::set_features(connection, &row.name, features))
    {
        tracing::warn!(container = %row.name, %error, "feature count not kept; counted again at the next start");
    }
    Ok(entry)
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::config::Overrides;

    fn sample(name: &str) -> String {
        format!(
            "{}/../tests/data/opencv-samples/{name}",
            env!("CARGO_MANIFEST_DIR")
        )
    }

    /// A config file with no cameras and one `[[containers]]` entry using `model`.
    fn config_with_container(model: &str, name: &str) -> Result<Config, String> {
        let directory = tempfile::tempdir().map_err(|error| error.to_string())?;
        let path = directory.path().join("rovis.toml");
        std::fs::write(
            &path,
            format!(
                r#"
                cameras = []
                [[containers]]
                name = "{name}"
                model = "{model}"
                marker_size_m = [0.12, 0.17]
                box_center_m = [0.0, 0.0, 0.03]
                box_size_m = [0.12, 0.17, 0.06]
                "#
            ),
        )
        .map_err(|error| error.to_string())?;
        Config::load(Some(&path), &BTreeMap::new(), &Overrides::default())
            .map_err(|error| error.to_string())
    }

    #[test]
    fn configured_containers_load_with_their_features_and_no_fridge_without_a_synthetic_camera() {
        let config = config_with_container(&sample("box.png"), "cereal").unwrap();
        let store = Arc::new(Store::in_memory().unwrap());
        let containers = Containers::load(&config, store).unwrap();
        let names: Vec<String> = containers
            .all()
            .iter()
            .map(|entry| entry.name.clone())
            .collect();
        assert_eq!(names, ["cereal"]);
        let cereal = containers.get("cereal").unwrap();
        assert_eq!(cereal.origin, Origin::Config);
        assert!(cereal.model_features >= rovis_vision::container::MIN_MODEL_FEATURES);
        assert_eq!(
            crate::containers::entry::marker(&cereal)
                .unwrap()
                .feature_count(),
            cereal.model_features
        );
        assert_eq!(cereal.geometry.marker_height_m, 0.17);
    }

    /// No cameras, no configured containers: only what the store holds.
    fn bare_config() -> Config {
        let directory = tempfile::tempdir().unwrap();
        let path = directory.path().join("rovis.toml");
        std::fs::write(&path, "cameras = []\n").unwrap();
        Config::load(Some(&path), &BTreeMap::new(), &Overrides::default()).unwrap()
    }

    fn cereal_box() -> ContainerEntry {
        let image = imgcodecs::imread(sample("box.png").as_str(), imgcodecs::IMREAD_COLOR).unwrap();
        let geometry = ContainerGeometry {
            marker_width_m: 0.12,
            marker_height_m: 0.17,
            box_in_marker: rovis_vision::container::box_roi::BoxPose {
                center_m: [0.0, 0.0, 0.03].into(),
                rotation: [0.0, 0.0, 0.0].into(),
                size_m: [0.12, 0.17, 0.06].into(),
            },
        };
        crate::containers::entry::create(
            "cereal".into(),
            "".into(),
            Origin::Stored,
            geometry,
            &image,
        )
        .unwrap()
    }

    #[tokio::test]
    async fn stored_containers_come_back_unfeatured_until_first_used() {
        let directory = tempfile::tempdir().unwrap();
        let created = {
            let store = Arc::new(Store::open(directory.path()).unwrap());
            let containers = Containers::load(&bare_config(), store).unwrap();
            containers.add(cereal_box(), 4).await.unwrap()
        };
        let store = Arc::new(Store::open(directory.path()).unwrap());
        let containers = Containers::load(&bare_config(), store).unwrap();
        let cereal = containers.get("cereal").unwrap();
        assert!(
            !crate::containers::entry::is_featured(&cereal),
            "a start runs no SIFT for stored containers"
        );
        assert_eq!(cereal.model_features, created.model_features);
        assert_eq!(cereal.model_size, created.model_size);
        let model = crate::containers::entry::marker(&cereal).unwrap();
        assert_eq!(model.feature_count(), created.model_features);
        assert_eq!((model.width(), model.height()), created.model_size);
        assert!(crate::containers::entry::is_featured(&cereal));
    }

    #[tokio::test]
    async fn containers_stored_before_the_count_was_kept_are_counted_once() {
        let directory = tempfile::tempdir().unwrap();
        let created = {
            let store = Arc::new(Store::open(directory.path()).unwrap());
            let containers = Containers::load(&bare_config(), store.clone()).unwrap();
            let created = containers.add(cereal_box(), 4).await.unwrap();
            store
                .with(|connection| {
                    connection
                        .execute("UPDATE container SET model_features = NULL", [])
                        .map(|_| ())
                        .map_err(store::StoreError::from)
                })
                .unwrap();
            created
        };
        let store = Arc::new(Store::open(directory.path()).unwrap());
        let containers = Containers::load(&bare_config(), store.clone()).unwrap();
        let cereal = containers.get("cereal").unwrap();
        assert!(
            crate::containers::entry::is_featured(&cereal),
            "featured at start, the old way"
        );
        assert_eq!(cereal.model_features, created.model_features);
        let rows = store
            .with(|connection| store::containers::all(connection))
            .unwrap();
        assert_eq!(rows[0].model_features, Some(created.model_features as u32));
    }

    #[test]
    fn bad_configured_containers_are_named_by_key() {
        let error = config_with_container("/nowhere/label.png", "cereal").unwrap_err();
        assert!(error.contains("containers[0].model"), "{error}");
        let error = config_with_container(&sample("box.png"), "../cereal").unwrap_err();
        assert!(error.contains("containers[0].name"), "{error}");
        // A file that exists but is not an image is caught when the server loads it.
        let config = config_with_container(&sample("stereo_calib.xml"), "cereal").unwrap();
        let error = Containers::load(&config, Arc::new(Store::in_memory().unwrap())).unwrap_err();
        assert!(error.contains("containers[0].model"), "{error}");
    }
}
