//! UrbanFlow HTTP API: serves the dataset read-only over JSON. This crate never links
//! OpenCV; it reads what `urbanflow-ingest` wrote through the core store.
//!
//! - [`error`]: the one error type, mapped to status codes and `{"error": {code, message}}`.
//! - [`routes`]: one module per resource, merged into [`app`].

pub mod error;
pub mod routes;

use axum::Router;
use std::sync::Arc;
use urbanflow::store::Store;

/// What every handler can reach.
#[derive(Clone)]
pub struct AppState {
    pub store: Arc<Store>,
}

/// The whole API as a router (tests call it without a socket).
pub fn app(state: AppState) -> Router {
    routes::router()
        .with_state(state)
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .layer(tower_http::compression::CompressionLayer::new())
}
