//! What a stored template gives the same way at every inspection, kept with it: its forms
//! turned and reduced for a search range, its own circle for a circle check, itself
//! preprocessed for a colour difference. Keyed by the parameters that make them, a few per
//! template, the oldest dropped first.

use std::sync::{Arc, Mutex};

use crate::VisionError;

/// Values derived once per key; a value is made outside the lock, so two first uses at once
/// both make it and one is kept.
#[derive(Debug)]
pub struct Memo<K, V> {
    entries: Mutex<Vec<(K, Arc<V>)>>,
}

impl<K, V> Default for Memo<K, V> {
    fn default() -> Self {
        Self {
            entries: Mutex::new(Vec::new()),
        }
    }
}

/// Keys a memo keeps: a template serves one or two steps, each with its own parameters.
const KEPT: usize = 4;

impl<K, V> Memo<K, V> {
    fn entries(&self) -> std::sync::MutexGuard<'_, Vec<(K, Arc<V>)>> {
        self.entries
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// What the kept values hold, by `size` of each.
    pub fn total(&self, size: impl Fn(&V) -> u64) -> u64 {
        self.entries().iter().map(|(_, value)| size(value)).sum()
    }

    /// Drops every kept value (a user still holding one keeps it until done).
    pub fn clear(&self) {
        self.entries().clear();
    }
}

impl<K: PartialEq, V> Memo<K, V> {
    pub fn get_or_make(
        &self,
        key: K,
        make: impl FnOnce() -> Result<V, VisionError>,
    ) -> Result<Arc<V>, VisionError> {
        if let Some((_, value)) = self.entries().iter().find(|(kept, _)| *kept == key) {
            return Ok(value.clone());
        }
        let value = Arc::new(make()?);
        let mut entries = self.entries();
        if entries.len() == KEPT {
            entries.remove(0);
        }
        entries.push((key, value.clone()));
        Ok(value)
    }
}
