//! The API against a real database file: every endpoint in-process through the router
//! (answers, filters, paging, ETags, bad inputs, exports parsed back), and over a real
//! socket on port 0.

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use http_body_util::BodyExt;
use serde_json::Value;
use std::io::Read;
use tower::ServiceExt;
use urbanflow::dataset::*;
use urbanflow::export::{highd, ind, ngsim};
use urbanflow::store::Store;
use urbanflow::types::*;
use urbanflow_api::{AppState, app};

const N_FRAMES: u32 = 100;

/// Four vehicles at a four-arm crossing: 1 goes straight west→east, 2 turns left, 3 (a
/// truck) turns right, 4 (a van) never crosses. Pairs (1, 2) GS–TL and (2, 3) TL–TR.
fn recording(hash: &str) -> Recording {
    let meta = RecordingMeta {
        site: "test-site".into(),
        name: format!("flight-{hash}"),
        video_path: "/v.mp4".into(),
        video_sha256: hash.into(),
        fps: 25.0,
        width_px: 1920,
        height_px: 1080,
        n_frames: N_FRAMES,
        m_per_px: 0.1,
        center_ref_px: [960.0, 540.0],
        start_time_ms: Some(1_715_070_600_000),
        tool_version: "test".into(),
        config: serde_json::json!({}),
    };
    let spec = [
        (1, VehicleClass::Car, Some(Maneuver::GoingStraight), 0, 49),
        (2, VehicleClass::Car, Some(Maneuver::TurningLeft), 10, 59),
        (3, VehicleClass::Truck, Some(Maneuver::TurningRight), 0, 29),
        (4, VehicleClass::Van, None, 40, 99),
    ];
    let mut tracks = Vec::new();
    let mut points = Vec::new();
    for (id, class, maneuver, first, last) in spec {
        tracks.push(Track {
            track_id: TrackId(id),
            class,
            length_m: 4.5,
            width_m: 1.8,
            first_frame: first,
            last_frame: last,
            maneuver,
            entry_section: maneuver.map(|_| SectionId(1)),
            exit_section: maneuver.map(|_| SectionId(3)),
        });
        for f in first..=last {
            let x = -30.0 + 0.4 * f64::from(f - first);
            let section = if x < -10.0 {
                1
            } else if x < 10.0 {
                0
            } else {
                3
            };
            points.push(TrackPoint {
                track_id: TrackId(id),
                frame: f,
                x_m: x,
                y_m: -1.75 * id as f64,
                vx_mps: 10.0,
                vy_mps: 0.0,
                ax_mps2: 0.0,
                ay_mps2: 0.0,
                heading_rad: 0.0,
                road: Some(RoadPosition {
                    section_id: SectionId(section),
                    lane_id: LaneId(if section == 0 { 0 } else { 1 + (id as u32 % 2) }),
                    s_m: x.abs(),
                    d_m: 0.0,
                }),
                interpolated: false,
            });
        }
    }
    let pair = |a, b, kind, first, pet_s| InteractionPair {
        kind,
        track_a: TrackId(a),
        track_b: TrackId(b),
        conflict_x_m: 0.0,
        conflict_y_m: 0.0,
        first_through: TrackId(first),
        pet_s,
    };
    Recording {
        meta,
        tracks,
        points,
        pairs: vec![
            pair(1, 2, PairKind::GsTl, 1, 1.5),
            pair(2, 3, PairKind::TlTr, 3, 4.0),
        ],
    }
}

struct Fixture {
    _dir: tempfile::TempDir,
    state: AppState,
    ids: [i64; 2],
}

/// Two recordings in a real database, with the ingest's files in a data dir.
async fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("api.db");
    let data = dir.path().join("data");
    let writer = Store::open(&path).await.unwrap();
    let mut ids = [0; 2];
    for (i, hash) in ["00aa", "00bb"].iter().enumerate() {
        let id = writer.write_recording(&recording(hash)).await.unwrap();
        let rec_dir = data.join(format!("recording={id}"));
        std::fs::create_dir_all(&rec_dir).unwrap();
        std::fs::write(rec_dir.join("background.png"), b"\x89PNG fake").unwrap();
        for f in ["tracks", "points", "pairs"] {
            std::fs::write(rec_dir.join(format!("{f}.parquet")), f.as_bytes()).unwrap();
        }
        ids[i] = id.0;
    }
    writer.close().await;
    let store = Store::open_read_only(&path).await.unwrap();
    Fixture {
        _dir: dir,
        state: AppState::new(store, data),
        ids,
    }
}

struct Answer {
    status: StatusCode,
    headers: axum::http::HeaderMap,
    bytes: Vec<u8>,
}

