//! The editor's files, embedded in the binary at build time (no build step, no CDN, no
//! filesystem access at run time): a fixed table from name to bytes. The page is plain
//! HTML + JS + WebGL2; its shader is the paper's ratio image (eq. 8 / 13).

use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;

use super::App;

/// (name, media type, contents).
const FILES: &[(&str, &str, &str)] = &[
    (
        "style.css",
        "text/css; charset=utf-8",
        include_str!("../../web/style.css"),
    ),
    (
        "sh.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/sh.js"),
    ),
    (
        "presets.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/presets.js"),
    ),
    (
        "hdr_presets.js",
        "text/javascript; charset=utf-8",
        HDR_PRESETS_JS,
    ),
    (
        "gl.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/gl.js"),
    ),
    (
        "app.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/app.js"),
    ),
    (
        "relight.vert",
        "text/plain; charset=utf-8",
        include_str!("../../web/relight.vert"),
    ),
    (
        "relight.frag",
        "text/plain; charset=utf-8",
        include_str!("../../web/relight.frag"),
    ),
];

/// The HDR environments as coefficients (generated; checked against the library by a test).
pub const HDR_PRESETS_JS: &str = include_str!("../../web/hdr_presets.js");

const INDEX: &str = include_str!("../../web/index.html");

/// Where browsers look for the page's icon by themselves (served without the token).
pub const FAVICON_PATH: &str = "/favicon.ico";

/// The icon: a lit sphere, as SVG (browsers take an SVG under any name when its type says so).
const FAVICON: &str = include_str!("../../web/favicon.svg");

/// The asset routes.
pub fn routes() -> Router<App> {
    Router::new()
        .route("/", get(index))
        .route(FAVICON_PATH, get(favicon))
        .route("/assets/{name}", get(asset))
}

async fn favicon() -> Response {
    ([(header::CONTENT_TYPE, "image/svg+xml")], FAVICON).into_response()
}

/// The page, with the token written into its asset URLs and a meta tag for the API calls.
/// The token is hex (checked when drawn), so it needs no HTML escaping.
async fn index(State(app): State<App>) -> Response {
    let page = INDEX.replace("{{TOKEN}}", app.token.as_str());
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], page).into_response()
}

async fn asset(Path(name): Path<String>) -> Response {
    match FILES.iter().find(|(n, _, _)| *n == name) {
        Some((_, mime, body)) => ([(header::CONTENT_TYPE, *mime)], *body).into_response(),
        None => (StatusCode::NOT_FOUND, "no such asset").into_response(),
    }
}
