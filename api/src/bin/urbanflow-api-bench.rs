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
//!   [`wait_with_peak_rss`]), against `sqlite3 -csv` dumping every point in frame order
//!   (timed and measured the same way); points/s
//!   counts the source points (`track_points` rows) for both, though NGSIM's file holds
//!   them resampled to 10 Hz.
//!
//! Both servers are child processes, killed when the bench ends, on errors too. The
//! table goes to stdout (with `--json` one JSON object instead), progress to stderr.

use anyhow::{Context, Result, anyhow, bail, ensure};
use clap::Parser;
use std::io::{BufRead, BufReader as StdBufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;
use urbanflow::store::Store;
use urbanflow::types::{GlobalTrackId, RecordingId, TrackId};

/// How long a request still in flight at the end of a phase may take to finish.
const DRAIN: Duration = Duration::from_secs(120);
/// How long each load phase runs before measuring.
const WARM_UP: Duration = Duration::from_secs(1);
/// Recordings sampled for the per-recording queries.
const MAX_RECORDINGS: usize = 8;
/// Tracks, and frames, sampled per recording.
const PER_RECORDING: usize = 16;
/// Pages of pairs sampled.
const MAX_PAIR_PAGES: usize = 16;
/// Page size of the paged queries (tracks, pairs).
const PAGE: usize = 100;
/// How long a server may take to start answering.
const START_TIMEOUT: Duration = Duration::from_secs(120);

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

macro_rules! log {
    ($($arg:tt)*) => { eprintln!("[bench] {}", format_args!($($arg)*)) };
}

fn run(cli: Cli) -> Result<()> {
    ensure!(cli.db.is_file(), "no database at {}", cli.db.display());
    if cli.predict {
        return predict_bench(&cli);
    }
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

    let (datasette_version, results) = {
        let ours = start_ours(&cli)?;
        let mut datasette = start_datasette(&cli, tmp.path())?;
        let out = rt.block_on(async {
            datasette.wait_ready().await?;
            log!(
                "urbanflow-api on {}, datasette on {}",
                ours.addr,
                datasette.addr
            );
            let version = datasette_version(datasette.addr).await?;
            let route = datasette_route(datasette.addr, &stem).await?;
            let queries = samples.queries(&route);
            let mut results = Vec::new();
            for q in &queries {
                sanity_check(q, ours.addr, datasette.addr).await?;
            }
            for q in &queries {
                results.push(compare(&cli, q, ours.addr, datasette.addr).await);
            }
            anyhow::Ok((version, results))
        });
        // Both servers are killed here (their guards drop), before the export runs.
        drop((ours, datasette));
        out?
    };

    let export = if cli.skip_export {
        None
    } else {
        Some(measure_export(&cli, tmp.path(), samples.n_points)?)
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

// ---------------------------------------------------------------------------------------
// Samples

/// One sampled recording: tracks spread over its ids, frames spread over those that have
/// vehicles.
#[derive(Debug)]
struct SampledRecording {
    id: i64,
    tracks: Vec<i64>,
    frames: Vec<i64>,
}

/// What the URLs are built from.
#[derive(Debug)]
struct Samples {
    n_recordings: u64,
    n_tracks: u64,
    n_points: u64,
    n_pairs: u64,
    recordings: Vec<SampledRecording>,
    /// The maneuver filtered on (TL when any track has it, else the most common one) and
    /// the recordings that have tracks with it.
    maneuver: Option<String>,
    maneuver_recordings: Vec<i64>,
    /// The pair kind filtered on (GS-TL when present, else the most common one) and the
    /// ids after which the sampled pages start (`None`: the first page).
    pair_kind: Option<String>,
    pair_pages: Vec<Option<i64>>,
}

/// Up to `n` items of `items`, evenly spread from the first.
fn spread<T: Clone>(items: &[T], n: usize) -> Vec<T> {
    if items.len() <= n {
        return items.to_vec();
    }
    (0..n).map(|i| items[i * items.len() / n].clone()).collect()
}

/// `preferred` when it is among `counts` (value, count), else the most common value.
fn pick(counts: &[(String, i64)], preferred: &str) -> Option<String> {
    if counts.iter().any(|(v, _)| v == preferred) {
        return Some(preferred.to_string());
    }
    counts
        .iter()
        .max_by_key(|(_, n)| *n)
        .map(|(v, _)| v.clone())
}

impl Samples {
    async fn load(db: &Path) -> Result<Samples> {
        let store = Store::open_read_only(db)
            .await
            .with_context(|| format!("opening {}", db.display()))?;
        let samples = Samples::query(&store).await;
        store.close().await;
        samples
    }

    async fn query(store: &Store) -> Result<Samples> {
        let pool = store.pool();
        let count = async |sql: &'static str| {
            let n: i64 = sqlx::query_scalar(sql).fetch_one(pool).await?;
            anyhow::Ok(n as u64)
        };
        let (n_recordings, n_tracks, n_points, n_pairs) = (
            count("SELECT count(*) FROM recordings").await?,
            count("SELECT count(*) FROM tracks").await?,
            count("SELECT count(*) FROM track_points").await?,
            count("SELECT count(*) FROM pairs").await?,
        );

        let ids: Vec<i64> = sqlx::query_scalar("SELECT id FROM recordings ORDER BY id")
            .fetch_all(pool)
            .await?;
        ensure!(!ids.is_empty(), "the database has no recordings");
        let mut recordings = Vec::new();
        for id in spread(&ids, MAX_RECORDINGS) {
            let tracks: Vec<i64> = sqlx::query_scalar(
                "SELECT track_id FROM tracks WHERE recording_id = ? ORDER BY track_id",
            )
            .bind(id)
            .fetch_all(pool)
            .await?;
            let frames: Vec<i64> = sqlx::query_scalar(
                "SELECT DISTINCT frame FROM track_points WHERE recording_id = ? ORDER BY frame",
            )
            .bind(id)
            .fetch_all(pool)
            .await?;
            recordings.push(SampledRecording {
                id,
                tracks: spread(&tracks, PER_RECORDING),
                frames: spread(&frames, PER_RECORDING),
            });
        }

        let maneuvers: Vec<(String, i64)> = sqlx::query_as(
            "SELECT maneuver, count(*) FROM tracks WHERE maneuver IS NOT NULL GROUP BY maneuver",
        )
        .fetch_all(pool)
        .await?;
        let maneuver = pick(&maneuvers, "TL");
        let maneuver_recordings = match &maneuver {
            Some(m) => {
                let ids: Vec<i64> = sqlx::query_scalar(
                    "SELECT DISTINCT recording_id FROM tracks WHERE maneuver = ? \
                     ORDER BY recording_id",
                )
                .bind(m)
                .fetch_all(pool)
                .await?;
                spread(&ids, MAX_RECORDINGS)
            }
            None => Vec::new(),
        };

        let kinds: Vec<(String, i64)> =
            sqlx::query_as("SELECT kind, count(*) FROM pairs GROUP BY kind")
                .fetch_all(pool)
                .await?;
        let pair_kind = pick(&kinds, "GS-TL");
        let pair_pages = match &pair_kind {
            Some(k) => {
                let ids: Vec<i64> =
                    sqlx::query_scalar("SELECT id FROM pairs WHERE kind = ? ORDER BY id")
                        .bind(k)
                        .fetch_all(pool)
                        .await?;
                // The first page, then the full pages after it: each starts after the
                // last id of the page before.
                let full = (ids.len() / PAGE).max(1);
                let starts: Vec<Option<i64>> = (0..full)
                    .map(|p| p.checked_sub(1).map(|q| ids[(q + 1) * PAGE - 1]))
                    .collect();
                spread(&starts, MAX_PAIR_PAGES)
            }
            None => Vec::new(),
        };

        Ok(Samples {
            n_recordings,
            n_tracks,
            n_points,
            n_pairs,
            recordings,
            maneuver,
            maneuver_recordings,
            pair_kind,
            pair_pages,
        })
    }

    /// The four queries; `db` is the database's route in Datasette's URLs.
    fn queries(&self, db: &str) -> Vec<Query> {
        let mut tracks = Query::new(
            "tracks_by_maneuver",
            "tracks",
            self.maneuver.is_none().then_some("no track has a maneuver"),
        );
        if let Some(m) = &self.maneuver {
            for r in &self.maneuver_recordings {
                tracks.push(
                    format!("/api/v1/recordings/{r}/tracks?maneuver={m}&limit={PAGE}"),
                    format!(
                        "/{db}/tracks.json?recording_id={r}&maneuver={m}&_size={PAGE}&_shape=objects&_nocount=1&_nosuggest=1"
                    ),
                );
            }
        }
        let mut points = Query::new("track_points", "points", None);
        let mut frames = Query::new("frame", "vehicles", None);
        for rec in &self.recordings {
            let r = rec.id;
            for &t in &rec.tracks {
                let gid = GlobalTrackId::new(RecordingId(r), TrackId(t));
                points.push(
                    format!("/api/v1/tracks/{gid}?points=true"),
                    format!(
                        "/{db}/track_points.json?recording_id={r}&track_id={t}&_size=max&_shape=objects&_nocount=1&_nosuggest=1"
                    ),
                );
            }
            for &f in &rec.frames {
                frames.push(
                    format!("/api/v1/recordings/{r}/frames/{f}"),
                    format!(
                        "/{db}/track_points.json?recording_id={r}&frame={f}&_size=max&_shape=objects&_nocount=1&_nosuggest=1"
                    ),
                );
            }
        }
        let mut pairs = Query::new(
            "pairs_by_kind",
            "pairs",
            self.pair_kind
                .is_none()
                .then_some("the database has no pairs"),
        );
        if let Some(k) = &self.pair_kind {
            for start in &self.pair_pages {
                let (ours, theirs) = match start {
                    Some(id) => (format!("&after={id}"), format!("&_next={id}")),
                    None => (String::new(), String::new()),
                };
                pairs.push(
                    format!("/api/v1/pairs?kind={k}&limit={PAGE}{ours}"),
                    format!("/{db}/pairs.json?kind={k}&_size={PAGE}&_shape=objects&_nocount=1&_nosuggest=1{theirs}"),
                );
            }
        }
        for q in [&mut points, &mut frames] {
            if q.ours.is_empty() {
                q.skipped = Some("no sampled recording has points");
            }
        }
        vec![tracks, points, pairs, frames]
    }
}

/// One kind of request: the same rows asked of both servers, URL by URL.
struct Query {
    name: &'static str,
    /// The key of the array of rows in our answers (Datasette's is `rows`).
    ours_rows: &'static str,
    ours: Vec<String>,
    datasette: Vec<String>,
    /// Why the query is not run, when it is not.
    skipped: Option<&'static str>,
}

impl Query {
    /// A query without URLs yet; `skipped` is why it cannot run, if it cannot.
    fn new(name: &'static str, ours_rows: &'static str, skipped: Option<&'static str>) -> Query {
        Query {
            name,
            ours_rows,
            ours: Vec::new(),
            datasette: Vec::new(),
            skipped,
        }
    }

    fn push(&mut self, ours: String, datasette: String) {
        self.ours.push(ours);
        self.datasette.push(datasette);
    }
}

// ---------------------------------------------------------------------------------------
// Servers

/// A server child process, killed and reaped when dropped (on errors as on success).
struct ServerProcess {
    name: &'static str,
    addr: SocketAddr,
    child: Child,
    /// Where its output goes, when not to us.
    log: Option<PathBuf>,
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl ServerProcess {
    /// Polls `GET /-/versions.json` until it answers 200.
    async fn wait_ready(&mut self) -> Result<()> {
        let started = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait()? {
                bail!(
                    "{} exited ({status}) before answering{}",
                    self.name,
                    self.log_tail()
                );
            }
            if let Ok(mut c) = Conn::connect(self.addr).await {
                let mut body = Vec::new();
                if let Ok(r) = c
                    .get(&request(self.addr, "/-/versions.json"), &mut body)
                    .await
                    && r.status == 200
                {
                    return Ok(());
                }
            }
            if started.elapsed() > START_TIMEOUT {
                bail!(
                    "{} did not answer within {} s{}",
                    self.name,
                    START_TIMEOUT.as_secs(),
                    self.log_tail()
                );
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }

    fn log_tail(&self) -> String {
        let Some(path) = &self.log else {
            return String::new();
        };
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n  ");
        format!("; its output ({}):\n  {tail}", path.display())
    }
}

/// Starts `urbanflow-api` on a free port and reads its address off its first line.
fn start_ours(cli: &Cli) -> Result<ServerProcess> {
    let mut child = Command::new(&cli.server)
        .arg("--db")
        .arg(&cli.db)
        .arg("--data-dir")
        .arg(&cli.data_dir)
        .args(["--listen", "127.0.0.1:0"])
        .args(["--cache-mib", &cli.cache_mib.to_string()])
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", cli.server.display()))?;
    let stdout = child.stdout.take().context("the server's stdout")?;
    let mut guard = ServerProcess {
        name: "urbanflow-api",
        addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        child,
        log: None,
    };
    // A thread reads the server's stdout: it hands over the address line, then drains
    // the rest so that the server never blocks on a full pipe.
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut tx = Some(tx);
        for line in StdBufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if let Some(addr) = line
                .strip_prefix("UrbanFlow API on http://")
                .and_then(|rest| rest.split('/').next())
                && let Some(tx) = tx.take()
            {
                let _ = tx.send(addr.to_string());
            } else if tx.is_some() {
                eprintln!("[urbanflow-api] {line}");
            }
        }
    });
    let addr = rx.recv_timeout(START_TIMEOUT).map_err(|_| {
        let status = guard.child.try_wait().ok().flatten();
        match status {
            Some(s) => anyhow!(
                "{} exited ({s}) without printing its address",
                cli.server.display()
            ),
            None => anyhow!("{} printed no address", cli.server.display()),
        }
    })?;
    guard.addr = addr
        .parse()
        .with_context(|| format!("the server's address {addr:?}"))?;
    Ok(guard)
}

/// Starts Datasette on a free port, its output into a log under `tmp`.
fn start_datasette(cli: &Cli, tmp: &Path) -> Result<ServerProcess> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let log = tmp.join("datasette.log");
    let out = std::fs::File::create(&log)?;
    let child = Command::new(&cli.datasette)
        .arg("serve")
        .arg("-i")
        .arg(&cli.db)
        .args(["--host", "127.0.0.1", "--port", &port.to_string()])
        .args(["--setting", "max_returned_rows", "100000"])
        .args(["--setting", "sql_time_limit_ms", "20000"])
        // Datasette at its fastest: no facet suggestions (the URLs also skip the row
        // count and suggestions, which cost it 20-40x on these tables).
        .args(["--setting", "suggest_facets", "off"])
        .stdin(Stdio::null())
        .stdout(out.try_clone()?)
        .stderr(out)
        .spawn()
        .with_context(|| format!("starting {}", cli.datasette.display()))?;
    Ok(ServerProcess {
        name: "datasette",
        addr: SocketAddr::from(([127, 0, 0, 1], port)),
        child,
        log: Some(log),
    })
}

