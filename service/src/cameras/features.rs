//! GenICam discovery and features, shared by the gRPC and HTTP handlers (in protobuf terms,
//! as `describe` is). Feature requests go to the camera's actor, which owns the device: they
//! are answered between captures, on the camera's own thread.

use rovis_proto::rovis::v1 as pb;

use crate::cameras::FeatureRequest;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// Every GenICam device the host sees. Discovery blocks for about a second (GigE Vision's
/// broadcast wait), on a blocking thread.
pub async fn discover_devices() -> Result<pb::DiscoverDevicesResponse, ServiceError> {
    let devices = tokio::task::spawn_blocking(rovis_genicam::discover)
        .await
        .map_err(|error| ServiceError::Internal(format!("discovery failed: {error}")))?;
    Ok(convert::discovered_devices(devices))
}

pub async fn list_features(
    state: &AppState,
    request: &pb::ListFeaturesRequest,
) -> Result<pb::ListFeaturesResponse, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    let features = camera.features(FeatureRequest::List).await?;
    Ok(convert::camera_features(&request.camera_id, features))
}

pub async fn get_feature(
    state: &AppState,
    request: &pb::GetFeatureRequest,
) -> Result<pb::CameraFeature, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    let name = feature_name(&request.name)?;
    one(camera.features(FeatureRequest::Get(name)).await?)
}

pub async fn set_feature(
    state: &AppState,
    request: &pb::SetFeatureRequest,
) -> Result<pb::CameraFeature, ServiceError> {
    let camera = state.cameras.get(&request.camera_id)?;
    let name = feature_name(&request.name)?;
    let feature_request = match (request.execute, request.value.as_ref()) {
        (true, None) => FeatureRequest::Execute(name),
        (true, Some(_)) => {
            return Err(ServiceError::invalid(
                "execute",
                "executes a command feature, which takes no value: give one or the other",
            ));
        }
        (false, value) => FeatureRequest::Set(name, convert::feature_value_from(value)?),
    };
    one(camera.features(feature_request).await?)
}

/// A feature name as GenICam writes them: letters, digits and '_', at most 128.
fn feature_name(name: &str) -> Result<String, ServiceError> {
    let valid = !name.is_empty()
        && name.len() <= 128
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if valid {
        Ok(name.to_owned())
    } else {
        Err(ServiceError::invalid(
            "name",
            format!(
                "'{}' is not a GenICam feature name (letters, digits and '_', like ExposureTime)",
                name.chars().take(64).collect::<String>()
            ),
        ))
    }
}

fn one(features: Vec<rovis_genicam::Feature>) -> Result<pb::CameraFeature, ServiceError> {
    features
        .into_iter()
        .next()
        .map(convert::camera_feature)
        .ok_or_else(|| ServiceError::Internal("the camera answered no feature".into()))
}
