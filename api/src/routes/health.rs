//! `GET /api/v1/health`: liveness, the database's schema version and the prediction
//! model the server answers with (null without one).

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
    let model = state.models.current(&state.store).await.ok().map(|m| {
        serde_json::json!({
            "version": m.meta.version,
            "history_s": m.meta.sample.history_s,
            "horizon_s": m.meta.sample.horizon_s,
        })
    });
    Ok(Json(serde_json::json!({
        "status": "ok",
        "version": urbanflow::VERSION,
        "schema_version": version,
        "prediction_model": model,
    })))
}