/// Fetches `path` once on a fresh connection and parses its JSON.
async fn get_json(addr: SocketAddr, path: &str) -> Result<serde_json::Value> {
    let mut c = Conn::connect(addr).await?;
    let mut body = Vec::new();
    let r = c
        .get(&request(addr, path), &mut body)
        .await
        .map_err(|e| anyhow!("GET {path}: {e}"))?;
    ensure!(
        r.status == 200,
        "GET {path}: status {} ({})",
        r.status,
        String::from_utf8_lossy(&body[..body.len().min(300)])
    );
    serde_json::from_slice(&body).with_context(|| format!("GET {path}: not JSON"))
}

async fn datasette_version(addr: SocketAddr) -> Result<String> {
    let v = get_json(addr, "/-/versions.json").await?;
    Ok(v["datasette"]["version"]
        .as_str()
        .unwrap_or("unknown")
        .to_string())
}

/// The database's route in Datasette's URLs: the route it reports for the database
/// named `stem`, tilde-encoded as Datasette's own links are.
async fn datasette_route(addr: SocketAddr, stem: &str) -> Result<String> {
    let v = get_json(addr, "/-/databases.json").await?;
    let dbs = v.as_array().context("/-/databases.json is not a list")?;
    let db = dbs
        .iter()
        .find(|d| d["name"].as_str() == Some(stem))
        .with_context(|| format!("datasette serves no database named {stem:?}: {v}"))?;
    Ok(tilde_encode(db["route"].as_str().unwrap_or(stem)))
}

