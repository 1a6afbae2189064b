//! The built-in web HMI: plain HTML, CSS and JavaScript modules compiled into the binary, so the
//! page needs no network, no CDN and no files next to rovisd. The page talks to the same
//! HTTP/JSON routes as curl users do (with the bearer token when auth is on), so these assets
//! carry no secrets and are served without a token: a browser must load the page to ask for it.

use axum::extract::Path;
use axum::response::{IntoResponse, Response};
use http::header;

use crate::error::ServiceError;

/// One embedded file: its name under `/hmi/`, media type and content.
struct Asset {
    name: &'static str,
    media: &'static str,
    content: &'static str,
}

/// One embedded file of `service/hmi/`, by name and media type.
macro_rules! asset {
    ($name:literal, $media:expr) => {
        Asset {
            name: $name,
            media: $media,
            content: include_str!(concat!("../../hmi/", $name)),
        }
    };
}

const JAVASCRIPT: &str = "text/javascript; charset=utf-8";

/// Everything `/hmi/{file}` serves; `index.html` is also served at `/`.
const ASSETS: &[Asset] = &[
    asset!("index.html", "text/html; charset=utf-8"),
    asset!("hmi.css", "text/css; charset=utf-8"),
    asset!("api.js", JAVASCRIPT),
    asset!("live.js", JAVASCRIPT),
    asset!("draw.js", JAVASCRIPT),
    asset!("segmentation.js", JAVASCRIPT),
    asset!("results.js", JAVASCRIPT),
    asset!("inspection.js", JAVASCRIPT),
    asset!("forms.js", JAVASCRIPT),
    asset!("golden.js", JAVASCRIPT),
    asset!("editor.js", JAVASCRIPT),
    asset!("main.js", JAVASCRIPT),
];

fn serve(asset: &Asset) -> Response {
    (
        [
            (header::CONTENT_TYPE, asset.media),
            // The page changes with the binary; revalidating costs nothing on a local link.
            (header::CACHE_CONTROL, "no-cache"),
        ],
        asset.content,
    )
        .into_response()
}

fn named(name: &str) -> Result<Response, ServiceError> {
    ASSETS
        .iter()
        .find(|asset| asset.name == name)
        .map(serve)
        .ok_or_else(|| ServiceError::UnknownPageFile {
            name: name.to_owned(),
        })
}

/// `GET /`: the HMI page.
pub async fn page() -> Result<Response, ServiceError> {
    named("index.html")
}

/// `GET /hmi/{file}`: the page's stylesheet and modules.
pub async fn asset(Path(file): Path<String>) -> Result<Response, ServiceError> {
    named(&file)
}
