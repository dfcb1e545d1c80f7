//! The report: the table (or with `--json` one JSON object) of the comparison, and the
//! table (or JSON list) of the `--predict` bench, on stdout.

use crate::compare::Compared;
use crate::export::Export;
use crate::load::Measured;
use crate::samples::Samples;

pub struct Report<'a> {
    pub db: String,
    /// Our server's response cache, MiB (0 = off).
    pub cache_mib: usize,
    pub db_bytes: u64,
    pub datasette_version: String,
    pub connections: u32,
    pub seconds: u64,
    pub warm_up_s: u64,
    pub client_threads: u32,
    pub samples: &'a Samples,
    pub results: Vec<Compared>,
    pub export: Option<Export>,
}

/// `x` rounded to `digits` decimals, `null` when not finite.
fn round(x: f64, digits: i32) -> serde_json::Value {
    let f = 10f64.powi(digits);
    serde_json::Number::from_f64((x * f).round() / f)
        .map(serde_json::Value::Number)
        .unwrap_or(serde_json::Value::Null)
}

/// `x` with `digits` decimals and `unit`, `-` when not finite (no request completed).
fn fixed(x: f64, digits: usize, unit: &str) -> String {
    if x.is_finite() {
        format!("{x:.digits$}{unit}")
    } else {
        "-".to_string()
    }
}

fn mib(bytes: u64) -> f64 {
    bytes as f64 / (1024.0 * 1024.0)
}

impl Report<'_> {
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let measured = |m: &Measured| {
            json!({
                "rps": round(m.rps, 1),
                "p50_ms": round(m.p50_ms, 3),
                "p99_ms": round(m.p99_ms, 3),
                "failed": m.failed,
                "unfinished": m.unfinished,
            })
        };
        let mut queries = serde_json::Map::new();
        for c in &self.results {
            let v = match &c.result {
                Ok((a, b)) => json!({
                    "ours": measured(a),
                    "datasette": measured(b),
                    "ratio": round(a.rps / b.rps, 3),
                }),
                Err(why) => json!({ "skipped": why }),
            };
            queries.insert(c.name.to_string(), v);
        }
        let export = self.export.as_ref().map(|e| {
            json!({
                "points": e.points,
                "ours_s": round(e.ours_s, 3),
                "sqlite3_s": round(e.sqlite3_s, 3),
                "ours_points_per_s": round(e.ours_points_per_s, 0),
                "sqlite3_points_per_s": round(e.sqlite3_points_per_s, 0),
                "speed_ratio": round(e.speed_ratio, 3),
                "ours_bytes": e.ours_bytes,
                "sqlite3_bytes": e.sqlite3_bytes,
                "peak_rss_mib": round(e.peak_rss_mib, 1),
                "sqlite3_peak_rss_mib": round(e.sqlite3_peak_rss_mib, 1),
            })
        });
        let s = self.samples;
        json!({
            "db": self.db,
            "db_bytes": self.db_bytes,
            "recordings": s.n_recordings,
            "tracks": s.n_tracks,
            "points": s.n_points,
            "pairs": s.n_pairs,
            "maneuver": s.maneuver,
            "pair_kind": s.pair_kind,
            "datasette_version": self.datasette_version,
            "connections": self.connections,
            "cache_mib": self.cache_mib,
            "seconds": self.seconds,
            "warm_up_s": self.warm_up_s,
            "client_threads": self.client_threads,
            "queries": queries,
            "export": export,
        })
    }

    pub fn print(&self) {
        let s = self.samples;
        println!(
            "urbanflow-api vs Datasette {} on {} ({:.1} MiB: {} recordings, {} tracks, {} points, \
             {} pairs; maneuver {}, pair kind {})",
            self.datasette_version,
            self.db,
            mib(self.db_bytes),
            s.n_recordings,
            s.n_tracks,
            s.n_points,
            s.n_pairs,
            s.maneuver.as_deref().unwrap_or("-"),
            s.pair_kind.as_deref().unwrap_or("-"),
        );
        println!(
            "load: {} keep-alive HTTP/1.1 connections per server over loopback, {} s warm-up + \
             {} s per query; the client runs on {} tokio worker thread, leaving the other \
             cores to the server",
            self.connections, self.warm_up_s, self.seconds, self.client_threads
        );
        println!(
            "our response cache: {}",
            if self.cache_mib == 0 {
                "off (every answer read from SQLite)".to_string()
            } else {
                format!(
                    "{} MiB (answers kept until the recordings change)",
                    self.cache_mib
                )
            }
        );
        println!(
            "{:<18} {:>9} {:>7} {:>7} {:>5} | {:>13} {:>7} {:>7} {:>5} | {:>6}",
            "query",
            "ours rps",
            "p50 ms",
            "p99 ms",
            "fail",
            "datasette rps",
            "p50 ms",
            "p99 ms",
            "fail",
            "ratio"
        );
        for c in &self.results {
            match &c.result {
                Ok((a, b)) => println!(
                    "{:<18} {:>9.1} {:>7} {:>7} {:>5} | {:>13.1} {:>7} {:>7} {:>5} | {:>6}",
                    c.name,
                    a.rps,
                    fixed(a.p50_ms, 2, ""),
                    fixed(a.p99_ms, 2, ""),
                    a.failed,
                    b.rps,
                    fixed(b.p50_ms, 2, ""),
                    fixed(b.p99_ms, 2, ""),
                    b.failed,
                    fixed(a.rps / b.rps, 1, "x")
                ),
                Err(why) => println!("{:<18} skipped: {why}", c.name),
            }
        }
        println!("(ratio: ours rps / datasette rps)");
        if let Some(e) = &self.export {
            println!();
            println!("export of {} source points:", e.points);
            println!(
                "  urbanflow export --format ngsim  {:>8.2} s  {:>11.0} points/s  {:>8.1} MiB  peak RSS {:.1} MiB",
                e.ours_s,
                e.ours_points_per_s,
                mib(e.ours_bytes),
                e.peak_rss_mib
            );
            println!(
                "  sqlite3 -csv (frame order)       {:>8.2} s  {:>11.0} points/s  {:>8.1} MiB  peak RSS {:.1} MiB",
                e.sqlite3_s,
                e.sqlite3_points_per_s,
                mib(e.sqlite3_bytes),
                e.sqlite3_peak_rss_mib
            );
            println!(
                "  speed ratio ours / sqlite3: {:.2} (points/s; > 1 means ours is faster)",
                e.speed_ratio
            );
        }
    }
}

/// One endpoint of the `--predict` bench at one number of connections.
pub struct PredictRow {
    pub endpoint: &'static str,
    pub connections: u32,
    pub measured: Measured,
}

/// The `--predict` bench's rows: a Markdown table, or with `json` one JSON list.
pub fn print_predict(rows: &[PredictRow], json: bool) -> anyhow::Result<()> {
    if json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                let (name, n, m) = (r.endpoint, r.connections, &r.measured);
                serde_json::json!({"endpoint": name, "connections": n, "rps": round(m.rps, 1),
                    "p50_ms": round(m.p50_ms, 3), "p99_ms": round(m.p99_ms, 3), "failed": m.failed})
            })
            .collect();
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("| endpoint | connections | requests/s | p50 ms | p99 ms | failed |");
        println!("|---|---|---|---|---|---|");
        for r in rows {
            let (name, n, m) = (r.endpoint, r.connections, &r.measured);
            println!(
                "| {name} | {n} | {:.1} | {:.2} | {:.2} | {} |",
                m.rps, m.p50_ms, m.p99_ms, m.failed
            );
        }
    }
    Ok(())
}