/// Datasette's tilde encoding: bytes other than `A-Za-z0-9_-` as `~XX`, spaces as `+`.
fn tilde_encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'_' | b'-' => char::from(b).to_string(),
            b' ' => "+".to_string(),
            _ => format!("~{b:02X}"),
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// HTTP client

/// `GET path` with the headers HTTP/1.1 asks for.
fn request(addr: SocketAddr, path: &str) -> Vec<u8> {
    format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").into_bytes()
}

/// `POST path` with a JSON body.
fn post_request(addr: SocketAddr, path: &str, body: &str) -> Vec<u8> {
    format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .into_bytes()
}

/// Why a request failed.
#[derive(Debug)]
enum Failure {
    Connect(std::io::Error),
    /// The server closed the connection before any byte of the answer.
    Closed,
    /// The connection broke while reading the answer, or it made no sense.
    Broken(String),
    /// The body ended before its length.
    ShortBody,
    Status(u16),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Connect(e) => write!(f, "connecting: {e}"),
            Failure::Closed => write!(f, "connection closed before the answer"),
            Failure::Broken(e) => write!(f, "broken answer: {e}"),
            Failure::ShortBody => write!(f, "short body"),
            Failure::Status(s) => write!(f, "status {s}"),
        }
    }
}

fn broken(e: std::io::Error) -> Failure {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        Failure::ShortBody
    } else {
        Failure::Broken(e.to_string())
    }
}

