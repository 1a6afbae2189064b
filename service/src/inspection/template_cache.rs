//! The decoded templates, held within a pixel budget.
//!
//! A stored template is kept in memory as its PNG only; inspections need it decoded, and the
//! searches derive rotated and reduced copies from it (`rovis_vision::inspect::Template`'s
//! memos), which cost a multiple of its pixels. Decoding every stored template at start and
//! keeping it would make memory grow with the store (64 templates of 4 MP are about 0.8 GB
//! before their derived copies) and slow every start. Instead a template is decoded when an
//! inspection first needs it and kept while the templates decoded together stay within
//! `storage.decoded_template_pixels`, their derived copies counted with them; past it, the
//! derived copies are dropped first, then the least recently used templates (an inspection
//! running with one keeps its copy until it ends), each made again when next needed.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, PoisonError};

use opencv::core::Rect;
use prometheus::IntGauge;
use rovis_vision::inspect::Template;

use crate::error::ServiceError;
use crate::store::inspection::StoredTemplate;

#[derive(Debug)]
pub struct TemplateCache {
    /// Pixels of the templates kept decoded together, at most (the one just decoded is kept
    /// even when it alone is larger).
    budget: u64,
    state: Mutex<CacheState>,
    /// `rovis_templates_decoded_pixels`, kept equal to the pixels held.
    gauge: IntGauge,
}

#[derive(Debug, Default)]
struct CacheState {
    entries: HashMap<String, Cached>,
    resident_pixels: u64,
    /// Counts uses, to find the least recently used entry.
    clock: u64,
    decodes: u64,
}

#[derive(Debug)]
struct Cached {
    template: Arc<Template>,
    /// The stored template it was decoded from: a template deleted and created again under
    /// the same name is another one.
    sha256: String,
    pixels: u64,
    last_used: u64,
}

impl TemplateCache {
    pub fn new(budget: u64, gauge: IntGauge) -> Self {
        gauge.set(0);
        Self {
            budget,
            state: Mutex::new(CacheState::default()),
            gauge,
        }
    }

    fn show(&self, state: &CacheState) {
        self.gauge
            .set(i64::try_from(state.resident_pixels).unwrap_or(i64::MAX));
    }

    fn state(&self) -> std::sync::MutexGuard<'_, CacheState> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The decoded template, decoded now when it is not held (CPU work: call it on the CPU
    /// pool). A stored PNG that no longer decodes is the store's fault, reported as internal.
    pub fn get(&self, stored: &StoredTemplate) -> Result<Arc<Template>, ServiceError> {
        {
            let mut state = self.state();
            state.clock += 1;
            let now = state.clock;
            if let Some(cached) = state
                .entries
                .get_mut(&stored.name)
                .filter(|cached| cached.sha256 == stored.sha256)
            {
                cached.last_used = now;
                return Ok(cached.template.clone());
            }
        }
        // Decoded outside the lock: two inspections missing the same template at once both
        // decode it, and the second keeps its own copy, which costs time, not correctness.
        let image = rovis_vision::encoding::decode(&stored.image_png).map_err(|error| {
            ServiceError::Internal(format!(
                "stored template '{}' no longer decodes as a PNG ({error}); delete it and cut it again",
                stored.name
            ))
        })?;
        let [x, y, width, height] = stored.rect;
        let template = Template::new(image, Rect::new(x, y, width, height));
        self.state().decodes += 1;
        Ok(self.put(stored, template))
    }

    /// Holds a template decoded elsewhere (a new template's cut) and gives it back shared.
    pub fn put(&self, stored: &StoredTemplate, template: Template) -> Arc<Template> {
        let template = Arc::new(template);
        let mut state = self.state();
        state.clock += 1;
        let cached = Cached {
            template: template.clone(),
            sha256: stored.sha256.clone(),
            // Counted by `account` below.
            pixels: 0,
            last_used: state.clock,
        };
        state.entries.insert(stored.name.clone(), cached);
        self.account(&mut state, &stored.name);
        template
    }

    /// Counts what every held template holds now (the copies inspections derived from it
    /// since the last count included) and brings the cache back within its budget: first by
    /// dropping the derived copies (made again when next needed), then the least recently used
    /// templates other than `keep` (the one being handed out).
    fn account(&self, state: &mut CacheState, keep: &str) {
        let recount = |state: &mut CacheState| {
            for cached in state.entries.values_mut() {
                cached.pixels = cached.template.resident_pixels();
            }
            state.resident_pixels = state.entries.values().map(|cached| cached.pixels).sum();
        };
        recount(state);
        if state.resident_pixels > self.budget {
            for cached in state.entries.values() {
                cached.template.forget_derived();
            }
            recount(state);
        }
        while state.resident_pixels > self.budget {
            let oldest = state
                .entries
                .iter()
                .filter(|(name, _)| **name != keep)
                .min_by_key(|(_, cached)| cached.last_used)
                .map(|(name, _)| name.clone());
            let Some(oldest) = oldest else { break };
            if let Some(dropped) = state.entries.remove(&oldest) {
                state.resident_pixels -= dropped.pixels;
            }
        }
        self.show(state);
    }

    /// [`TemplateCache::account`] when an inspection ends, so that the copies it derived are
    /// never held beyond the budget, nor shown as less.
    pub fn settle(&self) {
        let mut state = self.state();
        self.account(&mut state, "");
    }

    /// Drops a deleted template.
    pub fn forget(&self, name: &str) {
        let mut state = self.state();
        if let Some(dropped) = state.entries.remove(name) {
            state.resident_pixels -= dropped.pixels;
        }
        self.show(&state);
    }

