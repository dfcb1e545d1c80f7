//! `urbanflow-ingest batch DIR…`: what cron runs. Finds the videos under the folders,
//! recognises them by content (a renamed or copied file is not ingested twice), records
//! a job per video (queued → running → done | failed, with its error and per-stage
//! timings), claims each job so that two batches never process one video at once (a job
//! whose worker died is taken over: at once when that worker was a process of this
//! machine, else once its heartbeat is stale), and goes on past a bad file: it fails its
//! own job with a clear message.
//!
//! A video's site: `NAME.site.json` next to it, else `site.json` in its folder, else the
//! batch's `--site`, else inferred from the tracks with `--m-per-px`.

use crate::worker::{self, RunOptions, sha256_file};
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::time::Duration;
use urbanflow::store::Store;
use urbanflow::store::jobs::{Claim, ClaimRequest};

/// File name extensions taken for videos.
pub const VIDEO_EXTENSIONS: &[&str] = &[
    "mp4", "mov", "avi", "mkv", "m4v", "mpg", "mpeg", "ts", "webm",
];

/// A running job's heartbeat interval, and the age at which a heartbeat is stale.
pub const HEARTBEAT: Duration = Duration::from_secs(5);
pub const STALE_S: u32 = 30;

pub struct BatchOptions {
    pub dirs: Vec<PathBuf>,
    pub retry_failed: bool,
    /// Site, scale, database, data directory and detector (a per-video site file wins).
    pub run: RunOptions,
}

/// What became of one file.
#[derive(Debug, Clone, PartialEq)]
pub enum FileOutcome {
    Ingested { recording: i64, seconds: f64 },
    AlreadyIngested { recording: i64 },
    RunningElsewhere,
    SkippedFailed(String),
    Failed(String),
}

#[derive(Debug, Clone, Default)]
pub struct BatchReport {
    pub files: Vec<(PathBuf, FileOutcome)>,
}

impl BatchReport {
    pub fn failed(&self) -> usize {
        self.files
            .iter()
            .filter(|(_, o)| matches!(o, FileOutcome::Failed(_)))
            .count()
    }

    /// The one-line summary.
    pub fn summary(&self) -> String {
        let count = |f: fn(&FileOutcome) -> bool| self.files.iter().filter(|(_, o)| f(o)).count();
        format!(
            "batch: {} videos: {} ingested, {} already ingested, {} running elsewhere, {} failed before (not retried), {} failed",
            self.files.len(),
            count(|o| matches!(o, FileOutcome::Ingested { .. })),
            count(|o| matches!(o, FileOutcome::AlreadyIngested { .. })),
            count(|o| matches!(o, FileOutcome::RunningElsewhere)),
            count(|o| matches!(o, FileOutcome::SkippedFailed(_))),
            self.failed()
        )
    }
}