/// The head of an answer.
struct Head {
    status: u16,
    /// The server will close the connection after this answer.
    close: bool,
}

/// One keep-alive connection.
struct Conn {
    io: BufReader<TcpStream>,
    line: String,
}

/// Longest status or header line accepted.
const MAX_LINE: usize = 16 * 1024;

impl Conn {
    async fn connect(addr: SocketAddr) -> std::io::Result<Conn> {
        let stream = TcpStream::connect(addr).await?;
        stream.set_nodelay(true)?;
        Ok(Conn {
            io: BufReader::with_capacity(64 * 1024, stream),
            line: String::new(),
        })
    }

    /// One line without its CRLF into `self.line`; `Ok(false)` at the end of the stream.
    async fn read_line(&mut self) -> Result<bool, Failure> {
        self.line.clear();
        let n = (&mut self.io)
            .take(MAX_LINE as u64)
            .read_line(&mut self.line)
            .await
            .map_err(broken)?;
        if n == 0 {
            return Ok(false);
        }
        if !self.line.ends_with('\n') {
            return Err(Failure::Broken(format!(
                "a line over {MAX_LINE} bytes or cut short"
            )));
        }
        let trimmed = self.line.trim_end_matches(['\r', '\n']).len();
        self.line.truncate(trimmed);
        Ok(true)
    }

