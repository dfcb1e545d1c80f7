//! `urbanflow`: offline dataset tools (database maintenance, ground-truth inspection,
//! exports to the benchmark formats, the prediction baselines' evaluation).

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use urbanflow::export::{DirSink, export};
use urbanflow::store::{Store, schema_version_known};
use urbanflow::truth::Truth;
use urbanflow::types::RecordingId;

#[derive(Parser)]
#[command(name = "urbanflow", version, about = "UrbanFlow offline dataset tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Database maintenance.
    Db {
        #[command(subcommand)]
        command: DbCommand,
    },
    /// Write recordings in a benchmark format (the files the API's downloads hold).
    Export {
        /// ngsim, highd, ind, parquet or csv.
        #[arg(long)]
        format: urbanflow::export::ExportFormat,
        /// Recording ids (repeat or comma-separate); all recordings when omitted.
        #[arg(long, value_delimiter = ',')]
        recording: Vec<i64>,
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        /// The ingest's data dir (background images and Parquet files).
        #[arg(long, default_value = "data")]
        data_dir: PathBuf,
        /// Folder the files are written into (created when missing).
        #[arg(long)]
        out: PathBuf,
    },
    /// Trajectory prediction on the stored pairs: every variant's errors on held-out
    /// recordings (ADE / FDE at 1, 2, 3 s, MSE), as the paper's Table III.
    EvaluatePrediction {
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        /// Every n-th recording (by id) is held out for testing.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(2..))]
        test_every: u32,
        /// Seconds of history a sample sees (at 10 Hz).
        #[arg(long, default_value_t = 2.0)]
        history_s: f64,
        /// Seed of the intention network's training (the same seed, the same model).
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Training epochs of the intention network.
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        /// Skip training and scoring the intention network.
        #[arg(long)]
        no_intention: bool,
        #[arg(long)]
        json: bool,
    },
    /// Ground-truth folders of synthetic recordings.
    Truth {
        #[command(subcommand)]
        command: TruthCommand,
    },
}

#[derive(Subcommand)]
enum DbCommand {
    /// Create the database if needed and apply pending migrations.
    Migrate {
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
    },
    /// Schema version and the recordings in the database.
    Info {
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum TruthCommand {
    /// Check a ground-truth folder and print its counts.
    Summary {
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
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
        Command::Db { command } => async_io::block_on(async {
            match command {
                DbCommand::Migrate { db } => {
                    let store = Store::open(&db).await?;
                    println!(
                        "{}: schema version {}",
                        db.display(),
                        store.schema_version().await?
                    );
                    store.close().await;
                }
                DbCommand::Info { db, json } => {
                    let store = Store::open_read_only(&db).await?;
                    let recordings = store.list_recordings().await?;
                    if json {
                        let v = serde_json::json!({
                            "schema_version": store.schema_version().await?,
                            "recordings": recordings,
                        });
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        println!(
                            "{}: schema version {} (this build: {})",
                            db.display(),
                            store.schema_version().await?,
                            schema_version_known()
                        );
                        for r in recordings {
                            println!(
                                "  #{:<4} {:<24} site {:<16} {:>7.1} s  {:>5} tracks  {:>4} pairs",
                                r.id, r.name, r.site, r.duration_s, r.n_tracks, r.n_pairs
                            );
                        }
                    }
                }
            }
            anyhow::Ok(())
        }),
        Command::Export {
            format,
            recording,
            db,
            data_dir,
            out,
        } => async_io::block_on(async {
            let store = Store::open_read_only(&db).await?;
            let ids: Vec<RecordingId> = if recording.is_empty() {
                store
                    .list_recordings()
                    .await?
                    .into_iter()
                    .map(|r| r.id)
                    .collect()
            } else {
                recording.into_iter().map(RecordingId).collect()
            };
            let mut sink = DirSink::new(&out)
                .with_context(|| format!("creating the output folder {}", out.display()))?;
            let started = std::time::Instant::now();
            export(&store, &ids, format, &data_dir, &mut sink).await?;
            for path in &sink.written {
                let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
                println!("{:>12} bytes  {}", bytes, path.display());
            }
            eprintln!(
                "exported {} recording(s) as {format} in {:.2} s",
                ids.len(),
                started.elapsed().as_secs_f64()
            );
            store.close().await;
            anyhow::Ok(())
        }),
        Command::EvaluatePrediction {
            db,
            test_every,
            history_s,
            seed,
            epochs,
            no_intention,
            json,
        } => async_io::block_on(async {
            anyhow::ensure!(
                (0.5..=10.0).contains(&history_s),
                "--history-s must be between 0.5 and 10 s, got {history_s}"
            );
            use urbanflow::predict::{SampleConfig, evaluate};
            let store = Store::open_read_only(&db).await?;
            let cfg = SampleConfig {
                history_s,
                ..SampleConfig::default()
            };
            let sets = evaluate::sample_sets(&store, &cfg, test_every as usize).await?;
            store.close().await;
            anyhow::ensure!(
                !sets.test.is_empty(),
                "no held-out samples: the database needs recordings with interacting pairs \
                 ({} for training, {} held out)",
                sets.train.len(),
                sets.test.len()
            );
            let intention =
                (!no_intention).then(|| urbanflow::predict::intent::IntentTrainConfig {
                    seed,
                    epochs,
                    ..Default::default()
                });
            let report = evaluate::report(&sets, &cfg, intention.as_ref());
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", evaluate::format_table(&report));
            }
            anyhow::Ok(())
        }),
        Command::Truth {
            command: TruthCommand::Summary { dir, json },
        } => {
            let truth = Truth::read(&dir)
                .with_context(|| format!("reading ground truth in {}", dir.display()))?;
            let s = truth.summary();
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                print!("{}", urbanflow::truth::format_summary(&truth.meta, &s));
            }
            Ok(())
        }
    }
}
