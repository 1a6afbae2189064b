//! Conversions of inspection.proto's messages: templates and tasks as stored.

use rovis_proto::rovis::v1 as pb;

use super::common::*;
use crate::store::inspection::{StoredTask, StoredTemplate};

/// A stored template as the contract describes it (without its image).
pub fn template_message(stored: &StoredTemplate) -> pb::InspectionTemplate {
    let [x, y, width, height] = stored.rect;
    pb::InspectionTemplate {
        name: stored.name.clone(),
        description: stored.description.clone(),
        rect: Some(rect(opencv::core::Rect::new(x, y, width, height))),
        source_width: stored.source_size[0] as u32,
        source_height: stored.source_size[1] as u32,
        created_at_ms: stored.created_at_ms,
        sha256: stored.sha256.clone(),
    }
}

/// A stored task as ListTasks describes it: its document's description and each step's name
/// and kind.
pub fn task_info<'a>(
    stored: &StoredTask,
    description: &str,
    steps: impl Iterator<Item = (&'a str, &'a str)>,
) -> pb::TaskInfo {
    pb::TaskInfo {
        name: stored.name.clone(),
        version: stored.version,
        description: description.to_owned(),
        steps: steps
            .map(|(name, kind)| pb::TaskStepInfo {
                name: name.to_owned(),
                kind: kind.to_owned(),
            })
            .collect(),
        created_at_ms: stored.created_at_ms,
    }
}