    /// Sends `req` and reads the whole answer, its body into `body`.
    async fn get(&mut self, req: &[u8], body: &mut Vec<u8>) -> Result<Head, Failure> {
        self.io
            .get_mut()
            .write_all(req)
            .await
            .map_err(|_| Failure::Closed)?;
        if !self.read_line().await? {
            return Err(Failure::Closed);
        }
        let mut parts = self.line.splitn(3, ' ');
        let version = parts.next().unwrap_or("");
        let status: u16 = parts
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| Failure::Broken(format!("status line {:?}", self.line)))?;
        let mut close = version == "HTTP/1.0";
        let mut length: Option<usize> = None;
        let mut chunked = false;
        loop {
            if !self.read_line().await? {
                return Err(Failure::Broken("end of stream in the headers".into()));
            }
            if self.line.is_empty() {
                break;
            }
            let Some((name, value)) = self.line.split_once(':') else {
                return Err(Failure::Broken(format!("header {:?}", self.line)));
            };
            let value = value.trim();
            if name.eq_ignore_ascii_case("content-length") {
                length = Some(
                    value
                        .parse()
                        .map_err(|_| Failure::Broken(format!("Content-Length {value:?}")))?,
                );
            } else if name.eq_ignore_ascii_case("transfer-encoding") {
                chunked = value.to_ascii_lowercase().contains("chunked");
            } else if name.eq_ignore_ascii_case("connection") {
                close = value.eq_ignore_ascii_case("close");
            }
        }
        body.clear();
        if chunked {
            self.read_chunked(body).await?;
        } else if let Some(n) = length {
            body.resize(n, 0);
            self.io.read_exact(body).await.map_err(broken)?;
        } else if !(status == 204 || status == 304 || (100..200).contains(&status)) {
            // Neither length nor chunks: the body runs to the end of the stream.
            self.io.read_to_end(body).await.map_err(broken)?;
            close = true;
        }
        Ok(Head { status, close })
    }

    async fn read_chunked(&mut self, body: &mut Vec<u8>) -> Result<(), Failure> {
        loop {
            if !self.read_line().await? {
                return Err(Failure::ShortBody);
            }
            let size = self.line.split(';').next().unwrap_or("").trim();
            let size = usize::from_str_radix(size, 16)
                .map_err(|_| Failure::Broken(format!("chunk size {size:?}")))?;
            if size == 0 {
                // Trailers up to the empty line.
                loop {
                    if !self.read_line().await? {
                        return Err(Failure::ShortBody);
                    }
                    if self.line.is_empty() {
                        return Ok(());
                    }
                }
            }
            let at = body.len();
            body.resize(at + size, 0);
            self.io.read_exact(&mut body[at..]).await.map_err(broken)?;
            let mut crlf = [0u8; 2];
            self.io.read_exact(&mut crlf).await.map_err(broken)?;
            if &crlf != b"\r\n" {
                return Err(Failure::Broken("no CRLF after a chunk".into()));
            }
        }
    }
}

