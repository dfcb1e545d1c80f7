//! On-demand predictions: `POST /api/v1/predict` (from the recent states a client sends)
//! and `GET /api/v1/pairs/{id}/prediction?frame=N` (for a stored pair at a moment, with
//! what happened after). The newest model recorded in the database answers; it is loaded
//! at start and again whenever a newer one is recorded. Without one, a 503.

use crate::AppState;
use crate::error::ApiError;
use crate::params::{Params, path_id};
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::Uri;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use urbanflow::site::SiteModel;
use urbanflow::store::Store;
use urbanflow::types::{GlobalTrackId, Maneuver, RecordingId};
use urbanflow_predict::bundle::{self, Bundle, ModelMetadata};
use urbanflow_predict::samples::{RATE_HZ, State as VehicleState, future_at, history_at};
use urbanflow_predict::serve::{PredictedPoint, Prediction};

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/api/v1/predict", post(predict))
        .route("/api/v1/pairs/{id}/prediction", get(pair_prediction))
}

/// The model the server answers with: the newest in the database, reloaded when a newer
/// one is recorded.
#[derive(Default)]
pub struct ModelSlot {
    loaded: RwLock<Option<(i64, Arc<Loaded>)>>,
    /// The sites of the recordings asked about, parsed once (recordings never change).
    sites: RwLock<HashMap<i64, Option<Arc<SiteModel>>>>,
}

/// A loaded model: one copy per core (a network keeps per-call state, so one copy runs
/// one prediction at a time).
pub struct Loaded {
    pub meta: ModelMetadata,
    copies: Vec<Mutex<Bundle>>,
    next: AtomicUsize,
}

impl Loaded {
    fn new(bytes: &[u8], what: &str) -> Result<Loaded, bundle::BundleError> {
        let n = std::thread::available_parallelism()
            .map_or(2, |n| n.get())
            .clamp(1, 8);
        let copies = (0..n)
            .map(|_| bundle::from_bytes(bytes, what).map(Mutex::new))
            .collect::<Result<Vec<_>, _>>()?;
        let meta = copies[0]
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .meta
            .clone();
        Ok(Loaded {
            meta,
            copies,
            next: AtomicUsize::new(0),
        })
    }

