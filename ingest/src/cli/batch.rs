//! `batch`: every new video under some folders ingested as a job (for cron); the exit
//! status says whether any failed.

use super::args::WorkerArgs;
use super::progress::{Bar, Runtime, block_on};
use anyhow::Result;
use std::path::PathBuf;
use urbanflow_ingest::batch::{self, BatchOptions, FileOutcome};

#[derive(clap::Args)]
pub struct BatchArgs {
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Try the videos that failed before again.
    #[arg(long)]
    retry_failed: bool,
    #[command(flatten)]
    worker: WorkerArgs,
}

/// A batch in which some video failed: the summary is printed, the exit status is 1.
#[derive(Debug)]
pub struct SomeFailed(usize);

impl std::fmt::Display for SomeFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} video(s) failed", self.0)
    }
}

impl std::error::Error for SomeFailed {}

/// Worker threads of the batch's runtime: the heartbeat beside the stages' blocking thread.
const BATCH_RUNTIME_WORKERS: usize = 2;

pub fn run(a: BatchArgs) -> Result<()> {
    let opts = BatchOptions {
        dirs: a.dirs,
        retry_failed: a.retry_failed,
        run: a.worker.options()?,
    };
    let bar = Bar::new("batch", "videos");
    let report = block_on(
        Runtime::MultiThread {
            workers: BATCH_RUNTIME_WORKERS,
        },
        batch::run(&opts, &mut |k, n, v| {
            bar.update(k as u64, n as u64);
            bar.message(v.display().to_string());
        }),
    )??;
    bar.finish();
    for (v, o) in &report.files {
        let line = match o {
            FileOutcome::Ingested { recording, seconds } => {
                format!("ingested as recording {recording} in {seconds:.1} s")
            }
            FileOutcome::AlreadyIngested { recording } => {
                format!("already recording {recording}")
            }
            FileOutcome::RunningElsewhere => "being ingested by another worker".into(),
            FileOutcome::SkippedFailed(e) => {
                format!("failed before, not retried (--retry-failed): {e}")
            }
            FileOutcome::Failed(e) => format!("FAILED: {e}"),
        };
        println!("{}: {line}", v.display());
    }
    println!("{}", report.summary());
    if report.failed() > 0 {
        return Err(SomeFailed(report.failed()).into());
    }
    Ok(())
}
