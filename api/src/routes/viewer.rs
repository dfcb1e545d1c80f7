//! The viewer: `GET /` and its assets under `/viewer/`, embedded in the binary (our page,
//! script and style from `api/web/`, uPlot from its npm package; `build.rs` finds it). The
//! page reads everything through the public JSON API.

use axum::Router;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

use crate::AppState;

/// An embedded file and its media type.
struct Asset {
    path: &'static str,
    media_type: &'static str,
    body: &'static [u8],
}

const ASSETS: &[Asset] = &[
    Asset {
        path: "/",
        media_type: "text/html; charset=utf-8",
        body: include_bytes!("../../web/index.html"),
    },
    Asset {
        path: "/viewer/app.js",
        media_type: "text/javascript; charset=utf-8",
        body: include_bytes!("../../web/app.js"),
    },
    Asset {
        path: "/viewer/style.css",
        media_type: "text/css; charset=utf-8",
        body: include_bytes!("../../web/style.css"),
    },
    Asset {
        path: "/viewer/uPlot.iife.min.js",
        media_type: "text/javascript; charset=utf-8",
        body: include_bytes!(concat!(env!("URBANFLOW_UPLOT_DIST"), "/uPlot.iife.min.js")),
    },
    Asset {
        path: "/viewer/uPlot.min.css",
        media_type: "text/css; charset=utf-8",
        body: include_bytes!(concat!(env!("URBANFLOW_UPLOT_DIST"), "/uPlot.min.css")),
    },
];

fn serve(asset: &'static Asset) -> Response {
    (
        [
            (
                header::CONTENT_TYPE,
                HeaderValue::from_static(asset.media_type),
            ),
            // Assets change with the binary: a browser checks again after a minute.
            (
                header::CACHE_CONTROL,
                HeaderValue::from_static("public, max-age=60"),
            ),
        ],
        asset.body,
    )
        .into_response()
}

pub fn router() -> Router<AppState> {
    let mut r = Router::new();
    for asset in ASSETS {
        r = r.route(asset.path, get(move || async move { serve(asset) }));
    }
    r
}

/// The paths of the embedded assets (for the tests).
pub fn asset_paths() -> impl Iterator<Item = &'static str> {
    ASSETS.iter().map(|a| a.path)
}
