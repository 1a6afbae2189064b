//! Assembly inspection: templates (cut from frames, kept in the store, decoded when first used
//! and held within a pixel budget), task documents with their versions, Inspect, which runs a task's steps on the CPU
//! pool, online monitoring (at a rate or on triggers), and each task's recent results.

mod archive;
pub mod document;
mod feed;
mod gate;
mod golden;
mod history;
mod inspect;
mod monitor;
mod paging;
mod replay;
mod startup;
mod tasks;
mod template_cache;
mod templates;
mod trial;
#[cfg(feature = "sim")]
mod workcell_demo;

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, RwLock};

use crate::store::inspection::StoredTemplate;
use crate::store::{self, Store, StoreError};

pub use crate::store::archive::Query as ArchiveFilter;
pub use feed::{FeedEvent, ResultFeed};
pub use golden::{delete_golden_image, list_golden_images, put_golden_image};
pub use history::{get_inspection_result, list_inspection_results};
pub use inspect::{inspect, prepare_task};
pub use monitor::{check_label, monitor, trigger};
pub use replay::{
    archived_frame_png, delete_archived_results, filter_archived_results, find_result,
    list_archived_results, replay_inspection,
};
pub use startup::apply_at_start;
pub use tasks::{
    activate_task, delete_task, get_task, list_step_kinds, list_tasks, put_task, put_task_named,
};
pub use templates::{create_template, delete_template, get_template, list_templates};
#[cfg(feature = "sim")]
pub use workcell_demo::{BUILT_IN_TASKS, built_in_tasks};

type Snapshot = Arc<HashMap<String, Arc<StoredTemplate>>>;

#[derive(Debug)]
pub struct Inspection {
    store: Arc<Store>,
    templates: RwLock<Snapshot>,
    /// The templates inspections used lately, decoded.
    cache: Arc<template_cache::TemplateCache>,
    /// Orders template creation and deletion (store write, then snapshot swap).
    writes: tokio::sync::Mutex<()>,
    /// Results kept per task; 0: no history.
    history_per_task: u32,
    /// Versions kept per task (the newest always).
    task_versions_kept: u32,
    history_failures: history::HistoryFailures,
    triggers: monitor::Triggers,
    /// Tells a task's running monitors of its activations and its deletion.
    changes: monitor::TaskChanges,
    /// Every result, to in-process listeners (the OPC UA server).
    pub results: ResultFeed,
    /// Production results kept with their frames, for replays.
    archive: archive::Archive,
}

impl Inspection {
    /// Loads the stored templates (blocking; at startup) without decoding them: one whose PNG
    /// header no longer gives its size is skipped with an error in the log; one that fails
    /// later, in its decoding, fails the inspections that use it.
    pub fn load(
        store: Arc<Store>,
        config: &crate::config::InspectionConfig,
        decoded_template_pixels: u64,
        decoded_gauge: prometheus::IntGauge,
        archive_metrics: crate::runtime::metrics::ArchiveMetrics,
    ) -> Result<Self, StoreError> {
        let stored = store.with(|connection| store::inspection::templates(connection))?;
        let mut templates = HashMap::new();
        for row in stored {
            let [_, _, width, height] = row.rect;
            match rovis_vision::encoding::claimed_size(&row.image_png) {
                Ok(size) if size == (width.unsigned_abs(), height.unsigned_abs()) => {
                    templates.insert(row.name.clone(), Arc::new(row));
                }
                _ => {
                    tracing::error!(template = %row.name, "stored template is not its PNG any more; skipped")
                }
            }
        }
        let archive = archive::Archive::start(
            store.clone(),
            config.archive_max_mb,
            config.archive_queue,
            archive_metrics,
        )?;
        Ok(Self {
            store,
            archive,
            templates: RwLock::new(Arc::new(templates)),
            cache: Arc::new(template_cache::TemplateCache::new(
                decoded_template_pixels,
                decoded_gauge,
            )),
            writes: tokio::sync::Mutex::new(()),
            history_per_task: config.history_per_task,
            task_versions_kept: config.task_versions_kept,
            history_failures: history::HistoryFailures::default(),
            triggers: monitor::Triggers::default(),
            changes: monitor::TaskChanges::default(),
            results: ResultFeed::default(),
        })
    }

    pub fn snapshot(&self) -> Snapshot {
        self.templates
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    fn swap(&self, change: impl FnOnce(&mut HashMap<String, Arc<StoredTemplate>>)) {
        let mut guard = self
            .templates
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut next = (**guard).clone();
        change(&mut next);
        *guard = Arc::new(next);
    }

    /// The templates in name order.
    pub fn listed(&self) -> BTreeMap<String, Arc<StoredTemplate>> {
        self.snapshot()
            .iter()
            .map(|(name, entry)| (name.clone(), entry.clone()))
            .collect()
    }
}
