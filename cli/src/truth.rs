//! `urbanflow truth`: ground-truth folders of synthetic recordings checked and counted.

use anyhow::{Context, Result};
use clap::Subcommand;
use std::path::PathBuf;
use urbanflow::truth::Truth;

/// `urbanflow truth`: ground-truth folders of synthetic recordings.
#[derive(clap::Args)]
pub struct TruthCommand {
    #[command(subcommand)]
    action: TruthAction,
}

#[derive(Subcommand)]
enum TruthAction {
    /// Check a ground-truth folder and print its counts.
    Summary(SummaryArgs),
}

/// `urbanflow truth summary`.
#[derive(clap::Args)]
struct SummaryArgs {
    dir: PathBuf,
    #[arg(long)]
    json: bool,
}

impl TruthCommand {
    pub fn run(self) -> Result<()> {
        match self.action {
            TruthAction::Summary(args) => summary(args),
        }
    }
}

fn summary(args: SummaryArgs) -> Result<()> {
    let dir = &args.dir;
    let truth =
        Truth::read(dir).with_context(|| format!("reading ground truth in {}", dir.display()))?;
    let s = truth.summary();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        print!("{}", urbanflow::truth::format_summary(&truth.meta, &s));
    }
    Ok(())
}