impl Answer {
    fn json(&self) -> Value {
        serde_json::from_slice(&self.bytes)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.bytes)))
    }
}

async fn send(state: &AppState, req: Request<Body>) -> Answer {
    let resp = app(state.clone()).oneshot(req).await.unwrap();
    let status = resp.status();
    let headers = resp.headers().clone();
    let bytes = resp
        .into_body()
        .collect()
        .await
        .unwrap()
        .to_bytes()
        .to_vec();
    Answer {
        status,
        headers,
        bytes,
    }
}

async fn get(state: &AppState, uri: &str) -> Answer {
    send(state, Request::get(uri).body(Body::empty()).unwrap()).await
}

async fn ok(state: &AppState, uri: &str) -> Value {
    let a = get(state, uri).await;
    assert_eq!(
        a.status,
        StatusCode::OK,
        "{uri}: {}",
        String::from_utf8_lossy(&a.bytes)
    );
    a.json()
}

#[tokio::test]
async fn health_reports_the_schema() {
    let f = fixture().await;
    let body = ok(&f.state, "/api/v1/health").await;
    assert_eq!(body["status"], "ok");
    assert_eq!(
        body["schema_version"],
        urbanflow::store::schema_version_known()
    );
}

#[tokio::test]
async fn recordings_are_listed_and_counted() {
    let f = fixture().await;
    let id = f.ids[0];
    let body = ok(&f.state, "/api/v1/recordings").await;
    assert_eq!(body["recordings"][0]["id"], id);
    assert_eq!(body["recordings"][0]["n_tracks"], 4);
    assert_eq!(body["recordings"].as_array().unwrap().len(), 2);
    let body = ok(&f.state, &format!("/api/v1/recordings/{id}")).await;
    assert_eq!(body["site"], "test-site");
    assert_eq!(body["maneuvers"]["GS"], 1);
    assert_eq!(body["maneuvers"]["unknown"], 1);
    assert_eq!(body["classes"]["truck"], 1);
    assert_eq!(body["pairs"]["GS-TL"], 1);
    assert_eq!(body["pairs"]["TL-TR"], 1);
    assert_eq!(body["duration_s"], 4.0);
    assert_eq!(body["m_per_px"], 0.1);
    assert_eq!(body["n_points"], 50 + 50 + 30 + 60);
}

#[tokio::test]
async fn recordings_carry_an_etag_and_answer_304() {
    let f = fixture().await;
    let uri = format!("/api/v1/recordings/{}/tracks?maneuver=TL", f.ids[0]);
    let first = get(&f.state, &uri).await;
    let etag = first.headers[header::ETAG].clone();
    let again = send(
        &f.state,
        Request::get(&uri)
            .header(header::IF_NONE_MATCH, etag.clone())
            .body(Body::empty())
            .unwrap(),
    )
    .await;
    assert_eq!(again.status, StatusCode::NOT_MODIFIED);
    assert!(again.bytes.is_empty());
    let other = get(&f.state, &format!("/api/v1/recordings/{}", f.ids[1])).await;
    assert_ne!(
        other.headers[header::ETAG],
        etag,
        "each recording has its own tag"
    );
}

