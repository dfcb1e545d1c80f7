//! The routes, one module per resource, merged under `/api/v1`.

mod export;
mod health;
mod pairs;
mod recordings;
mod tracks;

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
        .merge(export::router())
        .merge(crate::openapi::router())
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

/// A track with its points.
#[derive(Serialize)]
pub struct TrackWithPoints<'a> {
    #[serde(flatten)]
    pub track: TrackOut<'a>,
    pub points: &'a [TrackPoint],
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
