//! `urbanflow-api-bench`: measures `urbanflow-api` against Datasette serving the same
//! SQLite file, and `urbanflow export --format ngsim` against `sqlite3 -csv`.
//!
//! What is measured:
//!
//! - **Queries.** Four kinds of request, each sent to both servers:
//!   `tracks_by_maneuver` (a page of 100 tracks of one recording with one maneuver),
//!   `track_points` (every point of one track), `pairs_by_kind` (a page of 100 pairs of
//!   one kind) and `frame` (every vehicle in one frame). Each kind has a list of URLs
//!   built from samples of the database (several recordings, tracks spread over each,
//!   frames that have vehicles, successive pages of pairs), sent round-robin so that no
//!   single URL is hammered. Before the load, every URL is fetched once from both servers
//!   and the row counts compared, so both do the same work.
//! - **Load.** `--connections` keep-alive HTTP/1.1 connections over loopback, each
//!   sending its next request as soon as the previous answer is read (a closed loop, like
//!   `wrk`). The client is our own minimal one on tokio `TcpStream`s (status line,
//!   headers, a body by `Content-Length` or chunked), driven by a runtime with ONE worker
//!   thread so that it leaves the other cores to the server. After a 1 s warm-up, every
//!   request that completes within `--seconds` is recorded: its latency from the first
//!   byte written to the last byte of the body read. A status other than 200, a broken
//!   connection or a short body counts as a failure; requests/s and the latency
//!   percentiles (nearest rank) count successful requests only. Requests still in flight
//!   at the end count neither way (`unfinished` in the JSON: with answers slower than the
//!   window, requests/s is 0); they are let finish before the next phase starts, so no
//!   phase pays for the previous one's backlog. A keep-alive connection the server closed before
//!   answering is reopened and the request sent again.
//! - **Export** (unless `--skip-export`). The wall time of `urbanflow export --format
//!   ngsim` over the whole database and its peak resident set (`VmHWM` polled from
//!   `/proc`, or `wait4`'s `ru_maxrss` where that is the larger and can be trusted: see
//!   [`rss::wait_with_peak_rss`]), against `sqlite3 -csv` dumping every point in frame order
//!   (timed and measured the same way); points/s
//!   counts the source points (`track_points` rows) for both, though NGSIM's file holds
//!   them resampled to 10 Hz.
//!
//! Both servers are child processes, killed when the bench ends, on errors too. The
//! table goes to stdout (with `--json` one JSON object instead), progress to stderr.
//!
//! The modules, in the order of a run: [`samples`] (the URLs, from samples of the
//! database), [`servers`] (both servers as child processes), [`client`] (the HTTP/1.1
//! client), [`compare`] (one query on both servers: the row counts, then the load),
//! [`load`] (the closed loop and its figures), [`export`] (the export against sqlite3),
//! [`rss`] (a child's peak resident set) and [`report`] (the table or JSON);
//! [`predict`] is the `--predict` bench.

use anyhow::{Context, Result, anyhow, ensure};
use clap::Parser;
use compare::{Compared, compare, sanity_check};
use report::Report;
use samples::Samples;
use servers::{datasette_route, datasette_version, start_datasette, start_ours};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Progress on stderr, marked as the bench's.
macro_rules! log {
    ($($arg:tt)*) => { eprintln!("[bench] {}", format_args!($($arg)*)) };
}

mod client;
mod compare;
mod export;
mod load;
mod predict;
mod report;
mod rss;
mod samples;
mod servers;

/// How long each load phase runs before measuring.
const WARM_UP: Duration = Duration::from_secs(1);

#[derive(Parser)]
#[command(
    name = "urbanflow-api-bench",
    version,
    about = "Benchmarks urbanflow-api against Datasette, and the NGSIM export against sqlite3"
)]
struct Cli {
    /// The SQLite database both servers serve.
    #[arg(long)]
    db: PathBuf,
    /// The ingest's data dir (passed to the server and the export).
    #[arg(long, default_value = "data")]
    data_dir: PathBuf,
    /// The `urbanflow-api` binary.
    #[arg(long, default_value = "target/release/urbanflow-api")]
    server: PathBuf,
    /// The `urbanflow` binary (for the export).
    #[arg(long, default_value = "target/release/urbanflow")]
    urbanflow: PathBuf,
    /// The `datasette` executable.
    #[arg(long, default_value = ".cache/venv/bin/datasette")]
    datasette: PathBuf,
    /// Seconds of measurement per query and server (after a 1 s warm-up).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=3600))]
    seconds: u64,
    /// Concurrent keep-alive connections per server.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096))]
    connections: u32,
    /// Our server's response cache, MiB (0 = off: every answer from SQLite).
    #[arg(long, default_value_t = 256)]
    cache_mib: usize,
    /// Skip the export comparison.
    #[arg(long)]
    skip_export: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Measure the prediction endpoints of our server alone instead (the database needs
    /// a model from `urbanflow train`), at 1 and at --connections connections.
    #[arg(long)]
    predict: bool,
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    ensure!(cli.db.is_file(), "no database at {}", cli.db.display());
    if cli.predict {
        return predict::predict_bench(&cli);
    }
    check_binaries(&cli)?;
    let stem = cli
        .db
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| anyhow!("the database file name {} is not UTF-8", cli.db.display()))?
        .to_string();