/// Sends `req` on `conn` (opened when there is none), opening a new connection and
/// sending again once when a kept-alive one turns out closed. Leaves `conn` empty when
/// the connection cannot be used again.
async fn send(
    conn: &mut Option<Conn>,
    addr: SocketAddr,
    req: &[u8],
    body: &mut Vec<u8>,
) -> Result<(), Failure> {
    loop {
        let reused = conn.is_some();
        let c = match conn {
            Some(c) => c,
            None => conn.insert(Conn::connect(addr).await.map_err(Failure::Connect)?),
        };
        match c.get(req, body).await {
            Ok(head) => {
                if head.close {
                    *conn = None;
                }
                return if head.status == 200 {
                    Ok(())
                } else {
                    Err(Failure::Status(head.status))
                };
            }
            Err(Failure::Closed) if reused => *conn = None,
            Err(e) => {
                *conn = None;
                return Err(e);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Sanity check and load

/// The rows of an answer: ours under `key` (a list of objects, or columns with their
/// count in `n_points`, as a track's points come), Datasette's under `rows`.
fn row_count(body: &[u8], key: &str) -> Result<usize> {
    let v: serde_json::Value = serde_json::from_slice(body).context("not JSON")?;
    let value = v
        .get(key)
        .with_context(|| format!("no {key:?} in the answer"))?;
    if let Some(n) = value.get("n_points").and_then(|n| n.as_u64()) {
        let frames = value.get("frame").and_then(|f| f.as_array());
        ensure!(
            frames.map(Vec::len) == Some(n as usize),
            "{key:?} has n_points {n} but not as many frames"
        );
        return Ok(n as usize);
    }
    let rows = value
        .as_array()
        .with_context(|| format!("{key:?} in the answer is not a list"))?;
    ensure!(
        rows.iter().all(|r| r.is_object()),
        "{key:?} is not a list of objects"
    );
    Ok(rows.len())
}

/// `GET path`: the number of rows under `key` in its JSON answer.
async fn fetch_rows(
    conn: &mut Option<Conn>,
    addr: SocketAddr,
    path: &str,
    key: &str,
    body: &mut Vec<u8>,
) -> Result<usize> {
    if let Err(e) = send(conn, addr, &request(addr, path), body).await {
        let answer = match e {
            Failure::Status(_) => format!(
                ": {}",
                String::from_utf8_lossy(&body[..body.len().min(300)])
            ),
            _ => String::new(),
        };
        bail!("GET {path}: {e}{answer}");
    }
    row_count(body, key).with_context(|| format!("GET {path}"))
}

/// Fetches every URL of `q` once from both servers: each must answer 200 with a list of
/// rows, and both the same number of rows.
async fn sanity_check(q: &Query, ours: SocketAddr, datasette: SocketAddr) -> Result<()> {
    if q.skipped.is_some() {
        return Ok(());
    }
    let (mut ours_conn, mut datasette_conn) = (None, None);
    let mut body = Vec::new();
    let (mut rows, mut mismatches) = (Vec::new(), Vec::new());
    for (o, d) in q.ours.iter().zip(&q.datasette) {
        let a = fetch_rows(&mut ours_conn, ours, o, q.ours_rows, &mut body).await?;
        let b = fetch_rows(&mut datasette_conn, datasette, d, "rows", &mut body).await?;
        if a != b {
            mismatches.push(format!("{o} has {a} rows, {d} has {b}"));
        }
        rows.push(a);
    }
    let (min, max) = (
        rows.iter().min().copied().unwrap_or(0),
        rows.iter().max().copied().unwrap_or(0),
    );
    log!(
        "{}: {} URL(s), {min} to {max} rows per answer, {}",
        q.name,
        rows.len(),
        if mismatches.is_empty() {
            "the same from both servers".to_string()
        } else {
            format!(
                "{} with different row counts, e.g. {}",
                mismatches.len(),
                mismatches[0]
            )
        }
    );
    Ok(())
}

/// What one connection saw.
#[derive(Default)]
struct Tally {
    /// Latencies of the successful requests, µs.
    latencies_us: Vec<u32>,
    failed: u64,
    first_failure: Option<String>,
    /// When the request still in flight at the end was sent, if one was.
    unfinished_since: Option<Instant>,
}

/// One connection's closed loop: requests round-robin over `urls` until `end`, recording
/// those that complete after `measure_from`.
async fn connection(
    addr: SocketAddr,
    urls: Arc<Vec<Vec<u8>>>,
    next: Arc<AtomicUsize>,
    measure_from: Instant,
    end: tokio::time::Instant,
) -> Tally {
    let mut tally = Tally::default();
    let mut conn = None;
    let mut body = Vec::new();
    while tokio::time::Instant::now() < end {
        let req = &urls[next.fetch_add(1, Ordering::Relaxed) % urls.len()];
        let started = Instant::now();
        // A request still in flight at the end is neither a success nor a failure; it is
        // let finish (up to DRAIN) so that the server is idle when the next phase starts,
        // rather than still working off this one's backlog.
        let request = send(&mut conn, addr, req, &mut body);
        tokio::pin!(request);
        let Ok(outcome) = tokio::time::timeout_at(end, &mut request).await else {
            tally.unfinished_since = Some(started);
            let _ = tokio::time::timeout(DRAIN, request).await;
            break;
        };
        let done = Instant::now();
        let connect_failed = matches!(outcome, Err(Failure::Connect(_)));
        if done >= measure_from {
            match outcome {
                Ok(()) => {
                    let us = done.duration_since(started).as_micros();
                    tally.latencies_us.push(us.min(u128::from(u32::MAX)) as u32);
                }
                Err(e) => {
                    tally.failed += 1;
                    tally.first_failure.get_or_insert_with(|| e.to_string());
                }
            }
        }
        if connect_failed {
            // Do not spin on a refused connection.
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
    tally
}

/// One query against one server.
struct Measured {
    rps: f64,
    p50_ms: f64,
    p99_ms: f64,
    failed: u64,
    /// Requests still in flight when the measurement ended.
    unfinished: u64,
}

/// Nearest-rank percentile `p` (0..=100) of sorted `v`, ms.
fn percentile_ms(sorted: &[u32], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    f64::from(sorted[rank - 1]) / 1000.0
}

/// Loads `addr` with GETs of `paths` over `connections` connections: the warm-up, then
/// `seconds`.
async fn load(
    label: &str,
    addr: SocketAddr,
    paths: &[String],
    connections: u32,
    seconds: u64,
) -> Measured {
    let requests = paths.iter().map(|p| request(addr, p)).collect();
    load_requests(label, addr, requests, connections, seconds).await
}

/// Loads `addr` with raw `requests`, round-robin, over `connections` connections.
async fn load_requests(
    label: &str,
    addr: SocketAddr,
    requests: Vec<Vec<u8>>,
    connections: u32,
    seconds: u64,
) -> Measured {
    let urls: Arc<Vec<Vec<u8>>> = Arc::new(requests);
    let next = Arc::new(AtomicUsize::new(0));
    let measure_from = Instant::now() + WARM_UP;
    let window = Duration::from_secs(seconds);
    let end = tokio::time::Instant::from_std(measure_from + window);
    let mut set = tokio::task::JoinSet::new();
    for _ in 0..connections {
        set.spawn(connection(
            addr,
            urls.clone(),
            next.clone(),
            measure_from,
            end,
        ));
    }
    let mut latencies = Vec::new();
    let (mut failed, mut first_failure) = (0, None);
    let (mut unfinished, mut oldest) = (0, None::<Instant>);
    while let Some(t) = set.join_next().await {
        let Ok(t) = t else { continue };
        latencies.extend(t.latencies_us);
        failed += t.failed;
        first_failure = first_failure.or(t.first_failure);
        if let Some(since) = t.unfinished_since {
            unfinished += 1;
            oldest = Some(oldest.map_or(since, |o| o.min(since)));
        }
    }
    if let Some(f) = first_failure {
        log!("{label}: {failed} failed request(s), the first: {f}");
    }
    // With slow answers, say how many the window cut off.
    if let Some(oldest) = oldest.filter(|o| end.into_std().duration_since(*o) > WARM_UP) {
        log!(
            "{label}: {} completed, {unfinished} still in flight at the end (not counted), the oldest \
             for {:.1} s",
            latencies.len(),
            end.into_std().duration_since(oldest).as_secs_f64()
        );
    }
    latencies.sort_unstable();
    Measured {
        rps: latencies.len() as f64 / window.as_secs_f64(),
        p50_ms: percentile_ms(&latencies, 50.0),
        p99_ms: percentile_ms(&latencies, 99.0),
        failed,
        unfinished,
    }
}

/// One query against both servers.
struct Compared {
    name: &'static str,
    /// Ours and Datasette's, or why the query was skipped.
    result: Result<(Measured, Measured), &'static str>,
}

async fn compare(cli: &Cli, q: &Query, ours: SocketAddr, datasette: SocketAddr) -> Compared {
    if let Some(why) = q.skipped {
        log!("{}: skipped ({why})", q.name);
        return Compared {
            name: q.name,
            result: Err(why),
        };
    }
    let n = cli.connections;
    let label = format!("{} on urbanflow-api", q.name);
    log!("{label}, {n} connection(s)");
    let a = load(&label, ours, &q.ours, n, cli.seconds).await;
    let label = format!("{} on datasette", q.name);
    log!("{label}, {n} connection(s)");
    let b = load(&label, datasette, &q.datasette, n, cli.seconds).await;
    Compared {
        name: q.name,
        result: Ok((a, b)),
    }
}

// ---------------------------------------------------------------------------------------
// Prediction endpoints

/// `--predict`: `POST /api/v1/predict` and `GET /api/v1/pairs/{id}/prediction` of our
/// server on the database's newest model, at one connection and at `--connections`.
fn predict_bench(cli: &Cli) -> Result<()> {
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
            .context("the database has no prediction model: run `urbanflow train --db` on it first")?;
        log!("urbanflow-api on {addr}, model {model}");
        // Stored pairs at a moment 2.5 s into the frames both vehicles share.
        let pairs = get_json(addr, "/api/v1/pairs?limit=400").await?;
        let mut fps_of = std::collections::HashMap::new();
        let mut gets = Vec::new();
        for p in pairs["pairs"].as_array().into_iter().flatten() {
            if gets.len() >= 64 {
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
                    let f = r["fps"].as_f64().unwrap_or(30.0);
                    fps_of.insert(rec, f);
                    f
                }
            };
            let (from, to) = (
                d["window"]["from_frame"].as_i64().unwrap_or(0),
                d["window"]["to_frame"].as_i64().unwrap_or(0),
            );
            let frame = from + (2.5 * fps).ceil() as i64;
            if frame < to {
                gets.push(format!("/api/v1/pairs/{id}/prediction?frame={frame}"));
            }
        }
        ensure!(!gets.is_empty(), "no stored pair shares 2.5 s of frames");
        // A client's states: two vehicles approaching the centre, 2 s at 10 Hz.
        let state = |x: f64, y: f64, vx: f64, vy: f64| {
            serde_json::json!({"x_m": x, "y_m": y, "vx_mps": vx, "vy_mps": vy, "heading_rad": vy.atan2(vx)})
        };
        let rec = *fps_of.keys().next().unwrap_or(&1);
        let body = serde_json::json!({
            "recording_id": rec,
            "target": (0..21).map(|k| state(-50.0 + k as f64, -1.75, 10.0, 0.0)).collect::<Vec<_>>(),
            "other": (0..21).map(|k| state(1.75, -60.0 + k as f64, 0.0, 10.0)).collect::<Vec<_>>(),
        })
        .to_string();
        let posts = vec![post_request(addr, "/api/v1/predict", &body)];
        let gets: Vec<Vec<u8>> = gets.iter().map(|p| request(addr, p)).collect();
        let mut rows = Vec::new();
        for (name, reqs) in [("POST /api/v1/predict", posts), ("GET /api/v1/pairs/{id}/prediction", gets)] {
            for n in [1, cli.connections] {
                log!("{name}, {n} connection(s)");
                let m = load_requests(name, addr, reqs.clone(), n, cli.seconds).await;
                rows.push((name, n, m));
            }
        }
        anyhow::Ok(rows)
    })?;
    drop(ours);
    if cli.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|(name, n, m)| {
                serde_json::json!({"endpoint": name, "connections": n, "rps": round(m.rps, 1),
                    "p50_ms": round(m.p50_ms, 3), "p99_ms": round(m.p99_ms, 3), "failed": m.failed})
            })
            .collect();
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!("| endpoint | connections | requests/s | p50 ms | p99 ms | failed |");
        println!("|---|---|---|---|---|---|");
        for (name, n, m) in &rows {
            println!(
                "| {name} | {n} | {:.1} | {:.2} | {:.2} | {} |",
                m.rps, m.p50_ms, m.p99_ms, m.failed
            );
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Export

struct Export {
    points: u64,
    ours_s: f64,
    sqlite3_s: f64,
    ours_points_per_s: f64,
    sqlite3_points_per_s: f64,
    /// Points/s of ours over those of sqlite3 (> 1: ours is faster).
    speed_ratio: f64,
    ours_bytes: u64,
    sqlite3_bytes: u64,
    peak_rss_mib: f64,
    sqlite3_peak_rss_mib: f64,
}

/// `VmHWM` (peak resident set) of `/proc/{pid}/status`, KiB.
fn vm_hwm_kib(pid: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?;
    line.trim().strip_suffix("kB")?.trim().parse().ok()
}

/// How often a running export's `VmHWM` is read.
const RSS_POLL: Duration = Duration::from_millis(2);

/// Waits for `child` (which must not have been waited for): its exit status and peak
/// resident set, KiB.
///
/// `wait4`'s `ru_maxrss` alone does not do: Linux counts in it the peak of the memory
/// image the child replaced when it exec'd, which is the bench's own (std spawns with
/// vfork or fork). So it is trusted only when larger than the bench's own peak; else the
/// peak is the largest `VmHWM` read from `/proc` while the child ran.
fn wait_with_peak_rss(child: Child) -> Result<(ExitStatus, u64)> {
    use std::os::unix::process::ExitStatusExt;
    let pid = libc::pid_t::try_from(child.id()).context("a process id out of range")?;
    let proc_pid = pid.to_string();
    let own = vm_hwm_kib("self").unwrap_or(0);
    let mut polled = 0;
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain old data, all zeroes is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // Until it is reaped below, the pid cannot name another process.
        if let Some(kib) = vm_hwm_kib(&proc_pid) {
            polled = polled.max(kib);
        }
        // SAFETY: `pid` is our child, not yet reaped (std only reaps in `wait`, which is
        // never called on `child`); both pointers are valid for writes.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        if r == 0 {
            std::thread::sleep(RSS_POLL);
            continue;
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e).context("wait4");
        }
    }
    drop(child);
    let rusage = u64::try_from(usage.ru_maxrss).unwrap_or(0);
    let peak = if rusage > own || polled == 0 {
        rusage.max(polled)
    } else {
        polled
    };
    Ok((ExitStatus::from_raw(status), peak))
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

fn measure_export(cli: &Cli, tmp: &Path, points: u64) -> Result<Export> {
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

// ---------------------------------------------------------------------------------------
// Report

struct Report<'a> {
    db: String,
    /// Our server's response cache, MiB (0 = off).
    cache_mib: usize,
    db_bytes: u64,
    datasette_version: String,
    connections: u32,
    seconds: u64,
    warm_up_s: u64,
    client_threads: u32,
    samples: &'a Samples,
    results: Vec<Compared>,
    export: Option<Export>,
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
    fn to_json(&self) -> serde_json::Value {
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

    fn print(&self) {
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
