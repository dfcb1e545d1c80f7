//! The argument groups `train` and `evaluate-prediction` share: how samples are cut and
//! split, and how the networks are trained, each checked into its library config.

use anyhow::Result;
use urbanflow_predict::SampleConfig;
use urbanflow_predict::evaluate::TrainConfig;

/// How the networks are trained.
#[derive(clap::Args)]
pub struct TrainArgs {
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
    pub fn config(&self) -> Result<TrainConfig> {
        anyhow::ensure!(
            self.epochs >= 1 && self.intention_epochs >= 1,
            "--epochs and --intention-epochs must be at least 1"
        );
        Ok(TrainConfig::with(
            self.seed,
            self.intention_epochs,
            self.epochs,
        ))
    }
}

/// How samples are cut and split.
#[derive(clap::Args)]
pub struct SampleArgs {
    /// Every n-th recording (by id) is held out for testing (a loaded model's own split
    /// is used instead).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(2..))]
    pub test_every: u32,
    /// Seconds of history a sample sees (at 10 Hz), 1 to 2 as the paper.
    #[arg(long, default_value_t = 2.0)]
    history_s: f64,
}

impl SampleArgs {
    pub fn config(&self) -> Result<SampleConfig> {
        anyhow::ensure!(
            (0.5..=10.0).contains(&self.history_s),
            "--history-s must be between 0.5 and 10 s, got {}",
            self.history_s
        );
        Ok(SampleConfig {
            history_s: self.history_s,
            ..Default::default()
        })
    }
}
