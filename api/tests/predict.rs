//! The prediction endpoints through the router, against a real database with a model
//! trained by `urbanflow train`'s code: answers, malformed histories, a missing model,
//! and a newer model picked up without a restart.

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use http_body_util::BodyExt;
use serde_json::{Value, json};
use tower::ServiceExt;
use urbanflow::dataset::*;
use urbanflow::site::SiteModel;
use urbanflow::store::Store;
use urbanflow::types::*;
use urbanflow_api::{AppState, app};
use urbanflow_predict::evaluate::TrainConfig;
use urbanflow_predict::intent::IntentTrainConfig;
use urbanflow_predict::samples::SampleConfig;
use urbanflow_predict::trajectory::TrajectoryTrainConfig;

const FPS: f64 = 30.0;

fn site() -> SiteModel {
    SiteModel::example_cross()
}

/// Car 1 drives east from the west arm straight on, car 2 north from the south arm and
/// turns left later; 10 s at 30 fps; car 1 passes the crossing point first.
fn recording(hash: &str) -> Recording {
    let site = site();
    let mut points = Vec::new();
    let mut tracks = Vec::new();
    for (id, maneuver) in [(1, Maneuver::GoingStraight), (2, Maneuver::TurningLeft)] {
        for f in 0..300u32 {
            let d = 10.0 * f64::from(f) / FPS;
            let (x, y, vx, vy, h) = if id == 1 {
                (-60.0 + d, -1.75, 10.0, 0.0, 0.0)
            } else {
                (1.75, -80.0 + d, 0.0, 10.0, std::f64::consts::FRAC_PI_2)
            };
            points.push(TrackPoint {
                track_id: TrackId(id),
                frame: f,
                x_m: x,
                y_m: y,
                vx_mps: vx,
                vy_mps: vy,
                ax_mps2: 0.0,
                ay_mps2: 0.0,
                heading_rad: h,
                road: None,
                interpolated: false,
            });
        }
        tracks.push(Track {
            track_id: TrackId(id),
            class: VehicleClass::Car,
            length_m: 4.5,
            width_m: 1.8,
            first_frame: 0,
            last_frame: 299,
            maneuver: Some(maneuver),
            entry_section: Some(SectionId(if id == 1 { 3 } else { 4 })),
            exit_section: None,
        });
    }
    urbanflow::labels::locate_points(&site, &mut points);
    Recording {
        meta: RecordingMeta {
            site: "cross".into(),
            name: format!("flight-{hash}"),
            video_path: "/v.mp4".into(),
            video_sha256: hash.into(),
            fps: FPS,
            width_px: 1920,
            height_px: 1080,
            n_frames: 300,
            m_per_px: 0.1,
            center_ref_px: [960.0, 540.0],
            start_time_ms: None,
            tool_version: "test".into(),
            config: json!({ "site_model": site }),
        },
        tracks,
        points,
        pairs: vec![InteractionPair {
            kind: PairKind::GsTl,
            track_a: TrackId(1),
            track_b: TrackId(2),
            conflict_x_m: 1.75,
            conflict_y_m: -1.75,
            first_through: TrackId(1),
            pet_s: 2.0,
        }],
    }
}

fn tiny(seed: u64) -> TrainConfig {
    TrainConfig {
        intent: IntentTrainConfig {
            seed,
            hidden: 8,
            epochs: 3,
            batch: 8,
            ..IntentTrainConfig::default()
        },
        trajectory: TrajectoryTrainConfig {
            seed,
            hidden: 8,
            epochs: 3,
            batch: 8,
            ..TrajectoryTrainConfig::default()
        },
    }
}

struct Fixture {
    dir: tempfile::TempDir,
    db: std::path::PathBuf,
    state: AppState,
}

async fn train(db: &std::path::Path, out: &std::path::Path, seed: u64) -> String {
    let writer = Store::open(db).await.unwrap();
    let t = urbanflow_predict::training::train_and_record(
        &writer,
        out,
        &SampleConfig::default(),
        4,
        &tiny(seed),
    )
    .await
    .unwrap();
    writer.close().await;
    t.meta.version
}

