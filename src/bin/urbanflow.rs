//! `urbanflow`: offline dataset tools (database maintenance, ground-truth inspection,
//! exports to the benchmark formats, training and evaluating the prediction networks).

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
    /// Train the prediction networks (intention, and the three trajectory variants) on
    /// the stored pairs, every n-th recording held out; write a versioned model file
    /// into --out and record it in the database.
    Train {
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        /// Folder of model files (created when missing).
        #[arg(long, default_value = "data/models")]
        out: PathBuf,
        #[command(flatten)]
        samples: SampleArgs,
        #[command(flatten)]
        training: TrainArgs,
        #[arg(long)]
        json: bool,
    },
    /// Prediction on the held-out recordings' pairs: every trajectory variant's and the
    /// baselines' errors (ADE / FDE at 1, 2, 3 s, MSE) as the paper's Table III, and the
    /// intention network's direction and yield accuracy by distance and calibration.
    EvaluatePrediction {
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        /// A model file, or a folder whose newest model file is used; without it, the
        /// newest model recorded in the database; without one, the baselines only.
        #[arg(long)]
        models: Option<PathBuf>,
        /// Train the networks here instead of loading them (nothing is saved).
        #[arg(long, conflicts_with = "models")]
        train: bool,
        /// With --train: only the intention network (quicker; no trajectory networks).
        #[arg(long, requires = "train")]
        intention_only: bool,
        #[command(flatten)]
        samples: SampleArgs,
        /// With --train: how.
        #[command(flatten)]
        training: TrainArgs,
        #[arg(long)]
        json: bool,
    },
    /// The prediction models recorded in a database, newest first, and whether this
    /// build can serve the newest (the one `urbanflow-api` answers with).
    Models {
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        /// Fail (exit status 1) unless there is a newest model and this build loads it.
        #[arg(long)]
        check: bool,
    },
    /// Ground-truth folders of synthetic recordings.
    Truth {
        #[command(subcommand)]
        command: TruthCommand,
    },
}

/// How the networks are trained.
#[derive(clap::Args)]
struct TrainArgs {
    /// Seed of every network's training (the same seed, the same model).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Training epochs of the trajectory networks.
    #[arg(long, default_value_t = 12)]
    epochs: usize,
    /// Training epochs of the intention network (it overfits sooner).
    #[arg(long, default_value_t = 4)]
    intention_epochs: usize,
}

impl TrainArgs {
    fn config(&self) -> Result<urbanflow::predict::evaluate::TrainConfig> {
        anyhow::ensure!(
            self.epochs >= 1 && self.intention_epochs >= 1,
            "--epochs and --intention-epochs must be at least 1"
        );
        Ok(urbanflow::predict::evaluate::TrainConfig::with(
            self.seed,
            self.intention_epochs,
            self.epochs,
        ))
    }
}

/// How samples are cut and split.
#[derive(clap::Args)]
struct SampleArgs {
    /// Every n-th recording (by id) is held out for testing (a loaded model's own split
    /// is used instead).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(2..))]
    test_every: u32,
    /// Seconds of history a sample sees (at 10 Hz), 1 to 2 as the paper.
    #[arg(long, default_value_t = 2.0)]
    history_s: f64,
}