/// The video files under `dirs` (recursively, hidden entries skipped), sorted.
pub fn find_videos(dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack: Vec<PathBuf> = dirs.to_vec();
    while let Some(d) = stack.pop() {
        if d.is_file() {
            out.push(d);
            continue;
        }
        let entries = std::fs::read_dir(&d)
            .map_err(|e| anyhow::anyhow!("cannot read folder {}: {e}", d.display()))?;
        for e in entries.flatten() {
            let p = e.path();
            let hidden = p
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'));
            if hidden {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| {
                VIDEO_EXTENSIONS.contains(&x.to_string_lossy().to_lowercase().as_str())
            }) {
                out.push(p);
            }
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// Whether process `pid` runs on this machine (Linux: it has a /proc entry). Workers on
/// other machines sharing the database are not seen: their jobs wait for the stale
/// heartbeat.
fn process_alive(pid: i64) -> bool {
    pid as u32 == std::process::id() || Path::new(&format!("/proc/{pid}")).exists()
}

/// The site file for one video (see the module docs).
fn site_for(video: &Path, default: Option<&PathBuf>) -> Option<PathBuf> {
    let stem = video.file_stem()?.to_string_lossy().to_string();
    let dir = video.parent().unwrap_or(Path::new("."));
    [dir.join(format!("{stem}.site.json")), dir.join("site.json")]
        .into_iter()
        .find(|p| p.is_file())
        .or_else(|| default.cloned())
}

/// Runs the batch; `progress` hears of each file and of each stage.
pub async fn run(
    opts: &BatchOptions,
    on_file: &mut dyn FnMut(usize, usize, &Path),
) -> Result<BatchReport> {
    let videos = find_videos(&opts.dirs)?;
    let store = Store::open(&opts.run.db).await?;
    let pid = std::process::id() as i64;
    let mut report = BatchReport::default();
    // Queue everything first, so the job list shows what is waiting.
    let mut hashed: Vec<(PathBuf, Result<String, String>)> = Vec::new();
    for v in &videos {
        let h = sha256_file(v).map_err(|e| format!("{e:#}"));
        if let Ok(sha) = &h {
            store
                .queue_job(&v.display().to_string(), sha, urbanflow::VERSION)
                .await?;
        }
        hashed.push((v.clone(), h));
    }
    let n = hashed.len();
    for (k, (video, sha)) in hashed.into_iter().enumerate() {
        on_file(k, n, &video);
        let outcome = match sha {
            Err(e) => FileOutcome::Failed(e),
            Ok(sha) => one(&store, &video, &sha, opts, pid).await?,
        };
        match &outcome {
            FileOutcome::Failed(e) => {
                tracing::warn!(video = %video.display(), error = %e, "failed")
            }
            o => tracing::info!(video = %video.display(), outcome = ?o, "done"),
        }
        report.files.push((video, outcome));
    }
    store.close().await;
    Ok(report)
}

async fn one(
    store: &Store,
    video: &Path,
    sha: &str,
    opts: &BatchOptions,
    pid: i64,
) -> Result<FileOutcome> {
    let site = site_for(video, opts.run.site.as_ref());
    let run_opts = RunOptions {
        site: site.clone(),
        m_per_px: if site.is_some() {
            None
        } else {
            opts.run.m_per_px
        },
        db: opts.run.db.clone(),
        data_dir: opts.run.data_dir.clone(),
        detector: opts.run.detector.clone(),
        whole_frame: opts.run.whole_frame,
        second_look: opts.run.second_look,
    };
    let config = serde_json::json!({
        "site": site.as_ref().map(|p| p.display().to_string()),
        "m_per_px": run_opts.m_per_px,
        "detector": run_opts.detector.name(),
    })
    .to_string();
    let path = video.display().to_string();
    let claim = store
        .claim_job(&ClaimRequest {
            path: &path,
            sha,
            tool_version: urbanflow::VERSION,
            config_json: &config,
            pid,
            stale_s: STALE_S,
            retry_failed: opts.retry_failed,
        })
        .await?;
    let job = match claim {
        Claim::Claimed(id) => id,
        Claim::AlreadyIngested(r) => {
            worker::recover_staged(&opts.run.data_dir, sha, r)?;
            return Ok(FileOutcome::AlreadyIngested { recording: r.0 });
        }
        Claim::RunningElsewhere { pid: Some(other) } if !process_alive(other) => {
            match store.take_over_job(sha, other, pid).await? {
                Some(id) => {
                    tracing::info!(video = %video.display(), dead_worker = other, "taking over the job of a worker that is gone");
                    id
                }
                None => return Ok(FileOutcome::RunningElsewhere),
            }
        }
        Claim::RunningElsewhere { .. } => return Ok(FileOutcome::RunningElsewhere),
        Claim::FailedBefore(e) => return Ok(FileOutcome::SkippedFailed(e)),
    };
    // The stages on a blocking thread; the heartbeat goes on meanwhile.
    let (v, s) = (video.to_path_buf(), sha.to_string());
    let mut work =
        tokio::task::spawn_blocking(move || worker::process(&v, &s, &run_opts, &mut |_, _, _| {}));
    let mut tick = tokio::time::interval(HEARTBEAT);
    let processed = loop {
        tokio::select! {
            r = &mut work => break r,
            _ = tick.tick() => store.heartbeat(job).await?,
        }
    };
    let processed = match processed {
        Ok(p) => p,
        Err(e) => Err(anyhow::anyhow!("the worker thread failed: {e}")),
    };
    let result = match processed {
        Ok(p) => worker::commit(store, p, &opts.run.data_dir).await,
        Err(e) => Err(e),
    };
    Ok(match result {
        Ok(ing) => {
            let timings: serde_json::Map<String, serde_json::Value> = ing
                .timings
                .iter()
                .map(|(k, v)| (k.to_string(), serde_json::json!(v)))
                .collect();
            store
                .finish_job(
                    job,
                    Ok(ing.recording),
                    &serde_json::Value::Object(timings).to_string(),
                )
                .await?;
            FileOutcome::Ingested {
                recording: ing.recording.0,
                seconds: ing.seconds,
            }
        }
        Err(e) => {
            let msg = format!("{e:#}");
            store.finish_job(job, Err(msg.clone()), "{}").await?;
            FileOutcome::Failed(msg)
        }
    })
}