/// Two recordings and, with `model`, a model trained on the first.
async fn fixture(model: bool) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("p.db");
    let writer = Store::open(&db).await.unwrap();
    for hash in ["aa", "bb"] {
        writer.write_recording(&recording(hash)).await.unwrap();
    }
    writer.close().await;
    if model {
        train(&db, &dir.path().join("models"), 7).await;
    }
    let store = Store::open_read_only(&db).await.unwrap();
    Fixture {
        state: AppState::new(store, dir.path().join("data")),
        dir,
        db,
    }
}

async fn send(state: &AppState, req: Request<Body>) -> (StatusCode, Value) {
    let resp = app(state.clone()).oneshot(req).await.unwrap();
    let status = resp.status();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    let v = serde_json::from_slice(&bytes)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&bytes)));
    (status, v)
}

async fn post(state: &AppState, body: &str) -> (StatusCode, Value) {
    let req = Request::post("/api/v1/predict")
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_string()))
        .unwrap();
    send(state, req).await
}

async fn get(state: &AppState, uri: &str) -> (StatusCode, Value) {
    send(state, Request::get(uri).body(Body::empty()).unwrap()).await
}

/// `n` states of car 1 (eastbound at 10 m/s) and of car 2 (northbound) every 0.1 s up
/// to 4 s into the recording.
fn histories(n: usize) -> (Vec<Value>, Vec<Value>) {
    let at = |car: u32, t: f64| {
        if car == 1 {
            json!({"x_m": -60.0 + 10.0 * t, "y_m": -1.75, "vx_mps": 10.0, "vy_mps": 0.0, "heading_rad": 0.0})
        } else {
            json!({"x_m": 1.75, "y_m": -80.0 + 10.0 * t, "vx_mps": 0.0, "vy_mps": 10.0, "heading_rad": std::f64::consts::FRAC_PI_2})
        }
    };
    let times: Vec<f64> = (0..n).map(|k| 4.0 - 0.1 * (n - 1 - k) as f64).collect();
    (
        times.iter().map(|&t| at(1, t)).collect(),
        times.iter().map(|&t| at(2, t)).collect(),
    )
}

fn error_message(v: &Value) -> String {
    v["error"]["message"]
        .as_str()
        .unwrap_or_default()
        .to_string()
}

#[tokio::test]
async fn predict_answers_from_recent_states() {
    let f = fixture(true).await;
    let (target, other) = histories(25);
    let body = json!({"recording_id": 1, "target": target, "other": other}).to_string();
    let (status, v) = post(&f.state, &body).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    let dirs = v["directions"].as_array().unwrap();
    assert_eq!(dirs.len(), 3);
    let total: f64 = dirs
        .iter()
        .map(|d| d["probability"].as_f64().unwrap())
        .sum();
    assert!((total - 1.0).abs() < 1e-4, "{v}");
    let p = v["target_first_probability"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&p));
    let path = v["trajectory"].as_array().unwrap();
    assert_eq!(path.len(), 30);
    assert!((path[29]["t_s"].as_f64().unwrap() - 3.0).abs() < 1e-9);
    assert_eq!(v["trajectory_variant"], "intention_reference");
    assert_eq!(v["history_s"], 2.0);
    // Car 1 at x = -20 m moving east at 10 m/s: three seconds on, it is east of where it
    // was (the network corrects the constant-velocity path; it cannot turn it around).
    assert!(path[29]["x_m"].as_f64().unwrap() > -10.0, "{v}");
    // The same without a site: answered (the road features are empty).
    let body = json!({"target": target, "other": other}).to_string();
    assert_eq!(post(&f.state, &body).await.0, StatusCode::OK);
}

