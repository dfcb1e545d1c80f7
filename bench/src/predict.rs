//! `--predict`: `POST /api/v1/predict` and `GET /api/v1/pairs/{id}/prediction` of our
//! server alone, on the database's newest model, at one connection and at
//! `--connections`.

use crate::Cli;
use crate::client::{get_json, post_request, request};
use crate::load::load_requests;
use crate::report::{self, PredictRow};
use crate::servers::start_ours;
use anyhow::{Context, Result, ensure};
use std::net::SocketAddr;

/// Stored pairs listed to find those a prediction is asked for.
const PAIRS_LISTED: usize = 400;
/// Stored pairs a prediction is asked for, at most.
const MAX_PAIRS_ASKED: usize = 64;
/// How far into the frames both vehicles of a pair share the prediction is asked for, s:
/// past the 2 s of history the models read.
const PREDICTION_AT_S: f64 = 2.5;
/// The frame rate taken for a recording whose answer has none, frames/s.
const DEFAULT_FPS: f64 = 30.0;

/// One endpoint measured, with the requests sent to it round-robin.
struct Endpoint {
    name: &'static str,
    requests: Vec<Vec<u8>>,
}

/// `--predict`: `POST /api/v1/predict` and `GET /api/v1/pairs/{id}/prediction` of our
/// server on the database's newest model, at one connection and at `--connections`.
pub fn predict_bench(cli: &Cli) -> Result<()> {
    ensure!(
        cli.server.is_file(),
        "no server at {} (cargo build --release -p urbanflow-api, or pass --server)",
        cli.server.display()
    );
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let ours = start_ours(cli)?;
    let addr = ours.addr;
    let rows = rt.block_on(async {
        let health = get_json(addr, "/api/v1/health").await?;
        let model = health["prediction_model"]["version"]
            .as_str()
            .map(str::to_string)
            .context(
                "the database has no prediction model: run `urbanflow train --db` on it first",
            )?;
        log!("urbanflow-api on {addr}, model {model}");
        let mut rows = Vec::new();
        for endpoint in endpoints(addr).await? {
            let name = endpoint.name;
            for n in [1, cli.connections] {
                log!("{name}, {n} connection(s)");
                let m = load_requests(name, addr, endpoint.requests.clone(), n, cli.seconds).await;
                rows.push(PredictRow {
                    endpoint: name,
                    connections: n,
                    measured: m,
                });
            }
        }
        anyhow::Ok(rows)
    })?;
    drop(ours);
    report::print_predict(&rows, cli.json)
}

/// The two endpoints and their requests: a prediction for each of up to
/// [`MAX_PAIRS_ASKED`] stored pairs at [`PREDICTION_AT_S`] into the frames both vehicles
/// share, and one client's states posted.
async fn endpoints(addr: SocketAddr) -> Result<[Endpoint; 2]> {
    // Stored pairs at a moment 2.5 s into the frames both vehicles share.
    let pairs = get_json(addr, &format!("/api/v1/pairs?limit={PAIRS_LISTED}")).await?;
    let mut fps_of = std::collections::HashMap::new();
    let mut gets = Vec::new();
    for p in pairs["pairs"].as_array().into_iter().flatten() {
        if gets.len() >= MAX_PAIRS_ASKED {
            break;
        }
        let (Some(id), Some(rec)) = (p["id"].as_i64(), p["recording_id"].as_i64()) else {
            continue;
        };
        let d = get_json(addr, &format!("/api/v1/pairs/{id}")).await?;
        let fps = match fps_of.get(&rec) {
            Some(&f) => f,
            None => {
                let r = get_json(addr, &format!("/api/v1/recordings/{rec}")).await?;
                let f = r["fps"].as_f64().unwrap_or(DEFAULT_FPS);
                fps_of.insert(rec, f);
                f
            }
        };
        let (from, to) = (
            d["window"]["from_frame"].as_i64().unwrap_or(0),
            d["window"]["to_frame"].as_i64().unwrap_or(0),
        );
        let frame = from + (PREDICTION_AT_S * fps).ceil() as i64;
        if frame < to {
            gets.push(format!("/api/v1/pairs/{id}/prediction?frame={frame}"));
        }
    }
    ensure!(
        !gets.is_empty(),
        "no stored pair shares {PREDICTION_AT_S} s of frames"
    );
    // A client's states: two vehicles approaching the centre, 2 s at 10 Hz.
    let state = |x: f64, y: f64, vx: f64, vy: f64| serde_json::json!({"x_m": x, "y_m": y, "vx_mps": vx, "vy_mps": vy, "heading_rad": vy.atan2(vx)});
    let rec = *fps_of.keys().next().unwrap_or(&1);
    let body = serde_json::json!({
        "recording_id": rec,
        "target": (0..21).map(|k| state(-50.0 + k as f64, -1.75, 10.0, 0.0)).collect::<Vec<_>>(),
        "other": (0..21).map(|k| state(1.75, -60.0 + k as f64, 0.0, 10.0)).collect::<Vec<_>>(),
    })
    .to_string();
    Ok([
        Endpoint {
            name: "POST /api/v1/predict",
            requests: vec![post_request(addr, "/api/v1/predict", &body)],
        },
        Endpoint {
            name: "GET /api/v1/pairs/{id}/prediction",
            requests: gets.iter().map(|p| request(addr, p)).collect(),
        },
    ])
}
