//! Template selection: CreateTemplate, ListTemplates, GetTemplate, DeleteTemplate, and the
//! registry's template lookups and quota.

use std::sync::Arc;

use opencv::prelude::*;
use rovis_proto::rovis::v1 as pb;
use rovis_vision::encoding::ImageFormat;
use sha2::{Digest, Sha256};

use super::Inspection;
use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;
use crate::store::inspection::StoredTemplate;

/// Longest template description, characters.
const MAX_DESCRIPTION_CHARS: usize = 200;

fn check_name(name: &str, field: &str) -> Result<(), ServiceError> {
    if crate::config::is_safe_name(name) {
        Ok(())
    } else {
        Err(ServiceError::invalid(
            field,
            format!("'{name}' must be 1..64 lowercase letters, digits, '-' or '_'"),
        ))
    }
}

impl Inspection {
    /// Store work on the blocking pool, its failure mapped once.
    pub(super) async fn db<T: Send + 'static>(
        &self,
        work: impl FnOnce(&mut rusqlite::Connection) -> Result<T, crate::store::StoreError>
        + Send
        + 'static,
    ) -> Result<T, ServiceError> {
        self.store.run(work).await.map_err(ServiceError::from_store)
    }

    fn template(&self, name: &str) -> Result<Arc<StoredTemplate>, ServiceError> {
        let snapshot = self.snapshot();
        snapshot.get(name).cloned().ok_or_else(|| {
            let mut known: Vec<String> = snapshot.keys().cloned().collect();
            known.sort();
            ServiceError::UnknownTemplate {
                name: name.to_owned(),
                known,
            }
        })
    }
}

impl Inspection {
    /// QuotaReached when `max_templates` are stored.
    fn check_template_count(&self, max_templates: usize) -> Result<(), ServiceError> {
        if self.snapshot().len() >= max_templates {
            return Err(ServiceError::QuotaReached {
                what: "templates",
                limit: max_templates,
                key: "storage.max_templates",
            });
        }
        Ok(())
    }

    /// Stores a new template and makes it visible to inspections; ALREADY_EXISTS when the
    /// name is taken (nothing changes then).
    pub(super) async fn insert_template(
        &self,
        row: StoredTemplate,
        cut: opencv::core::Mat,
        max_templates: usize,
    ) -> Result<StoredTemplate, ServiceError> {
        let _write = self.writes.lock().await;
        // Again under the lock: two creations racing for the last place.
        self.check_template_count(max_templates)?;
        let name = row.name.clone();
        let actor = crate::runtime::gate::Caller::current().actor();
        let stored = self
            .db(move |connection| crate::store::inspection::add_template(connection, &row, &actor))
            .await?
            .ok_or(ServiceError::TemplateExists { name })?;
        let [x, y, width, height] = stored.rect;
        // Held decoded as the cut itself, not its PNG decoded again: the task being taught
        // next is likely to use it at once.
        self.cache.put(
            &stored,
            rovis_vision::inspect::Template::new(cut, opencv::core::Rect::new(x, y, width, height)),
        );
        self.swap(|templates| {
            templates.insert(stored.name.clone(), Arc::new(stored.clone()));
        });
        Ok(stored)
    }
}

pub async fn create_template(
    state: &AppState,
    request: &pb::CreateTemplateRequest,
) -> Result<pb::CreateTemplateResponse, ServiceError> {
    check_name(&request.name, "name")?;
    if request.description.chars().count() > MAX_DESCRIPTION_CHARS {
        return Err(ServiceError::invalid(
            "description",
            format!("is longer than {MAX_DESCRIPTION_CHARS} characters"),
        ));
    }
    let rect = request.rect.map(convert::rect_from).ok_or_else(|| {
        ServiceError::invalid("rect", "is required: {x, y, width, height} in image pixels")
    })?;
    let inspection = &state.inspection;
    if inspection.snapshot().contains_key(&request.name) {
        return Err(ServiceError::TemplateExists {
            name: request.name.clone(),
        });
    }
    let quota = &state.config.storage;
    inspection.check_template_count(quota.max_templates)?;
    let pixels = u64::from(rect.width.unsigned_abs()) * u64::from(rect.height.unsigned_abs());
    if pixels > quota.max_template_pixels {
        return Err(ServiceError::invalid(
            "rect",
            format!(
                "is {} x {} = {pixels} pixels, more than storage.max_template_pixels ({}): a \
                 template is a part's feature; cut a smaller one",
                rect.width, rect.height, quota.max_template_pixels
            ),
        ));
    }
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let (name, description) = (request.name.clone(), request.description.clone());
    let (row, cut) = state
        .cpu
        .run(move || template_row(name, description, source.mat()?, rect))
        .await??;
    let stored = inspection
        .insert_template(row, cut, quota.max_templates)
        .await?;
    tracing::info!(template = %stored.name, "inspection template created");
    Ok(convert::template_created(&stored))
}

