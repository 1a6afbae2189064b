//! ContainerService's catalogue calls: CreateContainer, ListContainers, GetContainer and
//! DeleteContainer.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;

use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::model::container::Origin;
use crate::state::AppState;

/// Longest description kept, in characters.
const MAX_DESCRIPTION_CHARS: usize = 200;

pub async fn create_container(
    state: &AppState,
    request: &pb::CreateContainerRequest,
) -> Result<pb::CreateContainerResponse, ServiceError> {
    if !crate::config::is_safe_name(&request.name) {
        return Err(ServiceError::invalid(
            "name",
            format!(
                "'{}' must be 1..64 lowercase letters, digits, '-' or '_'",
                request.name
            ),
        ));
    }
    if request.description.chars().count() > MAX_DESCRIPTION_CHARS {
        return Err(ServiceError::invalid(
            "description",
            format!("is longer than {MAX_DESCRIPTION_CHARS} characters"),
        ));
    }
    let box_in_marker = convert::box_pose(
        request.r#box.as_ref().ok_or_else(|| {
            ServiceError::invalid(
                "box",
                "is required: {centerM, sizeM[, rotation]} in the marker's frame",
            )
        })?,
        "box",
    )?;
    let geometry = rovis_vision::container::ContainerGeometry {
        marker_width_m: request.marker_width_m,
        marker_height_m: request.marker_height_m,
        box_in_marker,
    }
    .validated()
    .map_err(|error| ServiceError::from_vision_params(error, "model"))?;
    // Refused before a frame is waited for.
    if state.containers.get(&request.name).is_ok() {
        return Err(ServiceError::ContainerExists {
            name: request.name.clone(),
        });
    }
    let max_stored = state.config.storage.max_containers;
    state.containers.check_quota(max_stored)?;
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let region = request.region.map(convert::rect_from);
    let (name, description) = (request.name.clone(), request.description.clone());
    let entry = state
        .cpu
        .run(move || {
            let image = source.mat()?;
            let cut;
            let model = match region {
                Some(region) => {
                    cut = sources::cut(image, region, "region")?;
                    &cut
                }
                None => image,
            };
            crate::containers::entry::create(name, description, Origin::Stored, geometry, model)
                .map_err(|error| ServiceError::from_vision(error, "source"))
        })
        .await??;
    let entry = state.containers.add(entry, max_stored).await?;
    tracing::info!(
        container = %entry.name,
        features = entry.model_features,
        "container created"
    );
    Ok(convert::container_created(&entry))
}

pub fn list_containers(state: &AppState) -> pb::ListContainersResponse {
    convert::container_list(state.containers.all().iter().map(|entry| entry.as_ref()))
}

pub fn get_container(
    state: &AppState,
    request: &pb::GetContainerRequest,
) -> Result<pb::GetContainerResponse, ServiceError> {
    let name = request.name.as_str();
    let entry = state.containers.get(name)?;
    Ok(convert::container_with_model(&entry))
}

pub async fn delete_container(
    state: &AppState,
    request: &pb::DeleteContainerRequest,
) -> Result<pb::DeleteContainerResponse, ServiceError> {
    let name = request.name.as_str();
    let removed = state.containers.remove(name).await?;
    tracing::info!(container = %removed.name, "container deleted");
    Ok(convert::container_deleted(&removed))
}
