//! UrbanFlow HTTP API: serves the dataset read-only over JSON, and its exports as
//! streamed downloads. This crate never links OpenCV; it reads what `urbanflow-ingest`
//! wrote through the core store.
//!
//! - [`error`]: the one error type, mapped to status codes and `{"error": {code, message}}`,
//!   and the layer that gives every other error response (timeouts, body limits, wrong
//!   methods) the same body.
//! - [`params`]: query parameters parsed with messages that name the parameter.
//! - [`routes`]: one module per resource, merged into [`app`].
//! - [`openapi`]: the OpenAPI 3.1 document, built from the same table of routes.
//! - [`cache`]: JSON answers kept in memory until the set of recordings changes.

pub mod cache;
pub mod error;
pub mod openapi;
pub mod params;
pub mod points_json;
pub mod routes;

use axum::Router;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use error::ApiError;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use urbanflow::store::Store;
use urbanflow::types::RecordingId;

/// A request taking longer than this (up to its response headers) gets a 408.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);
/// Request bodies larger than this get a 413.
pub const BODY_LIMIT_BYTES: usize = 1024 * 1024;

/// What every handler can reach.
#[derive(Clone)]
pub struct AppState {
    pub store: Arc<Store>,
    /// The ingest's data dir (background images, Parquet files) for the exports.
    pub data_dir: PathBuf,
    /// Recordings already looked up (they never change once written).
    known: Arc<Mutex<HashMap<i64, Known>>>,
    /// Answers kept in memory.
    pub cache: Arc<cache::ResponseCache>,
    /// The prediction model (the newest in the database).
    pub models: Arc<routes::predict::ModelSlot>,
}

/// The response cache's default budget.
pub const DEFAULT_CACHE_BYTES: usize = 256 * 1024 * 1024;

impl AppState {
    pub fn new(store: Store, data_dir: PathBuf) -> AppState {
        AppState::with_cache(store, data_dir, DEFAULT_CACHE_BYTES)
    }

    /// With a response cache of `cache_bytes` (0 = none).
    pub fn with_cache(store: Store, data_dir: PathBuf, cache_bytes: usize) -> AppState {
        AppState {
            store: Arc::new(store),
            data_dir,
            known: Arc::default(),
            cache: Arc::new(cache::ResponseCache::new(cache_bytes)),
            models: Arc::default(),
        }
    }

    /// The ETag and timing of one recording, 404 when there is none.
    pub async fn recording(&self, id: RecordingId) -> Result<Known, ApiError> {
        if let Some(k) = self
            .known
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&id.0)
        {
            return Ok(k.clone());
        }
        let stamp = self
            .store
            .recording_stamp(id)
            .await?
            .ok_or_else(|| ApiError::NotFound(format!("recording {id} not found")))?;
        let known = Known {
            etag: etag_of(id, &stamp.created_at),
            fps: stamp.fps,
            n_frames: stamp.n_frames,
        };
        self.known
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(id.0, known.clone());
        Ok(known)
    }

    /// The ETag of everything served about one recording, 404 when there is none.
    pub async fn recording_etag(&self, id: RecordingId) -> Result<HeaderValue, ApiError> {
        Ok(self.recording(id).await?.etag)
    }
}

/// What the server remembers of a recording.
#[derive(Debug, Clone)]
pub struct Known {
    pub etag: HeaderValue,
    pub fps: f64,
    pub n_frames: u32,
}

/// `"<api version>-<recording>-<hash of its commit time>"`: a new build or a re-ingested
/// recording gets a new tag.
fn etag_of(id: RecordingId, stamp: &str) -> HeaderValue {
    // FNV-1a: stable across builds and platforms, unlike the std hasher.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in stamp.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    HeaderValue::from_str(&format!("\"{}-{}-{h:016x}\"", urbanflow::VERSION, id.0))
        .expect("an ETag of ASCII")
}

/// Whether the client already holds the version tagged `etag`.
pub fn not_modified(headers: &HeaderMap, etag: &HeaderValue) -> bool {
    headers
        .get_all(header::IF_NONE_MATCH)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
        .any(|v| {
            v == "*"
                || v == etag.to_str().unwrap_or("")
                || v.strip_prefix("W/") == etag.to_str().ok()
        })
}

/// `etag`, or [`ApiError::NotModified`] (a bare 304) when the request's If-None-Match
/// names it: a handler's early exit, `let etag = unless_held(&headers, etag)?;`.
pub fn unless_held(headers: &HeaderMap, etag: HeaderValue) -> Result<HeaderValue, ApiError> {
    if not_modified(headers, &etag) {
        return Err(ApiError::NotModified(etag));
    }
    Ok(etag)
}

/// `response` with its ETag, marked for the cache.
pub fn tagged(etag: HeaderValue, response: impl IntoResponse) -> Response {
    let mut r = response.into_response();
    r.headers_mut().insert(header::ETAG, etag);
    r.extensions_mut().insert(cache::Cacheable);
    r
}

/// The whole API as a router (tests call it without a socket).
pub fn app(state: AppState) -> Router {
    use tower_http::compression::predicate::{DefaultPredicate, NotForContentType, Predicate};
    // Zips are compressed already; CSV and JSON shrink five to ten times.
    let compress = DefaultPredicate::new().and(NotForContentType::const_new("application/zip"));
    routes::router()
        .with_state(state.clone())
        .layer(axum::middleware::from_fn_with_state(state, cache::layer))
        .layer(tower_http::compression::CompressionLayer::new().compress_when(compress))
        .layer(tower_http::timeout::TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            REQUEST_TIMEOUT,
        ))
        .layer(tower_http::limit::RequestBodyLimitLayer::new(
            BODY_LIMIT_BYTES,
        ))
        .layer(axum::middleware::map_response(error::json_errors))
        .layer(tower_http::trace::TraceLayer::new_for_http())
}
