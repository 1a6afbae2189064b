//! The World Model's object classes as the recogniser sees them: built-in reference examples
//! plus the examples users taught, persisted in the store. Requests take a snapshot of the
//! classifier (an `Arc`), so teaching never blocks or changes a request already running.

use std::sync::{Arc, Mutex, RwLock};

use rovis_vision::segment::ObjectClass;
use rovis_vision::segment::{ShapeClassifier, ShapeFeatures};

use crate::store::{self, Store, StoreError, StoredExample};

#[derive(Debug)]
pub struct ObjectClasses {
    built_in: Vec<(ObjectClass, ShapeFeatures)>,
    noise_distance: f64,
    store: Arc<Store>,
    /// Taught examples in id order; the lock also orders concurrent changes.
    taught: Mutex<Vec<StoredExample>>,
    classifier: RwLock<Arc<ShapeClassifier>>,
}

impl ObjectClasses {
    /// The built-in references and every example in the store (blocking; at startup).
    pub fn load(
        built_in: Vec<(ObjectClass, ShapeFeatures)>,
        noise_distance: f64,
        store: Arc<Store>,
    ) -> Result<Self, StoreError> {
        let taught = store.with(|connection| store::examples::all(connection))?;
        let classifier = RwLock::new(Arc::new(build(&built_in, &taught, noise_distance)));
        Ok(Self {
            built_in,
            noise_distance,
            store,
            taught: Mutex::new(taught),
            classifier,
        })
    }

    /// The classifier as of now.
    pub fn classifier(&self) -> Arc<ShapeClassifier> {
        self.classifier
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    pub fn built_in(&self) -> &[(ObjectClass, ShapeFeatures)] {
        &self.built_in
    }

    pub fn taught(&self) -> Vec<StoredExample> {
        self.lock_taught().clone()
    }

    pub fn taught_count(&self) -> usize {
        self.lock_taught().len()
    }

    /// Stores an example and adds it to the classifier; returns it and how many examples of
    /// its class are now known, or `None` when `limit` examples are taught already.
    pub async fn teach(
        &self,
        class: ObjectClass,
        features: ShapeFeatures,
        note: String,
        limit: usize,
    ) -> Result<Option<(StoredExample, usize)>, StoreError> {
        let actor = crate::runtime::gate::Caller::current().actor();
        let Some(stored) = self
            .store
            .run(move |connection| {
                store::examples::add(connection, class, &features, &note, limit, &actor)
            })
            .await?
        else {
            return Ok(None);
        };
        let mut taught = self.lock_taught();
        taught.push(stored.clone());
        taught.sort_by_key(|example| example.id);
        self.rebuild(&taught);
        let count = self
            .built_in
            .iter()
            .filter(|(known, _)| *known == class)
            .count()
            + taught
                .iter()
                .filter(|example| example.class == class)
                .count();
        Ok(Some((stored, count)))
    }

    /// Removes a taught example; `None` when there is none with that id.
    pub async fn forget(&self, id: u64) -> Result<Option<StoredExample>, StoreError> {
        let actor = crate::runtime::gate::Caller::current().actor();
        let removed = self
            .store
            .run(move |connection| store::examples::remove(connection, id, &actor))
            .await?;
        if removed.is_some() {
            let mut taught = self.lock_taught();
            taught.retain(|example| example.id != id);
            self.rebuild(&taught);
        }
        Ok(removed)
    }

    fn lock_taught(&self) -> std::sync::MutexGuard<'_, Vec<StoredExample>> {
        self.taught
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn rebuild(&self, taught: &[StoredExample]) {
        let classifier = Arc::new(build(&self.built_in, taught, self.noise_distance));
        *self
            .classifier
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = classifier;
    }
}

fn build(
    built_in: &[(ObjectClass, ShapeFeatures)],
    taught: &[StoredExample],
    noise_distance: f64,
) -> ShapeClassifier {
    let mut references = built_in.to_vec();
    references.extend(
        taught
            .iter()
            .map(|example| (example.class, example.features)),
    );
    ShapeClassifier::new(references, noise_distance)
}
