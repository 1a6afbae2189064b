//! The HTTP operations of the HMI's page, health, metrics and the OpenAPI description
//! (`mod.rs` joins every table).

use super::*;
use crate::http::{hmi, probes};

pub(super) fn operations() -> Vec<Operation> {
    vec![
        operation(
            Get,
            "/",
            Open,
            "The web HMI: live view, click-to-ROI segmentation, stereo reconstruction, inspection (no token needed; the page asks for one)",
            None,
            Media("text/html"),
            get(hmi::page),
        ),
        operation(
            Get,
            "/hmi/{file}",
            Open,
            "The web HMI's stylesheet and JavaScript modules",
            None,
            Media("text/javascript"),
            get(hmi::asset),
        ),
        operation(
            Get,
            "/healthz",
            Open,
            "Liveness: 200 while the process answers (no token needed)",
            None,
            JSON_TEXT,
            get(probes::healthz),
        ),
        operation(
            Get,
            "/readyz",
            Open,
            "Readiness: 200 once every camera delivered a frame, else 503, with camera states (no token needed)",
            None,
            JSON_TEXT,
            get(probes::readyz),
        ),
        operation(
            Get,
            "/metrics",
            As("Metrics"),
            "Prometheus metrics",
            None,
            Media("text/plain"),
            get(probes::metrics),
        ),
        operation(
            Get,
            "/v1/openapi.json",
            As("OpenApi"),
            "This description",
            None,
            JSON_TEXT,
            get(openapi_json),
        ),
    ]
}
