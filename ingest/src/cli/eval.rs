//! `eval`: every stage's figures for an ingested recording against its truth.

use super::progress::{Runtime, block_on, print_report};
use anyhow::Result;
use std::path::PathBuf;
use urbanflow::cli::{DataDirArgs, DbArgs};
use urbanflow_ingest::bench::eval;

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(long)]
    truth: PathBuf,
    #[command(flatten)]
    db: DbArgs,
    #[command(flatten)]
    data_dir: DataDirArgs,
    #[arg(long)]
    recording: i64,
    #[arg(long)]
    json: bool,
}

pub fn run(a: EvalArgs) -> Result<()> {
    let report = block_on(
        Runtime::CurrentThread,
        eval::run(&a.truth, &a.db.db, &a.data_dir.data_dir, a.recording),
    )??;
    print_report(a.json, &report, eval::format_table)
}
