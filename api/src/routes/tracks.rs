//! `GET /api/v1/tracks/{id}`: one track by its database-wide id, with `?points=true` its
//! smoothed points (road coordinates included) as columns, optionally within a frame range.

use super::{TrackOut, json_bytes, write_track_with_points};
use crate::error::ApiError;
use crate::params::{Params, path_id};
use crate::{AppState, tagged, unless_held};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use urbanflow::types::GlobalTrackId;

pub fn router() -> Router<AppState> {
    Router::new().route("/api/v1/tracks/{id}", get(track))
}

async fn track(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, ApiError> {
    let raw = path_id("track id", &id)?;
    let (rec, tid) = GlobalTrackId(raw).split().ok_or_else(|| {
        ApiError::NotFound(format!(
            "track {raw} not found (track ids are recording × {} + track)",
            GlobalTrackId::SPAN
        ))
    })?;
    let mut p = Params::parse(uri.query())?;
    let with_points = p.flag("points")?;
    let from = p.count("from_frame")?;
    let to = p.count("to_frame")?;
    p.finish()?;
    let etag = state
        .recording_etag(rec)
        .await
        .map_err(|_| ApiError::NotFound(format!("track {raw} not found")))?;
    let etag = unless_held(&headers, etag)?;
    let track = state
        .store
        .track(rec, tid)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("track {raw} not found")))?;
    let body = if with_points {
        let points = state.store.track_points(rec, tid, from, to).await?;
        let mut out = Vec::new();
        write_track_with_points(&mut out, &TrackOut::new(rec, &track), &points)?;
        json_bytes(out)
    } else {
        Json(TrackOut::new(rec, &track)).into_response()
    };
    Ok(tagged(etag, body))
}
