//! The routes, one module per resource, merged under `/api/v1`.

mod health;
mod recordings;

use crate::AppState;
use crate::error::ApiError;
use axum::Router;

pub fn router() -> Router<AppState> {
    Router::new()
        .merge(health::router())
        .merge(recordings::router())
        .fallback(|| async { ApiError::NotFound("no such endpoint".into()) })
}