fn track_ids(page: &Value) -> Vec<i64> {
    page["tracks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["track_id"].as_i64().unwrap())
        .collect()
}

#[tokio::test]
async fn tracks_are_filtered() {
    let f = fixture().await;
    let base = format!("/api/v1/recordings/{}/tracks", f.ids[0]);
    let q = |s: &str| format!("{base}?{s}");
    let all = ok(&f.state, &base).await;
    assert_eq!(track_ids(&all), [1, 2, 3, 4]);
    assert_eq!(all["next"], Value::Null);
    assert_eq!(all["tracks"][0]["id"], f.ids[0] * 1_000_000 + 1);
    assert_eq!(track_ids(&ok(&f.state, &q("maneuver=TL")).await), [2]);
    assert_eq!(track_ids(&ok(&f.state, &q("class=truck")).await), [3]);
    assert_eq!(track_ids(&ok(&f.state, &q("from_frame=50")).await), [2, 4]);
    assert_eq!(track_ids(&ok(&f.state, &q("to_frame=5")).await), [1, 3]);
    assert_eq!(
        track_ids(&ok(&f.state, &q("from_frame=30&to_frame=35")).await),
        [1, 2]
    );
    // Lane 2 for odd ids, lane 1 for even ones.
    assert_eq!(
        track_ids(&ok(&f.state, &q("section=1&lane=2")).await),
        [1, 3]
    );
    assert_eq!(track_ids(&ok(&f.state, &q("lane=1")).await), [2, 4]);
    // At 0.4 m a frame from x = -30 m only track 4 (60 frames) reaches the box at -10 m.
    assert_eq!(track_ids(&ok(&f.state, &q("section=0")).await), [4]);
    assert_eq!(
        track_ids(&ok(&f.state, &q("maneuver=GS&class=truck")).await),
        Vec::<i64>::new()
    );
}

#[tokio::test]
async fn track_pages_follow_next_links_to_the_end() {
    let f = fixture().await;
    let mut uri = format!("/api/v1/recordings/{}/tracks?class=car&limit=1", f.ids[0]);
    let mut seen = Vec::new();
    for _ in 0..10 {
        let page = ok(&f.state, &uri).await;
        seen.extend(track_ids(&page));
        match page["next"].as_str() {
            Some(next) => {
                assert!(
                    next.contains("class=car") && next.contains("limit=1"),
                    "{next}"
                );
                uri = next.to_string();
            }
            None => break,
        }
    }
    assert_eq!(seen, [1, 2]);
}

#[tokio::test]
async fn a_track_comes_with_its_points() {
    let f = fixture().await;
    let gid = f.ids[1] * 1_000_000 + 2;
    let meta = ok(&f.state, &format!("/api/v1/tracks/{gid}")).await;
    assert_eq!(meta["recording_id"], f.ids[1]);
    assert_eq!(meta["maneuver"], "TL");
    assert!(meta.get("points").is_none());
    let full = ok(&f.state, &format!("/api/v1/tracks/{gid}?points=true")).await;
    let points = &full["points"];
    assert_eq!(points["n_points"], 50);
    for column in urbanflow_api::points_json::POINT_COLUMNS {
        let values = points[column].as_array();
        assert_eq!(values.map(Vec::len), Some(50), "{column}");
    }
    assert_eq!(points["frame"][0], 10);
    assert_eq!(points["frame"][49], 59);
    assert_eq!(points["section_id"][0], 1);
    assert_eq!(points["lane_id"][0], 1);
    assert_eq!(points["interpolated"][0], false);
    let cut = ok(
        &f.state,
        &format!("/api/v1/tracks/{gid}?points=1&from_frame=20&to_frame=24"),
    )
    .await;
    assert_eq!(cut["points"]["n_points"], 5);
    assert_eq!(
        cut["points"]["frame"],
        serde_json::json!([20, 21, 22, 23, 24])
    );
    for missing in [f.ids[1] * 1_000_000 + 9, 999 * 1_000_000 + 1, 5] {
        let a = get(&f.state, &format!("/api/v1/tracks/{missing}")).await;
        assert_eq!(a.status, StatusCode::NOT_FOUND, "{missing}");
        assert_eq!(a.json()["error"]["code"], "not_found");
    }
}

#[tokio::test]
async fn a_frame_has_every_vehicle_in_it() {
    let f = fixture().await;
    let id = f.ids[0];
    let frame = ok(&f.state, &format!("/api/v1/recordings/{id}/frames/45")).await;
    assert_eq!(frame["time_s"], 1.8);
    let vehicles = frame["vehicles"].as_array().unwrap();
    let ids: Vec<i64> = vehicles
        .iter()
        .map(|v| v["track_id"].as_i64().unwrap())
        .collect();
    assert_eq!(ids, [1, 2, 4]);
    assert_eq!(vehicles[0]["state"]["frame"], 45);
    assert_eq!(vehicles[0]["state"]["x_m"], -30.0 + 0.4 * 45.0);
    assert_eq!(vehicles[2]["class"], "van");
    let empty = ok(&f.state, &format!("/api/v1/recordings/{id}/frames/99")).await;
    assert_eq!(empty["vehicles"].as_array().unwrap().len(), 1);
    let beyond = get(&f.state, &format!("/api/v1/recordings/{id}/frames/100")).await;
    assert_eq!(beyond.status, StatusCode::NOT_FOUND);
    assert!(
        beyond.json()["error"]["message"]
            .as_str()
            .unwrap()
            .contains("0 to 99")
    );
}

#[tokio::test]
async fn pairs_are_filtered_and_paged() {
    let f = fixture().await;
    let all = ok(&f.state, "/api/v1/pairs").await;
    assert_eq!(all["pairs"].as_array().unwrap().len(), 4);
    let one = ok(&f.state, &format!("/api/v1/pairs?recording={}", f.ids[1])).await;
    let pairs = one["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 2);
    assert!(pairs.iter().all(|p| p["recording_id"] == f.ids[1]));
    assert_eq!(pairs[0]["vehicle_a"], f.ids[1] * 1_000_000 + 1);
    let kind = ok(&f.state, "/api/v1/pairs?kind=GS-TL").await;
    assert!(
        kind["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p["kind"] == "GS-TL")
    );
    assert_eq!(kind["pairs"].as_array().unwrap().len(), 2);
    let first = ok(&f.state, "/api/v1/pairs?first_through=TR").await;
    assert!(
        first["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p["first_through"] == 3)
    );
    assert_eq!(first["pairs"].as_array().unwrap().len(), 2);
    let close = ok(&f.state, "/api/v1/pairs?max_pet_s=2").await;
    assert!(
        close["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p["pet_s"] == 1.5)
    );
    // Paged one at a time, the four pairs come back in id order, each once.
    let mut uri = "/api/v1/pairs?limit=1".to_string();
    let mut seen = Vec::new();
    while let Some(next) = {
        let page = ok(&f.state, &uri).await;
        seen.extend(
            page["pairs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["id"].as_i64().unwrap()),
        );
        page["next"].as_str().map(str::to_string)
    } {
        uri = next;
        assert!(seen.len() < 10);
    }
    let mut sorted = seen.clone();
    sorted.sort();
    sorted.dedup();
    assert_eq!(seen, sorted);
    assert_eq!(seen.len(), 4);
}

#[tokio::test]
async fn a_pair_comes_with_both_vehicles_over_the_shared_frames() {
    let f = fixture().await;
    let page = ok(
        &f.state,
        &format!("/api/v1/pairs?recording={}&kind=GS-TL", f.ids[0]),
    )
    .await;
    let id = page["pairs"][0]["id"].as_i64().unwrap();
    let pair = ok(&f.state, &format!("/api/v1/pairs/{id}")).await;
    assert_eq!(pair["kind"], "GS-TL");
    assert_eq!(pair["window"]["from_frame"], 10);
    assert_eq!(pair["window"]["to_frame"], 49);
    let v = pair["vehicles"].as_array().unwrap();
    assert_eq!(v[0]["track_id"], 1);
    assert_eq!(v[1]["track_id"], 2);
    for vehicle in v {
        let points = &vehicle["points"];
        assert_eq!(points["n_points"], 40);
        assert_eq!(points["frame"].as_array().unwrap().len(), 40);
        assert_eq!(points["frame"][0], 10);
    }
    let a = get(&f.state, "/api/v1/pairs/123456").await;
    assert_eq!(a.status, StatusCode::NOT_FOUND);
}

/// Every bad input named by the issue, on every endpoint it can reach: a 4xx with a JSON
/// error body, never a 500 and never a page of data.
#[tokio::test]
async fn bad_inputs_get_4xx_json_errors() {
    let f = fixture().await;
    let id = f.ids[0];
    let cases: Vec<String> = vec![
        "/api/v1/recordings/abc".into(),
        "/api/v1/recordings/-1".into(),
        "/api/v1/recordings/1.5".into(),
        "/api/v1/recordings/99999999999999999999999".into(),
        "/api/v1/recordings/1%27%20OR%20%271%27%3D%271".into(),
        "/api/v1/recordings?x=1".into(),
        format!("/api/v1/recordings/{id}/tracks?maneuver=XX"),
        format!("/api/v1/recordings/{id}/tracks?maneuver=GS%27%3B%20DROP%20TABLE%20tracks%3B--"),
        format!("/api/v1/recordings/{id}/tracks?class=spaceship"),
        format!("/api/v1/recordings/{id}/tracks?limit=-1"),
        format!("/api/v1/recordings/{id}/tracks?limit=0"),
        format!("/api/v1/recordings/{id}/tracks?limit=1000000"),
        format!("/api/v1/recordings/{id}/tracks?limit=ten"),
        format!("/api/v1/recordings/{id}/tracks?after=zzz"),
        format!("/api/v1/recordings/{id}/tracks?after=1%20OR%201%3D1"),
        format!("/api/v1/recordings/{id}/tracks?section=-2"),
        format!("/api/v1/recordings/{id}/tracks?lane=one"),
        format!("/api/v1/recordings/{id}/tracks?from_frame=x"),
        format!("/api/v1/recordings/{id}/tracks?limit=1&limit=2"),
        format!("/api/v1/recordings/{id}/tracks?manoeuvre=GS"),
        "/api/v1/recordings/abc/tracks".into(),
        "/api/v1/recordings/999/tracks".into(),
        format!("/api/v1/recordings/{id}/frames/abc"),
        format!("/api/v1/recordings/{id}/frames/-3"),
        "/api/v1/recordings/999/frames/0".into(),
        "/api/v1/tracks/abc".into(),
        "/api/v1/tracks/1;DROP TABLE tracks".replace(' ', "%20"),
        format!("/api/v1/tracks/{}?points=maybe", id * 1_000_000 + 1),
        "/api/v1/pairs?kind=GS-XX".into(),
        "/api/v1/pairs?first_through=1".into(),
        "/api/v1/pairs?max_pet_s=-1".into(),
        "/api/v1/pairs?max_pet_s=NaN".into(),
        "/api/v1/pairs?max_pet_s=soon".into(),
        "/api/v1/pairs?limit=-5".into(),
        "/api/v1/pairs?limit=99999".into(),
        "/api/v1/pairs?after=%27%20OR%201%3D1--".into(),
        "/api/v1/pairs?recording=abc".into(),
        "/api/v1/pairs/abc".into(),
        "/api/v1/pairs/0x10".into(),
        format!("/api/v1/recordings/{id}/export/xls"),
        format!("/api/v1/recordings/{id}/export/ngsim%27%3B--"),
        "/api/v1/recordings/999/export/ngsim".into(),
        "/api/v1/recordings/abc/export/ngsim".into(),
        "/api/v1/export/xls".into(),
        "/api/v1/export/ngsim?recordings=1,abc".into(),
        "/api/v1/export/ngsim?recordings=999".into(),
        "/api/v1/export/ngsim?recordings=1%29%3B%20DROP%20TABLE%20recordings".into(),
        "/api/v1/nothing-here".into(),
    ];
    for uri in &cases {
        let a = get(&f.state, uri).await;
        assert!(a.status.is_client_error(), "{uri}: {}", a.status);
        let body = a.json();
        let code = body["error"]["code"]
            .as_str()
            .unwrap_or_else(|| panic!("{uri}: {body}"));
        assert!(
            ["bad_request", "not_found"].contains(&code),
            "{uri}: {body}"
        );
        let message = body["error"]["message"].as_str().unwrap();
        assert!(
            !message.contains("sqlx") && !message.contains("/tmp"),
            "{uri}: {message}"
        );
    }
    // Nothing was dropped.
    assert_eq!(
        ok(&f.state, "/api/v1/recordings").await["recordings"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
}

#[tokio::test]
async fn other_methods_and_big_bodies_get_json_errors_too() {
    let f = fixture().await;
    let a = send(
        &f.state,
        Request::post("/api/v1/recordings")
            .body(Body::from("{}"))
            .unwrap(),
    )
    .await;
    assert_eq!(a.status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(a.json()["error"]["code"], "method_not_allowed");
    let big = vec![b'x'; urbanflow_api::BODY_LIMIT_BYTES + 1];
    let a = send(
        &f.state,
        Request::post("/api/v1/recordings")
            .header(header::CONTENT_LENGTH, big.len())
            .body(Body::from(big))
            .unwrap(),
    )
    .await;
    assert_eq!(a.status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(a.json()["error"]["code"], "payload_too_large");
}

fn csv_rows(bytes: &[u8]) -> (String, Vec<csv::StringRecord>) {
    let mut r = csv::Reader::from_reader(bytes);
    let header = r.headers().unwrap().iter().collect::<Vec<_>>().join(",");
    let rows = r.records().map(|r| r.unwrap()).collect();
    (header, rows)
}

fn unzip(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes.to_vec())).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut file = zip.by_index(i).unwrap();
            let mut out = Vec::new();
            file.read_to_end(&mut out).unwrap();
            (file.name().unwrap().to_string(), out)
        })
        .collect()
}

#[tokio::test]
async fn each_export_format_downloads_and_parses_back() {
    let f = fixture().await;
    let id = f.ids[0];
    let dl = |format: &str| format!("/api/v1/recordings/{id}/export/{format}");

    let a = get(&f.state, &dl("ngsim")).await;
    assert_eq!(a.status, StatusCode::OK);
    assert!(
        a.headers[header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    assert!(
        a.headers[header::CONTENT_DISPOSITION]
            .to_str()
            .unwrap()
            .contains(&format!("urbanflow-recording-{id}-ngsim.csv"))
    );
    let (head, rows) = csv_rows(&a.bytes);
    assert_eq!(head, ngsim::HEADER);
    // 25 fps to 10 Hz: tracks of 50, 50, 30 and 60 frames.
    let expected: u32 = [(0, 49), (10, 59), (0, 29), (40, 99)]
        .iter()
        .map(|&(a, b)| ngsim::frames_10hz(a, b, 25.0))
        .sum();
    assert_eq!(rows.len() as u32, expected);

    let a = get(&f.state, &dl("csv")).await;
    assert_eq!(a.status, StatusCode::OK);
    let (_, rows) = csv_rows(&a.bytes);
    assert_eq!(rows.len(), 190);

    let a = get(&f.state, &dl("highd")).await;
    assert_eq!(a.status, StatusCode::OK);
    assert_eq!(a.headers[header::CONTENT_TYPE], "application/zip");
    let files = unzip(&a.bytes);
    let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    let p = format!("{id:02}");
    assert_eq!(
        names,
        [
            format!("{p}_tracks.csv"),
            format!("{p}_tracksMeta.csv"),
            format!("{p}_recordingMeta.csv")
        ]
    );
    let (head, rows) = csv_rows(&files[0].1);
    assert_eq!(head, highd::TRACKS_HEADER);
    assert_eq!(rows.len(), 190);

    let a = get(&f.state, &dl("ind")).await;
    let files = unzip(&a.bytes);
    assert_eq!(files[0].0, format!("{p}_background.png"));
    assert_eq!(files[0].1, b"\x89PNG fake");
    assert_eq!(csv_rows(&files[1].1).0, ind::TRACKS_HEADER);
    assert!(
        files
            .iter()
            .any(|(n, _)| n == "visualizer_params/visualizer_params.json")
    );

    let a = get(&f.state, &dl("parquet")).await;
    let files = unzip(&a.bytes);
    assert_eq!(files.len(), 3);
    assert_eq!(
        files[1],
        (format!("recording={id}/points.parquet"), b"points".to_vec())
    );
}

#[tokio::test]
async fn a_missing_ingest_file_is_a_clean_404_before_any_byte() {
    let f = fixture().await;
    let id = f.ids[1];
    std::fs::remove_file(
        f.state
            .data_dir
            .join(format!("recording={id}/background.png")),
    )
    .unwrap();
    let a = get(&f.state, &format!("/api/v1/recordings/{id}/export/ind")).await;
    assert_eq!(a.status, StatusCode::NOT_FOUND);
    let message = a.json()["error"]["message"].as_str().unwrap().to_string();
    assert!(message.contains("background.png"), "{message}");
    assert!(
        !message.contains(f.state.data_dir.to_str().unwrap()),
        "{message}"
    );
}

/// A small HTTP/1.1 client: the status, the headers and the de-chunked body.
fn http_get(addr: std::net::SocketAddr, path: &str) -> (u16, String, Vec<u8>) {
    use std::io::Write;
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
    let head = String::from_utf8(raw[..split].to_vec()).unwrap();
    let mut body = raw[split + 4..].to_vec();
    let status = head[9..12].parse().unwrap();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        let mut out = Vec::new();
        let mut rest = &body[..];
        loop {
            let eol = rest.windows(2).position(|w| w == b"\r\n").unwrap();
            let size = usize::from_str_radix(std::str::from_utf8(&rest[..eol]).unwrap().trim(), 16)
                .unwrap();
            if size == 0 {
                break;
            }
            out.extend_from_slice(&rest[eol + 2..eol + 2 + size]);
            rest = &rest[eol + 2 + size + 2..];
        }
        body = out;
    }
    (status, head, body)
}

#[tokio::test]
async fn serves_over_a_real_socket_and_streams_the_whole_dataset() {
    let f = fixture().await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let state = f.state.clone();
    let server = tokio::spawn(async move { axum::serve(listener, app(state)).await.unwrap() });
    let ids = f.ids;
    let (health, csv_all, ngsim_two, highd_all) = tokio::task::spawn_blocking(move || {
        (
            http_get(addr, "/api/v1/health"),
            http_get(addr, "/api/v1/export/csv"),
            http_get(
                addr,
                &format!("/api/v1/export/ngsim?recordings={},{}", ids[1], ids[0]),
            ),
            http_get(addr, "/api/v1/export/highd"),
        )
    })
    .await
    .unwrap();
    assert_eq!(health.0, 200);
    assert!(String::from_utf8_lossy(&health.2).contains("\"status\":\"ok\""));

    assert_eq!(csv_all.0, 200, "{}", csv_all.1);
    let (_, rows) = csv_rows(&csv_all.2);
    assert_eq!(rows.len(), 2 * 190);

    // Database-wide vehicle ids keep the two recordings' vehicles apart.
    assert_eq!(ngsim_two.0, 200);
    let (_, rows) = csv_rows(&ngsim_two.2);
    let vehicles: std::collections::BTreeSet<&str> = rows.iter().map(|r| &r[0]).collect();
    assert_eq!(vehicles.len(), 8);
    assert!(vehicles.contains(format!("{}", ids[1] * 1_000_000 + 4).as_str()));

    assert_eq!(highd_all.0, 200);
    let files = unzip(&highd_all.2);
    assert_eq!(files.len(), 6);
    server.abort();
}

/// Puts example values into a documented path.
fn example_path(op: &urbanflow_api::openapi::Operation, recording: i64) -> String {
    op.path
        .replace(
            "{id}",
            &match op.id {
                "getTrack" => (recording * 1_000_000 + 1).to_string(),
                "getPair" | "getPairPrediction" => "1".to_string(),
                _ => recording.to_string(),
            },
        )
        .replace("{frame}", "3")
        .replace("{format}", "csv")
        + if op.id == "getPairPrediction" {
            "?frame=3"
        } else {
            ""
        }
}

#[tokio::test]
async fn every_documented_operation_is_served() {
    let f = fixture().await;
    use urbanflow_api::openapi::Method;
    for op in urbanflow_api::openapi::OPERATIONS {
        let uri = example_path(op, f.ids[0]);
        let a = match op.method {
            Method::Get => get(&f.state, &uri).await,
            Method::Post(_) => {
                let state = serde_json::json!({"x_m": -30.0, "y_m": -1.75, "vx_mps": 10.0, "vy_mps": 0.0, "heading_rad": 0.0});
                let body = serde_json::json!({"target": vec![state.clone(); 21], "other": vec![state; 21]});
                let req = Request::post(&uri)
                    .header(header::CONTENT_TYPE, "application/json")
                    .body(Body::from(body.to_string()))
                    .unwrap();
                send(&f.state, req).await
            }
        };
        if op.model {
            // No model is trained in this database: a clear 503, not a crash.
            assert_eq!(a.status, StatusCode::SERVICE_UNAVAILABLE, "{} {uri}", op.id);
            let msg = a.json()["error"]["message"].as_str().unwrap().to_string();
            assert!(msg.contains("urbanflow train"), "{msg}");
            continue;
        }
        assert_eq!(a.status, StatusCode::OK, "{} {uri}", op.id);
        assert_eq!(
            op.etag,
            a.headers.contains_key(header::ETAG),
            "{} {uri}",
            op.id
        );
    }
}

fn refs<'a>(v: &'a Value, out: &mut Vec<&'a str>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                match (k.as_str(), v) {
                    ("$ref", Value::String(r)) => out.push(r),
                    _ => refs(v, out),
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|v| refs(v, out)),
        _ => {}
    }
}

#[tokio::test]
async fn the_openapi_document_is_consistent() {
    let f = fixture().await;
    let doc = ok(&f.state, "/api/openapi.json").await;
    assert_eq!(doc["openapi"], "3.1.0");
    let mut found = Vec::new();
    refs(&doc, &mut found);
    assert!(!found.is_empty());
    for r in found {
        let name = r
            .strip_prefix("#/components/schemas/")
            .unwrap_or_else(|| panic!("{r}"));
        assert!(
            doc["components"]["schemas"].get(name).is_some(),
            "dangling {r}"
        );
    }
    let mut op_ids = std::collections::BTreeSet::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        let op = item.get("get").or_else(|| item.get("post")).unwrap();
        assert!(op_ids.insert(op["operationId"].as_str().unwrap().to_string()));
        let declared: std::collections::BTreeSet<&str> = op["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["in"] == "path")
            .map(|p| p["name"].as_str().unwrap())
            .collect();
        let in_path: std::collections::BTreeSet<&str> = path
            .split('/')
            .filter_map(|s| s.strip_prefix('{').and_then(|s| s.strip_suffix('}')))
            .collect();
        assert_eq!(declared, in_path, "{path}");
        assert!(op["responses"]["200"].is_object() && op["responses"]["400"].is_object());
    }
}

/// The document passes an independent OpenAPI 3.1 validator (openapi-spec-validator from
/// PyPI, which `scripts/setup.sh` installs into `.cache/venv`).
#[tokio::test]
async fn the_openapi_document_validates() {
    let f = fixture().await;
    let doc = get(&f.state, "/api/openapi.json").await;
    let file = f._dir.path().join("openapi.json");
    std::fs::write(&file, &doc.bytes).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let validator = root.join(".cache/venv/bin/openapi-spec-validator");
    assert!(
        validator.is_file(),
        "{} is missing: run scripts/setup.sh",
        validator.display()
    );
    let out = std::process::Command::new(&validator)
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A second ask is answered from memory, the same bytes and ETag (and a 304 for the
/// tag); a server without a cache answers the same; a new recording drops what was kept.
#[tokio::test]
async fn cached_answers_equal_fresh_ones_until_the_recordings_change() {
    let f = fixture().await;
    let uris = [
        format!("/api/v1/recordings/{}/tracks?maneuver=TL", f.ids[0]),
        format!("/api/v1/recordings/{}/frames/45", f.ids[0]),
        "/api/v1/pairs?kind=GS-TL".to_string(),
        "/api/v1/recordings".to_string(),
    ];
    for uri in &uris {
        let first = get(&f.state, uri).await;
        let (entries, _) = f.state.cache.size();
        let second = get(&f.state, uri).await;
        assert_eq!(
            f.state.cache.size().0,
            entries,
            "{uri}: a hit stores nothing"
        );
        assert!(entries > 0);
        assert_eq!(first.bytes, second.bytes, "{uri}");
        assert_eq!(
            first.headers.get(header::ETAG),
            second.headers.get(header::ETAG)
        );
        if let Some(tag) = first.headers.get(header::ETAG) {
            let again = send(
                &f.state,
                Request::get(uri.as_str())
                    .header(header::IF_NONE_MATCH, tag)
                    .body(Body::empty())
                    .unwrap(),
            )
            .await;
            assert_eq!(again.status, StatusCode::NOT_MODIFIED, "{uri}");
        }
    }
    // The same answers from a server that keeps nothing.
    let path = f._dir.path().join("api.db");
    let bare = AppState::with_cache(
        Store::open_read_only(&path).await.unwrap(),
        f.state.data_dir.clone(),
        0,
    );
    for uri in &uris {
        assert_eq!(
            get(&f.state, uri).await.bytes,
            get(&bare, uri).await.bytes,
            "{uri}"
        );
    }
    assert_eq!(bare.cache.size().0, 0);
    // Downloads are streamed, never kept.
    let before = f.state.cache.size().0;
    get(
        &f.state,
        &format!("/api/v1/recordings/{}/export/csv", f.ids[0]),
    )
    .await;
    assert_eq!(f.state.cache.size().0, before);
    // A new recording lands: the watcher drops the cache and the list shows it.
    let watcher = tokio::spawn(urbanflow_api::cache::watch_generation(f.state.clone()));
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    let writer = Store::open(&path).await.unwrap();
    writer.write_recording(&recording("00cc")).await.unwrap();
    writer.close().await;
    tokio::time::sleep(urbanflow_api::cache::GENERATION_POLL * 2).await;
    let list = ok(&f.state, "/api/v1/recordings").await;
    assert_eq!(list["recordings"].as_array().unwrap().len(), 3);
    watcher.abort();
}

#[tokio::test]
async fn the_viewer_and_its_background_are_served() {
    let f = fixture().await;
    let mut n = 0;
    for path in urbanflow_api::routes::viewer::asset_paths() {
        let a = get(&f.state, path).await;
        assert_eq!(a.status, StatusCode::OK, "{path}");
        assert!(a.bytes.len() > 100, "{path} is {} bytes", a.bytes.len());
        let kind = a.headers[header::CONTENT_TYPE]
            .to_str()
            .unwrap()
            .to_string();
        let want = match path.rsplit('.').next() {
            Some("js") => "text/javascript",
            Some("css") => "text/css",
            _ => "text/html",
        };
        assert!(kind.starts_with(want), "{path}: {kind}");
        n += 1;
    }
    assert_eq!(n, 5);
    let page = String::from_utf8(get(&f.state, "/").await.bytes).unwrap();
    for asset in [
        "/viewer/app.js",
        "/viewer/uPlot.iife.min.js",
        "/viewer/style.css",
    ] {
        assert!(page.contains(asset), "the page loads {asset}");
    }
    let id = f.ids[0];
    let a = get(&f.state, &format!("/api/v1/recordings/{id}/background.png")).await;
    assert_eq!(a.status, StatusCode::OK);
    assert_eq!(a.headers[header::CONTENT_TYPE], "image/png");
    assert_eq!(a.bytes, b"\x89PNG fake");
    std::fs::remove_file(
        f.state
            .data_dir
            .join(format!("recording={id}/background.png")),
    )
    .unwrap();
    let gone = get(&f.state, &format!("/api/v1/recordings/{id}/background.png")).await;
    assert_eq!(gone.status, StatusCode::NOT_FOUND);
    assert_eq!(gone.json()["error"]["code"], "not_found");
    let none = get(&f.state, "/api/v1/recordings/999/background.png").await;
    assert_eq!(none.status, StatusCode::NOT_FOUND);
}
