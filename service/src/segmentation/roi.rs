//! DefineRoi: the region of interest around the object under an HMI click, of a container box
//! given in the request, or of a container of the World Model found in the frame.

use std::sync::Arc;

use rovis_proto::rovis::v1 as pb;

use super::segment::search_params;
use crate::cameras::sources;
use crate::convert;
use crate::error::ServiceError;
use crate::state::AppState;

/// DefineRoi: the ROI around the object under an HMI click, or of a container's box.
pub async fn define_roi(
    state: &AppState,
    request: &pb::DefineRoiRequest,
) -> Result<pb::DefineRoiResponse, ServiceError> {
    let margin = match request.margin_px {
        0 => rovis_vision::segment::DEFAULT_ROI_MARGIN_PX,
        margin if margin <= 1000 => margin as i32,
        margin => {
            return Err(ServiceError::invalid(
                "margin_px",
                format!("{margin} is not in 0..1000"),
            ));
        }
    };
    let name = Some(request.container_name.as_str()).filter(|name| !name.is_empty());
    match (&request.click, &request.container, name) {
        (Some(click), None, None) => roi_from_click(state, request, *click, margin).await,
        (None, Some(container), None) => roi_from_container(state, request, container, margin),
        (None, None, Some(name)) => {
            crate::containers::detect::roi_from_container_name(state, request, name, margin).await
        }
        (None, None, None) => Err(ServiceError::invalid(
            "click",
            "is required: {x, y} in image pixels (or give a container box or a container_name)",
        )),
        _ => Err(ServiceError::invalid(
            if name.is_some() {
                "container_name"
            } else {
                "container"
            },
            "give exactly one of click, container and container_name",
        )),
    }
}

async fn roi_from_click(
    state: &AppState,
    request: &pb::DefineRoiRequest,
    click: pb::Point2,
    margin: i32,
) -> Result<pb::DefineRoiResponse, ServiceError> {
    let params = search_params(request.width, request.s_min, request.v_min)?;
    let source = Arc::new(sources::resolve(state, request.source.as_ref()).await?);
    let job_source = source.clone();
    let (found, width, height) = state
        .cpu
        .run_cancellable(move |cancel| {
            let image = job_source.mat()?;
            let found = rovis_vision::segment::roi_from_click(
                image, click.x, click.y, &params, margin, cancel,
            )
            .map_err(|error| ServiceError::from_vision_params(error, "source"))?;
            Ok::<_, ServiceError>((
                found,
                opencv::prelude::MatTraitConst::cols(image) as u32,
                opencv::prelude::MatTraitConst::rows(image) as u32,
            ))
        })
        .await??;
    let found = found.ok_or(ServiceError::NothingAtClick {
        u: click.x,
        v: click.y,
    })?;
    Ok(convert::click_roi(
        &found,
        (width, height),
        source.frame().map_or(0, |frame| frame.sequence),
    ))
}

/// Projects the box into the requested eye of the source camera: geometry only, no frame.
fn roi_from_container(
    state: &AppState,
    request: &pb::DefineRoiRequest,
    container: &pb::ContainerBox,
    margin: i32,
) -> Result<pb::DefineRoiResponse, ServiceError> {
    let pose = convert::box_pose(container, "container")?;
    let (camera, eye, calibration) = sources::calibrated_camera(
        state,
        request.source.as_ref(),
        "the projection uses its calibration",
    )?;
    // The box is given in the left eye's frame.
    let (intrinsics, pose) = match (eye, &calibration.stereo) {
        (crate::cameras::Eye::Right, Some(stereo)) => (&stereo.right, pose.in_right_eye(stereo)),
        _ => (&calibration.left, pose),
    };
    let projected = rovis_vision::container::box_roi::project_box(intrinsics, &pose)
        .map_err(|error| ServiceError::from_vision(error, "container"))?;
    crate::containers::detect::box_roi(camera.id(), &projected, intrinsics, margin)
}