    /// Runs `f` on a free copy (or waits for one).
    fn with<R>(&self, f: impl FnOnce(&Bundle) -> R) -> R {
        for c in &self.copies {
            if let Ok(b) = c.try_lock() {
                return f(&b);
            }
        }
        let k = self.next.fetch_add(1, Ordering::Relaxed) % self.copies.len();
        f(&self.copies[k].lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// States a history needs.
    fn history_len(&self) -> usize {
        self.meta.sample.config().history_len()
    }
}

impl ModelSlot {
    /// The newest model, loading it when it is not the one held; a 503 without one.
    pub async fn current(&self, store: &Store) -> Result<Arc<Loaded>, ApiError> {
        let newest = store.newest_model_id().await?.ok_or_else(|| {
            ApiError::Unavailable(
                "no prediction model in this database yet: train one with `urbanflow train --db <database>`"
                    .into(),
            )
        })?;
        if let Some((id, b)) = &*self.loaded.read().unwrap_or_else(|e| e.into_inner())
            && *id == newest
        {
            return Ok(b.clone());
        }
        let (row, bytes) = store.newest_model().await?.ok_or_else(|| {
            ApiError::Unavailable("the prediction model was removed while loading".into())
        })?;
        let what = format!("model {} (id {})", row.version, row.id);
        let b = tokio::task::spawn_blocking(move || Loaded::new(&bytes, &what))
            .await
            .map_err(|e| ApiError::Internal(e.into()))?
            .map_err(|e| {
                ApiError::Unavailable(format!("the newest prediction model cannot be used: {e}"))
            })?;
        let b = Arc::new(b);
        tracing::info!(model = %b.meta.version, id = row.id, "prediction model loaded");
        *self.loaded.write().unwrap_or_else(|e| e.into_inner()) = Some((row.id, b.clone()));
        Ok(b)
    }
}

/// A vehicle's state as a client sends it (world metres of the site, from its centre).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateIn {
    x_m: f64,
    y_m: f64,
    vx_mps: f64,
    vy_mps: f64,
    heading_rad: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PredictRequest {
    /// The recording whose site the states are on (road coordinates, reference paths).
    recording_id: Option<i64>,
    target: Vec<StateIn>,
    other: Vec<StateIn>,
}

#[derive(Serialize)]
struct PredictAnswer {
    #[serde(flatten)]
    prediction: Prediction,
    history_s: f64,
}

/// The site of recording `id` (404 when there is no such recording).
async fn site_of(state: &AppState, id: RecordingId) -> Result<Option<Arc<SiteModel>>, ApiError> {
    let cached = state
        .models
        .sites
        .read()
        .unwrap_or_else(|e| e.into_inner())
        .get(&id.0)
        .cloned();
    if let Some(site) = cached {
        return Ok(site);
    }
    state.recording(id).await?;
    let site = state.store.recording_site(id).await?.map(Arc::new);
    state
        .models
        .sites
        .write()
        .unwrap_or_else(|e| e.into_inner())
        .insert(id.0, site.clone());
    Ok(site)
}

/// Runs the model off the async threads.
async fn run(
    model: Arc<Loaded>,
    site: Option<Arc<SiteModel>>,
    target: Vec<VehicleState>,
    other: Vec<VehicleState>,
) -> Result<Prediction, ApiError> {
    tokio::task::spawn_blocking(move || model.with(|b| b.predict(site.as_deref(), &target, &other)))
        .await
        .map_err(|e| ApiError::Internal(e.into()))?
        .map_err(|e| ApiError::Unprocessable(e.to_string()))
}

async fn predict(
    State(state): State<AppState>,
    body: Bytes,
) -> Result<Json<PredictAnswer>, ApiError> {
    let req: PredictRequest = serde_json::from_slice(&body)
        .map_err(|e| ApiError::BadRequest(format!("the body is not a prediction request: {e}")))?;
    let site = match req.recording_id {
        Some(id) if id < 0 => {
            return Err(ApiError::BadRequest(format!(
                "recording_id must be a non-negative integer, got {id}"
            )));
        }
        Some(id) => site_of(&state, RecordingId(id)).await?,
        None => None,
    };
    let model = state.models.current(&state.store).await?;
    let states = |v: &[StateIn]| -> Vec<VehicleState> {
        v.iter()
            .map(|s| VehicleState {
                x_m: s.x_m,
                y_m: s.y_m,
                vx_mps: s.vx_mps,
                vy_mps: s.vy_mps,
                heading_rad: s.heading_rad,
                road: None,
            })
            .collect()
    };
    let history_s = model.meta.sample.history_s;
    let prediction = run(model, site, states(&req.target), states(&req.other)).await?;
    Ok(Json(PredictAnswer {
        prediction,
        history_s,
    }))
}

/// One vehicle of a pair as the target.
#[derive(Serialize)]
struct PairTargetPrediction {
    target_vehicle: i64,
    other_vehicle: i64,
    #[serde(flatten)]
    prediction: Prediction,
    /// Where the target went over the horizon (as far as its track goes).
    actual: Vec<PredictedPoint>,
    actual_direction: Option<Maneuver>,
    actual_first: bool,
}

#[derive(Serialize)]
struct PairPredictionAnswer {
    pair_id: i64,
    recording_id: RecordingId,
    frame: u32,
    history_s: f64,
    predictions: Vec<PairTargetPrediction>,
}

async fn pair_prediction(
    State(state): State<AppState>,
    Path(id): Path<String>,
    uri: Uri,
) -> Result<Json<PairPredictionAnswer>, ApiError> {
    let id = path_id("pair id", &id)?;
    let mut p = Params::parse(uri.query())?;
    let frame = p.count("frame")?.ok_or_else(|| {
        ApiError::BadRequest("frame is required: the moment to predict from".into())
    })?;
    p.finish()?;
    let pair = state
        .store
        .pair(id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("pair {id} not found")))?;
    let rec = pair.recording_id;
    let known = state.recording(rec).await?;
    let model = state.models.current(&state.store).await?;
    let site = site_of(&state, rec).await?;
    let fps = known.fps;
    let need = model.history_len();
    let horizon = model.meta.horizon_len;
    let back = ((need as f64 - 1.0) / RATE_HZ * fps).ceil() as u32 + 1;
    let ahead = (horizon as f64 / RATE_HZ * fps).ceil() as u32 + 1;
    let mut histories = Vec::new();
    let mut futures = Vec::new();
    for t in [pair.pair.track_a, pair.pair.track_b] {
        let points = state
            .store
            .track_points(
                rec,
                t,
                Some(frame.saturating_sub(back)),
                Some(frame.saturating_add(ahead)),
            )
            .await?;
        let h = history_at(&points, fps, frame, need).ok_or_else(|| {
            ApiError::Unprocessable(format!(
                "vehicle {} has no {} s history at frame {frame} (a prediction needs one for both vehicles)",
                GlobalTrackId::new(rec, t).0,
                model.meta.sample.history_s
            ))
        })?;
        histories.push(h);
        futures.push(future_at(&points, fps, frame, horizon));
    }
    let maneuvers = [
        state
            .store
            .track(rec, pair.pair.track_a)
            .await?
            .and_then(|t| t.maneuver),
        state
            .store
            .track(rec, pair.pair.track_b)
            .await?
            .and_then(|t| t.maneuver),
    ];
    let ids = [pair.pair.track_a, pair.pair.track_b];
    let mut predictions = Vec::new();
    for (i, j) in [(0, 1), (1, 0)] {
        let prediction = run(
            model.clone(),
            site.clone(),
            histories[i].clone(),
            histories[j].clone(),
        )
        .await?;
        predictions.push(PairTargetPrediction {
            target_vehicle: GlobalTrackId::new(rec, ids[i]).0,
            other_vehicle: GlobalTrackId::new(rec, ids[j]).0,
            prediction,
            actual: futures[i]
                .iter()
                .enumerate()
                .map(|(k, p)| PredictedPoint {
                    t_s: ((k + 1) as f64 / RATE_HZ * 1e6).round() / 1e6,
                    x_m: p[0],
                    y_m: p[1],
                })
                .collect(),
            actual_direction: maneuvers[i],
            actual_first: pair.pair.first_through == ids[i],
        });
    }
    Ok(Json(PairPredictionAnswer {
        pair_id: id,
        recording_id: rec,
        frame,
        history_s: model.meta.sample.history_s,
        predictions,
    }))
}
