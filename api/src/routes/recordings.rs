//! `GET /api/v1/recordings`, `/recordings/{id}`, `/recordings/{id}/tracks` and
//! `/recordings/{id}/frames/{frame}` and `/recordings/{id}/background.png`.

use super::{TrackOut, cacheable, next_link, split_page};
use crate::error::ApiError;
use crate::params::{Params, path_id};
use crate::{AppState, tagged, unless_held};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, Uri};
use axum::response::Response;
use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use urbanflow::dataset::TrackPoint;
use urbanflow::store::TrackFilter;
use urbanflow::types::{RecordingId, TrackId};

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/recordings", get(list))
        .route("/api/v1/recordings/{id}", get(one))
        .route("/api/v1/recordings/{id}/tracks", get(tracks))
        .route("/api/v1/recordings/{id}/frames/{frame}", get(frame))
        .route("/api/v1/recordings/{id}/background.png", get(background))
}

/// The recording's background (the empty scene in reference-frame pixels, as the ingest
/// wrote it): what the viewer draws the trajectories on.
async fn background(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, ApiError> {
    let id = RecordingId(path_id("recording id", &id)?);
    Params::parse(uri.query())?.finish()?;
    let etag = unless_held(&headers, state.recording_etag(id).await?)?;
    let path = state
        .data_dir
        .join(format!("recording={}/background.png", id.0));
    let png = tokio::fs::read(&path).await.map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => ApiError::NotFound(format!(
            "recording {id} has no background image on this server (its ingest files are missing)"
        )),
        _ => ApiError::Internal(anyhow::anyhow!("reading {}: {e}", path.display())),
    })?;
    Ok(tagged(
        etag,
        ([(axum::http::header::CONTENT_TYPE, "image/png")], png),
    ))
}

async fn list(State(state): State<AppState>, uri: Uri) -> Result<Response, ApiError> {
    Params::parse(uri.query())?.finish()?;
    let recordings = state.store.list_recordings().await?;
    Ok(cacheable(Json(
        serde_json::json!({ "recordings": recordings }),
    )))
}

async fn one(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, ApiError> {
    let id = RecordingId(path_id("recording id", &id)?);
    Params::parse(uri.query())?.finish()?;
    let etag = unless_held(&headers, state.recording_etag(id).await?)?;
    let o = state.store.recording_overview(id).await?;
    let m = &o.meta;
    let body = serde_json::json!({
        "id": o.id,
        "site": m.site,
        "name": m.name,
        "created_at": o.created_at,
        "fps": m.fps,
        "n_frames": m.n_frames,
        "duration_s": f64::from(m.n_frames) / m.fps,
        "width_px": m.width_px,
        "height_px": m.height_px,
        "m_per_px": m.m_per_px,
        "center_ref_px": m.center_ref_px,
        "start_time_ms": m.start_time_ms,
        "n_tracks": o.n_tracks,
        "n_points": o.n_points,
        "maneuvers": o.maneuvers,
        "classes": o.classes,
        "pairs": o.pairs,
        "tool_version": m.tool_version,
        "config": m.config,
    });
    Ok(tagged(etag, Json(body)))
}

#[derive(Serialize)]
struct TracksPage<'a> {
    recording_id: RecordingId,
    tracks: Vec<TrackOut<'a>>,
    next: Option<String>,
}

async fn tracks(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, ApiError> {
    let id = RecordingId(path_id("recording id", &id)?);
    let mut p = Params::parse(uri.query())?;
    let filter = TrackFilter {
        maneuver: p.choice("maneuver")?,
        section: p.count("section")?,
        lane: p.count("lane")?,
        class: p.choice("class")?,
        from_frame: p.count("from_frame")?,
        to_frame: p.count("to_frame")?,
    };
    let limit = p.limit()?;
    let after = p.get::<i64>("after", "a track id (the last id of the previous page)")?;
    p.finish()?;
    let etag = unless_held(&headers, state.recording_etag(id).await?)?;
    let rows = state
        .store
        .tracks_page(id, &filter, after.map(TrackId), limit + 1)
        .await?;
    let (rows, more) = split_page(rows, limit);
    let last = rows.last().map(|t| t.track_id.0).filter(|_| more);
    let page = TracksPage {
        recording_id: id,
        tracks: rows.iter().map(|t| TrackOut::new(id, t)).collect(),
        next: next_link(&uri, last),
    };
    Ok(tagged(etag, Json(page)))
}

#[derive(Serialize)]
struct FrameVehicleOut<'a> {
    #[serde(flatten)]
    track: TrackOut<'a>,
    state: &'a TrackPoint,
}

#[derive(Serialize)]
struct FrameOut<'a> {
    recording_id: RecordingId,
    frame: u32,
    time_s: f64,
    vehicles: Vec<FrameVehicleOut<'a>>,
}

async fn frame(
    State(state): State<AppState>,
    Path((id, frame)): Path<(String, String)>,
    headers: HeaderMap,
    uri: Uri,
) -> Result<Response, ApiError> {
    let id = RecordingId(path_id("recording id", &id)?);
    let frame = path_id("frame", &frame)?;
    Params::parse(uri.query())?.finish()?;
    let rec = state.recording(id).await?;
    if frame >= i64::from(rec.n_frames) {
        return Err(ApiError::NotFound(format!(
            "recording {id} has frames 0 to {}, not {frame}",
            rec.n_frames.saturating_sub(1)
        )));
    }
    let etag = unless_held(&headers, rec.etag)?;
    let frame = frame as u32;
    let vehicles = state.store.frame_vehicles(id, frame).await?;
    let out = FrameOut {
        recording_id: id,
        frame,
        time_s: f64::from(frame) / rec.fps,
        vehicles: vehicles
            .iter()
            .map(|v| FrameVehicleOut {
                track: TrackOut::new(id, &v.track),
                state: &v.point,
            })
            .collect(),
    };
    Ok(tagged(etag, Json(out)))
}
