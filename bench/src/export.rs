//! The export comparison: the wall time and peak resident set of `urbanflow export
//! --format ngsim` over the whole database, against `sqlite3 -csv` dumping every point in
//! frame order, both into the scratch folder.

use crate::Cli;
use crate::rss::wait_with_peak_rss;
use anyhow::{Context, Result, ensure};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// What the export and sqlite3 took.
pub struct Export {
    pub points: u64,
    pub ours_s: f64,
    pub sqlite3_s: f64,
    pub ours_points_per_s: f64,
    pub sqlite3_points_per_s: f64,
    /// Points/s of ours over those of sqlite3 (> 1: ours is faster).
    pub speed_ratio: f64,
    pub ours_bytes: u64,
    pub sqlite3_bytes: u64,
    pub peak_rss_mib: f64,
    pub sqlite3_peak_rss_mib: f64,
}

/// Total size of the files under `dir`.
fn dir_bytes(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_dir() => dir_bytes(&e.path()),
            Ok(_) => e.metadata().map(|m| m.len()).unwrap_or(0),
            Err(_) => 0,
        })
        .sum()
}

/// Runs `cmd` to its end: wall seconds and peak RSS (KiB); an error when it fails.
fn timed(mut cmd: Command, what: &str) -> Result<(f64, u64)> {
    let started = Instant::now();
    let child = cmd.spawn().with_context(|| format!("starting {what}"))?;
    let (status, rss) = wait_with_peak_rss(child)?;
    let secs = started.elapsed().as_secs_f64();
    ensure!(status.success(), "{what} failed ({status})");
    Ok((secs, rss))
}

pub fn measure_export(cli: &Cli, tmp: &Path, points: u64) -> Result<Export> {
    let out = tmp.join("ngsim");
    log!("export: urbanflow export --format ngsim");
    let mut cmd = Command::new(&cli.urbanflow);
    cmd.args(["export", "--format", "ngsim", "--db"])
        .arg(&cli.db)
        .arg("--data-dir")
        .arg(&cli.data_dir)
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    let (ours_s, ours_rss) = timed(cmd, "urbanflow export")?;

    log!("export: sqlite3 -csv");
    let csv = tmp.join("sqlite3.csv");
    let mut cmd = Command::new("sqlite3");
    cmd.arg("-csv")
        .arg(&cli.db)
        .arg("SELECT * FROM track_points ORDER BY recording_id, frame, track_id")
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&csv)?);
    let (sqlite3_s, sqlite3_rss) = timed(cmd, "sqlite3 (is it installed?)")?;

    let pps = |s: f64| points as f64 / s;
    Ok(Export {
        points,
        ours_s,
        sqlite3_s,
        ours_points_per_s: pps(ours_s),
        sqlite3_points_per_s: pps(sqlite3_s),
        speed_ratio: sqlite3_s / ours_s,
        ours_bytes: dir_bytes(&out),
        sqlite3_bytes: std::fs::metadata(&csv).map(|m| m.len()).unwrap_or(0),
        peak_rss_mib: ours_rss as f64 / 1024.0,
        sqlite3_peak_rss_mib: sqlite3_rss as f64 / 1024.0,
    })
}
