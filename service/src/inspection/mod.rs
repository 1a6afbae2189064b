//! Assembly inspection: templates (cut from frames, kept in the store and decoded once into
//! memory), task documents with their versions, Inspect, which runs a task's steps on the CPU
//! pool, online monitoring (at a rate or on triggers), and each task's recent results.

pub mod document;
mod feed;
mod history;
mod inspect;
mod monitor;
mod startup;
mod tasks;
mod templates;

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, RwLock};

use opencv::core::{Rect, Vector};
use opencv::imgcodecs;
use rovis_vision::inspect::Template;

use crate::store::inspection::StoredTemplate;
use crate::store::{self, Store, StoreError};

pub use feed::ResultFeed;
pub use history::{get as get_result, list as list_results};
pub use inspect::{inspect, prepare_task};
pub use monitor::{check_label, monitor, trigger};
pub use startup::{BUILT_IN_TASKS, apply_at_start, built_in_tasks};
pub use tasks::{delete_task, get_task, list_tasks, put_task};
pub use templates::{create_template, delete_template, get_template, list_templates};

/// A template as inspections use it, with what the API shows of it.
#[derive(Debug)]
pub struct TemplateEntry {
    pub stored: StoredTemplate,
    pub template: Template,
}

/// The templates, as a snapshot inspections take without blocking changes.
type Snapshot = Arc<HashMap<String, Arc<TemplateEntry>>>;

#[derive(Debug)]
pub struct Inspection {
    store: Arc<Store>,
    templates: RwLock<Snapshot>,
    /// Orders template creation and deletion (store write, then snapshot swap).
    writes: tokio::sync::Mutex<()>,
    /// Results kept per task; 0: no history.
    history_per_task: u32,
    /// Versions kept per task (the newest always).
    task_versions_kept: u32,
    history_failures: history::HistoryFailures,
    triggers: monitor::Triggers,
    /// Every result, to in-process listeners (the OPC UA server).
    pub results: ResultFeed,
}

impl Inspection {
    /// Loads and decodes every stored template (blocking; at startup). One that no longer
    /// decodes is skipped with an error in the log.
    pub fn load(
        store: Arc<Store>,
        config: &crate::config::InspectionConfig,
    ) -> Result<Self, StoreError> {
        let stored = store.with(|connection| store::inspection::templates(connection))?;
        let mut templates = HashMap::new();
        for row in stored {
            match decode(&row) {
                Some(entry) => {
                    templates.insert(row.name.clone(), Arc::new(entry));
                }
                None => {
                    tracing::error!(template = %row.name, "stored template does not decode; skipped")
                }
            }
        }
        Ok(Self {
            store,
            templates: RwLock::new(Arc::new(templates)),
            writes: tokio::sync::Mutex::new(()),
            history_per_task: config.history_per_task,
            task_versions_kept: config.task_versions_kept,
            history_failures: history::HistoryFailures::default(),
            triggers: monitor::Triggers::default(),
            results: ResultFeed::default(),
        })
    }

    pub fn snapshot(&self) -> Snapshot {
        self.templates
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    }

    fn swap(&self, change: impl FnOnce(&mut HashMap<String, Arc<TemplateEntry>>)) {
        let mut guard = self
            .templates
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut next = (**guard).clone();
        change(&mut next);
        *guard = Arc::new(next);
    }

    /// The templates in name order.
    pub fn listed(&self) -> BTreeMap<String, Arc<TemplateEntry>> {
        self.snapshot()
            .iter()
            .map(|(name, entry)| (name.clone(), entry.clone()))
            .collect()
    }
}

fn decode(row: &StoredTemplate) -> Option<TemplateEntry> {
    let image = imgcodecs::imdecode(
        &Vector::<u8>::from_slice(&row.image_png),
        imgcodecs::IMREAD_COLOR,
    )
    .ok()
    .filter(|image| !opencv::prelude::MatTraitConst::empty(image))?;
    let [x, y, width, height] = row.rect;
    Some(TemplateEntry {
        stored: row.clone(),
        template: Template::new(image, Rect::new(x, y, width, height)),
    })
}