    /// Pixels of the templates held decoded now.
    #[cfg(test)]
    pub fn resident_pixels(&self) -> u64 {
        self.state().resident_pixels
    }

    /// Templates decoded from their PNG since start.
    #[cfg(test)]
    pub fn decodes(&self) -> u64 {
        self.state().decodes
    }
}

#[cfg(test)]
mod tests {
    use opencv::prelude::*;

    use super::*;
    use opencv::core::{CV_8UC3, Scalar};

    fn stored(name: &str, side: i32, shade: f64) -> StoredTemplate {
        let image =
            Mat::new_rows_cols_with_default(side, side, CV_8UC3, Scalar::all(shade)).unwrap();
        StoredTemplate {
            name: name.to_owned(),
            description: String::new(),
            image_png: rovis_vision::encoding::encode(
                &image,
                rovis_vision::encoding::ImageFormat::Png,
            )
            .unwrap(),
            rect: [0, 0, side, side],
            source_size: [side, side],
            sha256: format!("{name}-{shade}"),
            created_at_ms: 0,
        }
    }

    #[test]
    fn templates_are_decoded_once_while_they_fit_and_again_after_being_dropped() {
        // Room for two 10x10 templates, not three.
        let cache = TemplateCache::new(250, IntGauge::new("pixels", "test").unwrap());
        let (a, b, c) = (
            stored("a", 10, 10.0),
            stored("b", 10, 20.0),
            stored("c", 10, 30.0),
        );
        assert_eq!(
            cache
                .get(&a)
                .unwrap()
                .image
                .at_2d::<opencv::core::Vec3b>(5, 5)
                .unwrap()[0],
            10
        );
        cache.get(&b).unwrap();
        cache.get(&a).unwrap();
        assert_eq!((cache.decodes(), cache.resident_pixels()), (2, 200));
        // c pushes out b, the least recently used; a stays.
        cache.get(&c).unwrap();
        assert_eq!(cache.resident_pixels(), 200);
        cache.get(&a).unwrap();
        assert_eq!(cache.decodes(), 3, "a was still held");
        let again = cache.get(&b).unwrap();
        assert_eq!(
            cache.decodes(),
            4,
            "b had been dropped and is decoded again"
        );
        assert_eq!(
            again.image.at_2d::<opencv::core::Vec3b>(5, 5).unwrap()[0],
            20
        );
        assert!(cache.resident_pixels() <= 250);
    }

    #[test]
    fn a_template_larger_than_the_budget_is_still_served_and_a_recreated_one_is_not_confused() {
        let cache = TemplateCache::new(50, IntGauge::new("pixels", "test").unwrap());
        let big = stored("big", 10, 40.0);
        cache.get(&big).unwrap();
        assert_eq!(cache.resident_pixels(), 100, "the newest one is kept");
        let recreated = stored("big", 10, 90.0);
        let decoded = cache.get(&recreated).unwrap();
        assert_eq!(
            decoded.image.at_2d::<opencv::core::Vec3b>(5, 5).unwrap()[0],
            90
        );
        assert_eq!(cache.resident_pixels(), 100, "it replaced its namesake");
        cache.forget("big");
        assert_eq!(cache.resident_pixels(), 0);
    }

    /// A rotation search keeps a turned pyramid per angle with its template: hundreds of times
    /// the template for a fine range. Those copies count against the budget too.
    #[test]
    fn turned_copies_count_against_the_budget_and_are_dropped_beyond_it() {
        use rovis_vision::inspect::{LocateParams, RotationSearch, locate::locate_template};
        let cache = TemplateCache::new(200_000, IntGauge::new("pixels", "test").unwrap());
        let template = stored("turned", 100, 50.0);
        let frame = Mat::new_rows_cols_with_default(400, 400, CV_8UC3, Scalar::all(60.0)).unwrap();
        for radius_px in [61, 62, 63] {
            let held = cache.get(&template).unwrap();
            let params = LocateParams {
                radius_px,
                rotation: Some(RotationSearch {
                    max_deg: 20.0,
                    step_deg: 0.1,
                }),
                ..LocateParams::default()
            };
            locate_template(
                &frame,
                &held,
                opencv::core::Point::new(100, 100),
                &params,
                &rovis_vision::Cancel::never(),
            )
            .unwrap();
            assert!(
                held.resident_pixels() > 200_000,
                "401 turned copies of a 100x100 template: {}",
                held.resident_pixels()
            );
            // As an inspection ends: over the budget, the copies are dropped, the template kept.
            cache.settle();
            assert!(
                cache.resident_pixels() <= 200_000,
                "{}",
                cache.resident_pixels()
            );
            assert_eq!(held.resident_pixels(), 10_000, "only the template is left");
        }
        assert_eq!(cache.decodes(), 1, "the template itself stayed decoded");
        // Counted at the next use too.
        let held = cache.get(&template).unwrap();
        assert_eq!(held.resident_pixels(), 10_000);
    }

    #[test]
    fn a_stored_png_that_no_longer_decodes_is_an_error_naming_the_template() {
        let cache = TemplateCache::new(1_000, IntGauge::new("pixels", "test").unwrap());
        let mut broken = stored("ring", 10, 10.0);
        broken.image_png.truncate(20);
        let error = cache.get(&broken).unwrap_err().to_string();
        assert!(
            error.contains("'ring'") && error.contains("cut it again"),
            "{error}"
        );
        assert_eq!(cache.resident_pixels(), 0);
    }
}