    // The whole client side runs on this one thread.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let samples = rt.block_on(Samples::load(&cli.db))?;
    log!(
        "{}: {} recording(s), {} tracks, {} points, {} pairs; sampled recordings {:?}, \
         maneuver {:?}, pair kind {:?}",
        cli.db.display(),
        samples.n_recordings,
        samples.n_tracks,
        samples.n_points,
        samples.n_pairs,
        samples.recordings.iter().map(|r| r.id).collect::<Vec<_>>(),
        samples.maneuver,
        samples.pair_kind
    );

    let tmp = tempfile::Builder::new()
        .prefix("urbanflow-api-bench")
        .tempdir()
        .context("creating a temporary folder")?;

    let (datasette_version, results) = compare_servers(&cli, &rt, &samples, &stem, tmp.path())?;

    let export = if cli.skip_export {
        None
    } else {
        Some(export::measure_export(&cli, tmp.path(), samples.n_points)?)
    };

    let report = Report {
        db: cli.db.display().to_string(),
        db_bytes: std::fs::metadata(&cli.db).map(|m| m.len()).unwrap_or(0),
        datasette_version,
        connections: cli.connections,
        cache_mib: cli.cache_mib,
        seconds: cli.seconds,
        warm_up_s: WARM_UP.as_secs(),
        client_threads: 1,
        samples: &samples,
        results,
        export,
    };
    if cli.json {
        println!("{}", serde_json::to_string(&report.to_json())?);
    } else {
        report.print();
    }
    Ok(())
}

/// Checks that the programs the comparison runs are where the flags say.
fn check_binaries(cli: &Cli) -> Result<()> {
    for (what, path, hint) in [
        (
            "server",
            &cli.server,
            "cargo build --release -p urbanflow-api",
        ),
        (
            "datasette",
            &cli.datasette,
            "scripts/bench-api.sh installs it into .cache/venv",
        ),
    ] {
        ensure!(
            path.is_file(),
            "no {what} at {} ({hint}, or pass --{what})",
            path.display()
        );
    }
    if !cli.skip_export {
        ensure!(
            cli.urbanflow.is_file(),
            "no urbanflow binary at {} (cargo build --release -p urbanflow, pass --urbanflow, \
             or --skip-export)",
            cli.urbanflow.display()
        );
    }
    Ok(())
}

/// Starts both servers (Datasette's log under `tmp`), checks that they answer every URL
/// with as many rows, then loads them query by query: Datasette's version and the
/// results. `stem` names the database in Datasette. Both servers are killed before this
/// returns, on errors too.
fn compare_servers(
    cli: &Cli,
    rt: &tokio::runtime::Runtime,
    samples: &Samples,
    stem: &str,
    tmp: &Path,
) -> Result<(String, Vec<Compared>)> {
    let ours = start_ours(cli)?;
    let mut datasette = start_datasette(cli, tmp)?;
    let out = rt.block_on(async {
        datasette.wait_ready().await?;
        log!(
            "urbanflow-api on {}, datasette on {}",
            ours.addr,
            datasette.addr
        );
        let version = datasette_version(datasette.addr).await?;
        let route = datasette_route(datasette.addr, stem).await?;
        let queries = samples.queries(&route);
        let mut results = Vec::new();
        for q in &queries {
            sanity_check(q, ours.addr, datasette.addr).await?;
        }
        for q in &queries {
            results.push(compare(cli, q, ours.addr, datasette.addr).await);
        }
        anyhow::Ok((version, results))
    });
    // Both servers are killed here (their guards drop), before the export runs.
    drop((ours, datasette));
    out
}
