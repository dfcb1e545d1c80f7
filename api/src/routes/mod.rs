//! The routes, one module per resource, merged under `/api/v1`.

mod export;
mod health;
mod pairs;
pub mod predict;
mod recordings;
mod tracks;
pub mod viewer;

use crate::AppState;
use crate::error::ApiError;
use axum::Router;
use axum::http::Uri;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use urbanflow::dataset::{Track, TrackPoint};
use urbanflow::types::{GlobalTrackId, RecordingId};

pub fn router() -> Router<AppState> {
    Router::new()
        .merge(health::router())
        .merge(recordings::router())
        .merge(tracks::router())
        .merge(pairs::router())
        .merge(predict::router())
        .merge(export::router())
        .merge(crate::openapi::router())
        .merge(viewer::router())
        .fallback(|| async { ApiError::NotFound("no such endpoint".into()) })
}

/// A track as the API shows it: its database-wide id (the one `/api/v1/tracks/{id}`
/// takes) beside its recording and its id within it.
#[derive(Serialize)]
pub struct TrackOut<'a> {
    pub id: i64,
    pub recording_id: RecordingId,
    #[serde(flatten)]
    pub track: &'a Track,
}

impl<'a> TrackOut<'a> {
    pub fn new(recording: RecordingId, track: &'a Track) -> TrackOut<'a> {
        TrackOut {
            id: GlobalTrackId::new(recording, track.track_id).0,
            recording_id: recording,
            track,
        }
    }
}

/// Appends the JSON object of a track with its points: the track's fields and
/// `"points"`, the points as columns (see [`crate::points_json`]).
pub fn write_track_with_points(
    out: &mut Vec<u8>,
    track: &TrackOut<'_>,
    points: &[TrackPoint],
) -> Result<(), ApiError> {
    serde_json::to_writer(&mut *out, track).map_err(|e| ApiError::Internal(e.into()))?;
    close_with_field(out, "points");
    crate::points_json::write_point_columns(out, points);
    out.push(b'}');
    Ok(())
}

/// Reopens the JSON object just written to `out` (drops its closing brace) and starts a
/// field `name`, for a value written after it without serde.
pub fn close_with_field(out: &mut Vec<u8>, name: &str) {
    debug_assert_eq!(out.last(), Some(&b'}'));
    out.pop();
    if out.last() != Some(&b'{') {
        out.push(b',');
    }
    out.push(b'"');
    out.extend_from_slice(name.as_bytes());
    out.extend_from_slice(b"\":");
}

/// A JSON body written without serde as a response.
pub fn json_bytes(body: Vec<u8>) -> Response {
    (
        [(axum::http::header::CONTENT_TYPE, "application/json")],
        body,
    )
        .into_response()
}

/// The link to the page after one whose last key is `last`: the request's own query with
/// `after` replaced. `None` when the page was the last.
pub fn next_link(uri: &Uri, last: Option<i64>) -> Option<String> {
    let last = last?;
    let mut query: Vec<String> = uri
        .query()
        .unwrap_or("")
        .split('&')
        .filter(|kv| !kv.is_empty() && !kv.starts_with("after="))
        .map(str::to_string)
        .collect();
    query.push(format!("after={last}"));
    Some(format!("{}?{}", uri.path(), query.join("&")))
}

/// `response`, marked for the cache (its answer holds until the recordings change).
pub fn cacheable(response: impl IntoResponse) -> Response {
    let mut r = response.into_response();
    r.extensions_mut().insert(crate::cache::Cacheable);
    r
}

/// Cuts a page fetched with one row too many: the rows to send and whether more follow.
pub fn split_page<T>(mut rows: Vec<T>, limit: u32) -> (Vec<T>, bool) {
    let more = rows.len() > limit as usize;
    rows.truncate(limit as usize);
    (rows, more)
}
