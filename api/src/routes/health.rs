//! `GET /api/v1/health`: liveness plus the database's schema version.

use crate::AppState;
use crate::error::ApiError;
use axum::extract::State;
use axum::routing::get;
use axum::{Json, Router};

pub fn router() -> Router<AppState> {
    Router::new().route("/api/v1/health", get(health))
}

async fn health(State(state): State<AppState>) -> Result<Json<serde_json::Value>, ApiError> {
    let version = state.store.schema_version().await?;
    Ok(Json(serde_json::json!({
        "status": "ok",
        "version": urbanflow::VERSION,
        "schema_version": version,
    })))
}