/// A new template's row (PNG, hash, where it was cut) and the cut itself (CPU work).
pub(super) fn template_row(
    name: String,
    description: String,
    image: &opencv::core::Mat,
    rect: opencv::core::Rect,
) -> Result<(StoredTemplate, opencv::core::Mat), ServiceError> {
    let cut = sources::cut(image, rect, "rect")?;
    let pixels = cut
        .data_bytes()
        .map_err(|error| ServiceError::Internal(error.to_string()))?;
    let sha256 = Sha256::digest(pixels)
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect::<String>();
    let image_png = rovis_vision::encoding::encode(&cut, ImageFormat::Png)
        .map_err(|error| ServiceError::from_vision(error, "source"))?;
    let row = StoredTemplate {
        name,
        description,
        image_png,
        rect: [rect.x, rect.y, rect.width, rect.height],
        source_size: [image.cols(), image.rows()],
        sha256,
        created_at_ms: 0,
    };
    Ok((row, cut))
}

pub fn list_templates(state: &AppState) -> pb::ListTemplatesResponse {
    convert::template_list(
        state
            .inspection
            .listed()
            .values()
            .map(|entry| entry.as_ref()),
    )
}

pub fn get_template(
    state: &AppState,
    request: &pb::GetTemplateRequest,
) -> Result<pb::GetTemplateResponse, ServiceError> {
    let entry = state.inspection.template(&request.name)?;
    Ok(convert::template_with_image(entry.as_ref()))
}

/// The first task with kept versions that name `template`, and those versions: any of them
/// may be activated again, and must then run as it did. Each version's pins list the
/// templates it names (versions from before pins are pinned at start).
async fn task_using(
    state: &AppState,
    template: &str,
) -> Result<Option<(String, Vec<u32>)>, ServiceError> {
    let versions = state
        .inspection
        .db(|connection| crate::store::inspection::task_versions(connection))
        .await?;
    let mut using = versions
        .into_iter()
        .filter(|stored| stored.template_hashes.contains_key(template));
    let Some(first) = using.next() else {
        return Ok(None);
    };
    let mut numbers = vec![first.version];
    numbers.extend(
        using
            .take_while(|stored| stored.name == first.name)
            .map(|stored| stored.version),
    );
    Ok(Some((first.name, numbers)))
}

pub async fn delete_template(
    state: &AppState,
    request: &pb::DeleteTemplateRequest,
) -> Result<pb::DeleteTemplateResponse, ServiceError> {
    let name = request.name.as_str();
    let inspection = &state.inspection;
    let _write = inspection.writes.lock().await;
    inspection.template(name)?;
    if let Some((task, versions)) = task_using(state, name).await? {
        return Err(ServiceError::TemplateInUse {
            name: name.to_owned(),
            task,
            versions,
        });
    }
    let key = name.to_owned();
    let actor = crate::runtime::gate::Caller::current().actor();
    let removed = inspection
        .db(move |connection| crate::store::inspection::remove_template(connection, &key, &actor))
        .await?
        .ok_or_else(|| ServiceError::UnknownTemplate {
            name: name.to_owned(),
            known: Vec::new(),
        })?;
    inspection.swap(|templates| {
        templates.remove(name);
    });
    inspection.cache.forget(name);
    tracing::info!(template = %name, "inspection template deleted");
    Ok(convert::template_deleted(&removed))
}