#[tokio::test]
async fn malformed_histories_are_refused_with_reasons() {
    let f = fixture(true).await;
    let (target, other) = histories(21);
    let cases: Vec<(String, StatusCode, &str)> = vec![
        (
            "not json".into(),
            StatusCode::BAD_REQUEST,
            "not a prediction request",
        ),
        (
            json!({"target": target}).to_string(),
            StatusCode::BAD_REQUEST,
            "missing field `other`",
        ),
        (
            json!({"target": [{"x_m": 1.0}], "other": other}).to_string(),
            StatusCode::BAD_REQUEST,
            "missing field",
        ),
        (
            json!({"target": target, "other": other, "speed": 3}).to_string(),
            StatusCode::BAD_REQUEST,
            "unknown field `speed`",
        ),
        (
            json!({"target": &target[..5], "other": other}).to_string(),
            StatusCode::UNPROCESSABLE_ENTITY,
            "target has 5 states; the model needs at least 21",
        ),
        (
            json!({"target": target, "other": other, "recording_id": -1}).to_string(),
            StatusCode::BAD_REQUEST,
            "recording_id",
        ),
        (
            json!({"target": target, "other": other, "recording_id": 99}).to_string(),
            StatusCode::NOT_FOUND,
            "recording 99 not found",
        ),
    ];
    for (body, status, says) in cases {
        let (got, v) = post(&f.state, &body).await;
        assert_eq!(got, status, "{body}: {v}");
        assert!(error_message(&v).contains(says), "{body}: {v}");
    }
    let mut far = target.clone();
    far[3]["x_m"] = json!(1.0e7);
    let (got, v) = post(
        &f.state,
        &json!({"target": far, "other": other}).to_string(),
    )
    .await;
    assert_eq!(got, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    assert!(error_message(&v).contains("target state 3"), "{v}");
}

#[tokio::test]
async fn a_stored_pair_is_predicted_at_a_frame_with_what_happened() {
    let f = fixture(true).await;
    let (status, v) = get(&f.state, "/api/v1/pairs/1/prediction?frame=120").await;
    assert_eq!(status, StatusCode::OK, "{v}");
    assert_eq!(
        (v["pair_id"].as_i64(), v["frame"].as_i64()),
        (Some(1), Some(120))
    );
    let p = v["predictions"].as_array().unwrap();
    assert_eq!(p.len(), 2);
    assert_eq!(p[0]["target_vehicle"], 1_000_001);
    assert_eq!(p[0]["other_vehicle"], 1_000_002);
    assert_eq!(p[0]["actual_direction"], "GS");
    assert_eq!(p[0]["actual_first"], true);
    assert_eq!(p[1]["actual_direction"], "TL");
    // What happened: car 1 three seconds after frame 120 (x = -20 m) is at x = 10 m.
    let actual = p[0]["actual"].as_array().unwrap();
    assert_eq!(actual.len(), 30);
    assert!(
        (actual[29]["x_m"].as_f64().unwrap() - 10.0).abs() < 1e-6,
        "{v}"
    );
    assert_eq!(p[0]["trajectory"].as_array().unwrap().len(), 30);
    // Too early for a 2 s history, no frame, a bad frame, no such pair.
    let (s, v) = get(&f.state, "/api/v1/pairs/1/prediction?frame=30").await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    assert!(
        error_message(&v).contains("no 2 s history at frame 30"),
        "{v}"
    );
    let (s, v) = get(&f.state, "/api/v1/pairs/1/prediction").await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{v}");
    assert!(error_message(&v).contains("frame is required"), "{v}");
    let (s, _) = get(&f.state, "/api/v1/pairs/1/prediction?frame=-4").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let (s, _) = get(&f.state, "/api/v1/pairs/1/prediction?frame=120&x=1").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let (s, _) = get(&f.state, "/api/v1/pairs/77/prediction?frame=120").await;
    assert_eq!(s, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn without_a_model_a_503_until_one_is_trained_then_the_newest_answers() {
    let f = fixture(false).await;
    let (target, other) = histories(21);
    let body = json!({"target": target, "other": other}).to_string();
    let (status, v) = post(&f.state, &body).await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE, "{v}");
    assert_eq!(v["error"]["code"], "unavailable");
    assert!(error_message(&v).contains("urbanflow train"), "{v}");
    // A model trained while the server runs is picked up on the next request.
    let first = train(&f.db, &f.dir.path().join("models"), 7).await;
    let (status, v) = post(&f.state, &body).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    assert_eq!(v["model_version"], first.as_str());
    // And a newer one replaces it (versions name the second and the seed).
    let second = train(&f.db, &f.dir.path().join("models"), 8).await;
    assert_ne!(first, second);
    let (_, v) = post(&f.state, &body).await;
    assert_eq!(v["model_version"], second.as_str());
}
