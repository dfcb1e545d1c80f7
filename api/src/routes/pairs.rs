//! `GET /api/v1/pairs` (filtered, keyset-paged) and `GET /api/v1/pairs/{id}` (the pair
//! with both vehicles' points over the interaction).

use super::{
    TrackOut, cacheable, close_with_field, json_bytes, next_link, split_page,
    write_track_with_points,
};
use crate::AppState;
use crate::error::ApiError;
use crate::params::{Params, path_id};
use axum::extract::{Path, State};
use axum::http::Uri;
use axum::response::Response;
use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use urbanflow::store::{PairFilter, StoredPair};
use urbanflow::types::{GlobalTrackId, RecordingId};

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/pairs", get(list))
        .route("/api/v1/pairs/{id}", get(one))
}

/// A pair with the database-wide ids of its vehicles.
#[derive(Serialize)]
struct PairOut<'a> {
    #[serde(flatten)]
    pair: &'a StoredPair,
    vehicle_a: i64,
    vehicle_b: i64,
    first_through_vehicle: i64,
}

impl<'a> PairOut<'a> {
    fn new(p: &'a StoredPair) -> PairOut<'a> {
        let g = |t| GlobalTrackId::new(p.recording_id, t).0;
        PairOut {
            pair: p,
            vehicle_a: g(p.pair.track_a),
            vehicle_b: g(p.pair.track_b),
            first_through_vehicle: g(p.pair.first_through),
        }
    }
}

#[derive(Serialize)]
struct PairsPage<'a> {
    pairs: Vec<PairOut<'a>>,
    next: Option<String>,
}

async fn list(State(state): State<AppState>, uri: Uri) -> Result<Response, ApiError> {
    let mut p = Params::parse(uri.query())?;
    let recording = p
        .get::<i64>("recording", "a recording id")?
        .map(RecordingId);
    let kind = p.choice("kind")?;
    let first_through = p.choice("first_through")?;
    let max_pet_s = p.get::<f64>("max_pet_s", "a number of seconds")?;
    if let Some(v) = max_pet_s
        && !(v.is_finite() && v >= 0.0)
    {
        return Err(ApiError::BadRequest(format!(
            "max_pet_s must be a non-negative number of seconds, got {v}"
        )));
    }
    let limit = p.limit()?;
    let after = p.get::<i64>("after", "a pair id (the last id of the previous page)")?;
    p.finish()?;
    let filter = PairFilter {
        recording,
        kind,
        first_through,
        max_pet_s,
    };
    let rows = state.store.pairs_page(&filter, after, limit + 1).await?;
    let (rows, more) = split_page(rows, limit);
    let last = rows.last().map(|p| p.id).filter(|_| more);
    let page = PairsPage {
        pairs: rows.iter().map(PairOut::new).collect(),
        next: next_link(&uri, last),
    };
    Ok(cacheable(Json(page)))
}

#[derive(Serialize)]
struct Window {
    from_frame: u32,
    to_frame: u32,
}

/// A pair's detail but its vehicles, which follow as `"vehicles": [a, b]`, each a track
/// with its points.
#[derive(Serialize)]
struct PairDetailHead<'a> {
    #[serde(flatten)]
    pair: PairOut<'a>,
    /// The frames both vehicles are in (their whole tracks when they never share one).
    window: Window,
}

async fn one(
    State(state): State<AppState>,
    Path(id): Path<String>,
    uri: Uri,
) -> Result<Response, ApiError> {
    let id = path_id("pair id", &id)?;
    Params::parse(uri.query())?.finish()?;
    let pair = state
        .store
        .pair(id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("pair {id} not found")))?;
    let rec = pair.recording_id;
    let track = |t| {
        let store = state.store.clone();
        async move {
            store.track(rec, t).await?.ok_or_else(|| {
                ApiError::Internal(anyhow::anyhow!("pair {id} names missing track {t}"))
            })
        }
    };
    let (a, b) = (
        track(pair.pair.track_a).await?,
        track(pair.pair.track_b).await?,
    );
    let (from, to) = (
        a.first_frame.max(b.first_frame),
        a.last_frame.min(b.last_frame),
    );
    let window = if from <= to {
        Window {
            from_frame: from,
            to_frame: to,
        }
    } else {
        Window {
            from_frame: a.first_frame.min(b.first_frame),
            to_frame: a.last_frame.max(b.last_frame),
        }
    };
    let points = |t| {
        state
            .store
            .track_points(rec, t, Some(window.from_frame), Some(window.to_frame))
    };
    let pa = points(a.track_id).await?;
    let pb = points(b.track_id).await?;
    let mut out = Vec::new();
    let head = PairDetailHead {
        pair: PairOut::new(&pair),
        window,
    };
    serde_json::to_writer(&mut out, &head).map_err(|e| ApiError::Internal(e.into()))?;
    close_with_field(&mut out, "vehicles");
    out.push(b'[');
    write_track_with_points(&mut out, &TrackOut::new(rec, &a), &pa)?;
    out.push(b',');
    write_track_with_points(&mut out, &TrackOut::new(rec, &b), &pb)?;
    out.extend_from_slice(b"]}");
    Ok(cacheable(json_bytes(out)))
}