impl SampleArgs {
    fn config(&self) -> Result<urbanflow::predict::SampleConfig> {
        anyhow::ensure!(
            (0.5..=10.0).contains(&self.history_s),
            "--history-s must be between 0.5 and 10 s, got {}",
            self.history_s
        );
        Ok(urbanflow::predict::SampleConfig {
            history_s: self.history_s,
            ..Default::default()
        })
    }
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
    // Logs (a training's progress) on stderr; RUST_LOG overrides the level.
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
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
        Command::Train {
            db,
            out,
            samples,
            training,
            json,
        } => async_io::block_on(async {
            use urbanflow::predict::{evaluate, training as train};
            let cfg = samples.config()?;
            let how = training.config()?;
            let store = Store::open(&db).await?;
            let t = train::train_and_record(&store, &out, &cfg, samples.test_every as usize, &how)
                .await?;
            store.close().await;
            if json {
                println!("{}", serde_json::to_string_pretty(&t.meta)?);
            } else {
                print!("{}", evaluate::format_table(&t.report));
                println!(
                    "model {} written to {} and recorded in {} (id {})",
                    t.meta.version,
                    t.path.display(),
                    db.display(),
                    t.model_id
                );
            }
            anyhow::Ok(())
        }),
        Command::EvaluatePrediction {
            db,
            models,
            train,
            intention_only,
            samples,
            training,
            json,
        } => async_io::block_on(async {
            use urbanflow::predict::{bundle, evaluate};
            let mut cfg = samples.config()?;
            let mut test_every = samples.test_every as usize;
            let store = Store::open_read_only(&db).await?;
            let loaded = match &models {
                Some(path) => Some(bundle::read(path)?),
                None if train => None,
                None => match store.newest_model().await? {
                    Some((row, bytes)) => Some(bundle::from_bytes(
                        &bytes,
                        &format!("model {} in {}", row.version, db.display()),
                    )?),
                    None => None,
                },
            };
            if let Some(b) = &loaded {
                // A model is scored on the recordings it was not trained on, cut as it
                // was trained.
                cfg = b.meta.sample.config();
                test_every = b.meta.sample.test_every;
                eprintln!(
                    "model {} ({} training recordings)",
                    b.meta.version,
                    b.meta.train_recordings.len()
                );
            }
            let sets = evaluate::sample_sets(&store, &cfg, test_every).await?;
            store.close().await;
            anyhow::ensure!(
                !sets.test.is_empty(),
                "no held-out samples: the database needs recordings with interacting pairs \
                 ({} for training, {} held out)",
                sets.train.len(),
                sets.test.len()
            );
            if let Some(b) = &loaded {
                let seen: Vec<_> = sets
                    .test_recordings
                    .iter()
                    .filter(|r| b.meta.train_recordings.contains(r))
                    .collect();
                anyhow::ensure!(
                    seen.is_empty(),
                    "model {} was trained on recordings {seen:?}, which this database holds out; \
                     it cannot be scored on them",
                    b.meta.version
                );
            }
            let models = match loaded {
                Some(b) => Some(b.as_models()),
                None if train => {
                    let train: Vec<&urbanflow::predict::Sample> = sets.train.iter().collect();
                    let how = training.config()?;
                    Some(if intention_only {
                        evaluate::train_intention(&train, &how)
                    } else {
                        evaluate::train_models(&train, &how, cfg.horizon_len())
                    })
                }
                None => {
                    eprintln!("no model (train one with `urbanflow train`): the baselines only");
                    None
                }
            };
            let report = evaluate::report(&sets, &cfg, models.as_ref());
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", evaluate::format_table(&report));
            }
            anyhow::Ok(())
        }),
        Command::Models { db, check } => async_io::block_on(async {
            use urbanflow::predict::bundle;
            let store = Store::open_read_only(&db).await?;
            let rows = store.list_models().await?;
            let newest = store.newest_model().await?;
            store.close().await;
            for r in &rows {
                println!(
                    "{:>4}  {}  created {}  by {}  {}",
                    r.id, r.version, r.created_at, r.tool_version, r.file_path
                );
            }
            let Some((row, bytes)) = newest else {
                println!("no prediction model in {}", db.display());
                anyhow::ensure!(!check, "no prediction model in {}", db.display());
                return anyhow::Ok(());
            };
            match bundle::from_bytes(&bytes, &format!("model {}", row.version)) {
                Ok(_) => println!("the newest, {}, is the one served", row.version),
                Err(e) if check => return Err(e.into()),
                Err(e) => println!("the newest cannot be served: {e}"),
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
