//! `run`: one video through every stage into the database and the data directory.

use super::args::WorkerArgs;
use super::progress::{Runtime, block_on, with_stage_bars};
use anyhow::Result;
use std::path::PathBuf;
use urbanflow_ingest::worker::{self, RunOutcome};

#[derive(clap::Args)]
pub struct RunArgs {
    video: PathBuf,
    #[command(flatten)]
    worker: WorkerArgs,
}

pub fn run(a: RunArgs) -> Result<()> {
    let opts = a.worker.options()?;
    let outcome = with_stage_bars(|progress| {
        block_on(
            Runtime::CurrentThread,
            worker::run(&a.video, &opts, progress),
        )
    })??;
    match outcome {
        RunOutcome::AlreadyIngested { recording } => println!(
            "{} is already recording {recording} in {} (same content); nothing to do",
            a.video.display(),
            opts.db.display()
        ),
        RunOutcome::Ingested(r) => {
            for n in &r.site_notes {
                println!("site: {n}");
            }
            println!(
                "recording {}: {} tracks, {} points, {} pairs in {:.1} s; files in {}",
                r.recording,
                r.tracks,
                r.points,
                r.pairs,
                r.seconds,
                r.dir.display()
            );
        }
    }
    Ok(())
}
