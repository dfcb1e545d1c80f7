//! `urbanflow`: offline dataset tools (database maintenance, ground-truth inspection,
//! exports to the benchmark formats, training and evaluating the prediction networks).
//! One module per command; this file parses the command line and dispatches.

mod db;
mod export;
mod models;
mod predict_args;
mod train;
mod truth;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "urbanflow", version, about = "UrbanFlow offline dataset tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Database maintenance.
    Db(db::DbCommand),
    /// Write recordings in a benchmark format (the files the API's downloads hold).
    Export(export::ExportCommand),
    /// Train the prediction networks (intention, and the three trajectory variants) on
    /// the stored pairs, every n-th recording held out; write a versioned model file
    /// into --out and record it in the database.
    Train(train::TrainCommand),
    /// Prediction on the held-out recordings' pairs: every trajectory variant's and the
    /// baselines' errors (ADE / FDE at 1, 2, 3 s, MSE) as the paper's Table III, and the
    /// intention network's direction and yield accuracy by distance and calibration.
    EvaluatePrediction(train::EvaluatePredictionCommand),
    /// The prediction models recorded in a database, newest first, and whether this
    /// build can serve the newest (the one `urbanflow-api` answers with).
    Models(models::ModelsCommand),
    /// Ground-truth folders of synthetic recordings.
    Truth(truth::TruthCommand),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Logs (a training's progress) on stderr; RUST_LOG overrides the level.
    urbanflow::cli::init_logging(urbanflow::cli::LogFormat::Text);
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Db(c) => c.run(),
        Command::Export(c) => c.run(),
        Command::Train(c) => c.run(),
        Command::EvaluatePrediction(c) => c.run(),
        Command::Models(c) => c.run(),
        Command::Truth(c) => c.run(),
    }
}
