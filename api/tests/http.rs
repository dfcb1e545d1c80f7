//! The API against a real database file: in-process through the router, and once over a
//! real socket.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use http_body_util::BodyExt;
use std::sync::Arc;
use tower::ServiceExt;
use urbanflow::dataset::*;
use urbanflow::store::Store;
use urbanflow::types::*;
use urbanflow_api::{AppState, app};

fn recording() -> Recording {
    let meta = RecordingMeta {
        site: "test-site".into(),
        name: "flight".into(),
        video_path: "/v.mp4".into(),
        video_sha256: "00ff".into(),
        fps: 25.0,
        width_px: 1920,
        height_px: 1080,
        n_frames: 50,
        m_per_px: 0.1,
        center_ref_px: [960.0, 540.0],
        start_time_ms: None,
        tool_version: "test".into(),
        config: serde_json::json!({}),
    };
    let track = |id, m| Track {
        track_id: TrackId(id),
        class: VehicleClass::Car,
        length_m: 4.5,
        width_m: 1.8,
        first_frame: 0,
        last_frame: 0,
        maneuver: m,
        entry_section: None,
        exit_section: None,
    };
    let point = |id| TrackPoint {
        track_id: TrackId(id),
        frame: 0,
        x_m: 0.0,
        y_m: 0.0,
        vx_mps: 0.0,
        vy_mps: 0.0,
        ax_mps2: 0.0,
        ay_mps2: 0.0,
        heading_rad: 0.0,
        road: None,
        interpolated: false,
    };
    Recording {
        meta,
        tracks: vec![
            track(1, Some(Maneuver::GoingStraight)),
            track(2, Some(Maneuver::TurningLeft)),
            track(3, None),
        ],
        points: vec![point(1), point(2), point(3)],
        pairs: vec![InteractionPair {
            kind: PairKind::GsTl,
            track_a: TrackId(1),
            track_b: TrackId(2),
            conflict_x_m: 0.0,
            conflict_y_m: 0.0,
            first_through: TrackId(1),
            pet_s: 2.0,
        }],
    }
}

async fn state() -> (tempfile::TempDir, AppState, i64) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("api.db");
    let writer = Store::open(&path).await.unwrap();
    let id = writer.write_recording(&recording()).await.unwrap();
    writer.close().await;
    let store = Store::open_read_only(&path).await.unwrap();
    (
        dir,
        AppState {
            store: Arc::new(store),
        },
        id.0,
    )
}

async fn get(state: &AppState, uri: &str) -> (StatusCode, serde_json::Value) {
    let resp = app(state.clone())
        .oneshot(Request::get(uri).body(Body::empty()).unwrap())
        .await
        .unwrap();
    let status = resp.status();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    (status, serde_json::from_slice(&bytes).unwrap())
}

#[tokio::test]
async fn health_reports_the_schema() {
    let (_dir, state, _) = state().await;
    let (status, body) = get(&state, "/api/v1/health").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body["status"], "ok");
    assert_eq!(
        body["schema_version"],
        urbanflow::store::schema_version_known()
    );
}

#[tokio::test]
async fn recordings_are_listed_and_counted() {
    let (_dir, state, id) = state().await;
    let (status, body) = get(&state, "/api/v1/recordings").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body["recordings"][0]["id"], id);
    assert_eq!(body["recordings"][0]["n_tracks"], 3);
    let (status, body) = get(&state, &format!("/api/v1/recordings/{id}")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body["maneuvers"]["GS"], 1);
    assert_eq!(body["maneuvers"]["unknown"], 1);
    assert_eq!(body["pairs"]["GS-TL"], 1);
    assert_eq!(body["duration_s"], 2.0);
}

#[tokio::test]
async fn errors_are_json_with_codes() {
    let (_dir, state, _) = state().await;
    let (status, body) = get(&state, "/api/v1/recordings/999").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(body["error"]["code"], "not_found");
    let (status, body) = get(&state, "/api/v1/recordings/abc").await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("integer")
    );
    let (status, _) = get(&state, "/api/v1/nothing-here").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn serves_over_a_real_socket() {
    let (_dir, state, _) = state().await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let server = tokio::spawn(async move { axum::serve(listener, app(state)).await.unwrap() });
    let body = tokio::task::spawn_blocking(move || {
        use std::io::{Read, Write};
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        write!(
            s,
            "GET /api/v1/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    })
    .await
    .unwrap();
    assert!(body.starts_with("HTTP/1.1 200"), "{body}");
    assert!(body.contains("\"status\":\"ok\""), "{body}");
    server.abort();
}
