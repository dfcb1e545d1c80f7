//! `urbanflow train` (the networks trained on a database's pairs, saved and recorded)
//! and `urbanflow evaluate-prediction` (networks and baselines scored on the held-out
//! recordings).

use crate::predict_args::{SampleArgs, TrainArgs};
use anyhow::Result;
use std::path::{Path, PathBuf};
use urbanflow::cli::DbArgs;
use urbanflow::store::Store;
use urbanflow_predict::bundle::{self, Bundle};
use urbanflow_predict::evaluate::{self, Models, SampleSets};
use urbanflow_predict::{Sample, SampleConfig, training};

/// `urbanflow train`.
#[derive(clap::Args)]
pub struct TrainCommand {
    #[command(flatten)]
    db: DbArgs,
    /// Folder of model files (created when missing).
    #[arg(long, default_value = "data/models")]
    out: PathBuf,
    #[command(flatten)]
    samples: SampleArgs,
    #[command(flatten)]
    training: TrainArgs,
    #[arg(long)]
    json: bool,
}

impl TrainCommand {
    pub fn run(self) -> Result<()> {
        async_io::block_on(self.train())
    }

    async fn train(self) -> Result<()> {
        let db = &self.db.db;
        let cfg = self.samples.config()?;
        let how = self.training.config()?;
        let store = Store::open(db).await?;
        let test_every = self.samples.test_every as usize;
        let t = training::train_and_record(&store, &self.out, &cfg, test_every, &how).await?;
        store.close().await;
        if self.json {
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
        Ok(())
    }
}

/// `urbanflow evaluate-prediction`.
#[derive(clap::Args)]
pub struct EvaluatePredictionCommand {
    #[command(flatten)]
    db: DbArgs,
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
}

impl EvaluatePredictionCommand {
    pub fn run(self) -> Result<()> {
        async_io::block_on(self.evaluate())
    }

    async fn evaluate(self) -> Result<()> {
        let db = &self.db.db;
        let mut cfg = self.samples.config()?;
        let mut test_every = self.samples.test_every as usize;
        let store = Store::open_read_only(db).await?;
        let loaded = self.load_model(&store, db).await?;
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
            ensure_held_out(b, &sets)?;
        }
        let models = self.models_to_score(loaded, &sets, &cfg)?;
        let report = evaluate::report(&sets, &cfg, models.as_ref());
        if self.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            print!("{}", evaluate::format_table(&report));
        }
        Ok(())
    }

    /// The model file of --models, or else (unless --train) the newest model recorded
    /// in the database; none when there is neither.
    async fn load_model(&self, store: &Store, db: &Path) -> Result<Option<Bundle>> {
        Ok(match &self.models {
            Some(path) => Some(bundle::read(path)?),
            None if self.train => None,
            None => match store.newest_model().await? {
                Some((row, bytes)) => Some(bundle::from_bytes(
                    &bytes,
                    &format!("model {} in {}", row.version, db.display()),
                )?),
                None => None,
            },
        })
    }

    /// The loaded model's networks, or those trained here with --train; none (the
    /// baselines only) without either.
    fn models_to_score(
        &self,
        loaded: Option<Bundle>,
        sets: &SampleSets,
        cfg: &SampleConfig,
    ) -> Result<Option<Models>> {
        Ok(match loaded {
            Some(b) => Some(b.as_models()),
            None if self.train => {
                let train: Vec<&Sample> = sets.train.iter().collect();
                let how = self.training.config()?;
                Some(if self.intention_only {
                    evaluate::train_intention(&train, &how)
                } else {
                    evaluate::train_models(&train, &how, cfg.horizon_len())
                })
            }
            None => {
                eprintln!("no model (train one with `urbanflow train`): the baselines only");
                None
            }
        })
    }
}

/// Fails unless every held-out recording of `sets` is one the model `b` was not trained on.
fn ensure_held_out(b: &Bundle, sets: &SampleSets) -> Result<()> {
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
    Ok(())
}
