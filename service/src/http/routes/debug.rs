//! The HTTP operations of the debug endpoints (`server.debug_endpoints`): plots and the
//! simulator's controls (`mod.rs` joins every table).

use super::*;
#[cfg(feature = "sim")]
use crate::http::simulation;
use crate::http::vision;

pub(super) fn operations() -> Vec<Operation> {
    #[cfg_attr(not(feature = "sim"), allow(unused_mut))]
    let mut operations = vec![
        operation(
            Get,
            "/v1/debug/segment.svg",
            As("SegmentAndRecognize"),
            "The uncertainty curve I(i) with its minima; query camera, roi=X,Y,W,H, eye, width",
            None,
            Media("image/svg+xml"),
            get(vision::segment_svg),
        ),
        operation(
            Get,
            "/v1/debug/segment.png",
            As("SegmentAndRecognize"),
            "The ROI with boxes, classes and feature points; query as segment.svg",
            None,
            PNG,
            get(vision::segment_png),
        ),
    ];
    #[cfg(feature = "sim")]
    operations.extend([
        operation(
            Get,
            "/v1/debug/cameras/{id}/ground-truth",
            As("GetGroundTruth"),
            "GetGroundTruth of a synthetic camera",
            None,
            Message("GetGroundTruthResponse"),
            get(simulation::ground_truth),
        ),
        operation(
            Put,
            "/v1/debug/cameras/{id}/illumination",
            As("SetIllumination"),
            "SetIllumination of a synthetic camera",
            Some(Message("Illumination")),
            Message("SetIlluminationResponse"),
            put(simulation::set_illumination),
        ),
    ]);
    operations
}
