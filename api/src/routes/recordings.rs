//! `GET /api/v1/recordings` and `GET /api/v1/recordings/{id}`.

use crate::AppState;
use crate::error::ApiError;
use axum::extract::{Path, State};
use axum::routing::get;
use axum::{Json, Router};
use std::collections::BTreeMap;
use urbanflow::types::RecordingId;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/recordings", get(list))
        .route("/api/v1/recordings/{id}", get(one))
}

async fn list(State(state): State<AppState>) -> Result<Json<serde_json::Value>, ApiError> {
    let recordings = state.store.list_recordings().await?;
    Ok(Json(serde_json::json!({ "recordings": recordings })))
}

async fn one(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<serde_json::Value>, ApiError> {
    let id: i64 = id.parse().map_err(|_| {
        ApiError::BadRequest(format!("recording id must be an integer, got {id:?}"))
    })?;
    let rec = state.store.read_recording(RecordingId(id)).await?;
    let mut maneuvers: BTreeMap<String, usize> = BTreeMap::new();
    for t in &rec.tracks {
        let key = t
            .maneuver
            .map(|m| m.as_str().to_string())
            .unwrap_or_else(|| "unknown".into());
        *maneuvers.entry(key).or_default() += 1;
    }
    let mut pairs: BTreeMap<&str, usize> = BTreeMap::new();
    for p in &rec.pairs {
        *pairs.entry(p.kind.as_str()).or_default() += 1;
    }
    let m = &rec.meta;
    Ok(Json(serde_json::json!({
        "id": id,
        "site": m.site,
        "name": m.name,
        "fps": m.fps,
        "n_frames": m.n_frames,
        "duration_s": m.n_frames as f64 / m.fps,
        "width_px": m.width_px,
        "height_px": m.height_px,
        "m_per_px": m.m_per_px,
        "n_tracks": rec.tracks.len(),
        "maneuvers": maneuvers,
        "pairs": pairs,
        "tool_version": m.tool_version,
    })))
}
