//! `urbanflow evaluate-prediction`: the samples of every stored recording, split by
//! recording, and each predictor's errors on the held-out recordings, as a table like
//! the paper's Table III.

use super::baselines::{ConstantTurnRate, ConstantVelocity, TrajectoryPredictor};
use super::metrics::{HORIZONS_S, TrajectoryErrors, trajectory_errors};
use super::samples::{Sample, SampleConfig, Split, samples_of, split_of};
use crate::store::{Store, StoreError};
use crate::types::RecordingId;
use serde::Serialize;

/// The samples of a database, split.
pub struct SampleSets {
    pub train: Vec<Sample>,
    pub test: Vec<Sample>,
    pub train_recordings: Vec<RecordingId>,
    pub test_recordings: Vec<RecordingId>,
}

/// Reads every recording of `store` and cuts its samples, every `test_every`-th
/// recording (by id) held out.
pub async fn sample_sets(
    store: &Store,
    cfg: &SampleConfig,
    test_every: usize,
) -> Result<SampleSets, StoreError> {
    let ids: Vec<RecordingId> = store
        .list_recordings()
        .await?
        .iter()
        .map(|r| r.id)
        .collect();
    let mut sets = SampleSets {
        train: Vec::new(),
        test: Vec::new(),
        train_recordings: Vec::new(),
        test_recordings: Vec::new(),
    };
    for (id, split) in split_of(&ids, test_every) {
        let rec = store.read_recording(id).await?;
        let samples = samples_of(id, &rec, cfg);
        match split {
            Split::Train => {
                sets.train.extend(samples);
                sets.train_recordings.push(id);
            }
            Split::Test => {
                sets.test.extend(samples);
                sets.test_recordings.push(id);
            }
        }
    }
    Ok(sets)
}

/// What `evaluate-prediction` reports.
#[derive(Debug, Clone, Serialize)]
pub struct PredictionReport {
    pub train_recordings: Vec<RecordingId>,
    pub test_recordings: Vec<RecordingId>,
    pub train_samples: usize,
    pub test_samples: usize,
    pub history_s: f64,
    pub variants: Vec<TrajectoryErrors>,
}

/// The baselines' errors on the held-out samples.
pub fn report(sets: &SampleSets, cfg: &SampleConfig) -> PredictionReport {
    let predictors: Vec<Box<dyn TrajectoryPredictor>> = vec![
        Box::new(ConstantVelocity),
        Box::new(ConstantTurnRate::default()),
    ];
    PredictionReport {
        train_recordings: sets.train_recordings.clone(),
        test_recordings: sets.test_recordings.clone(),
        train_samples: sets.train.len(),
        test_samples: sets.test.len(),
        history_s: cfg.history_s,
        variants: predictors
            .iter()
            .map(|p| trajectory_errors(p.as_ref(), &sets.test))
            .collect(),
    }
}

/// The report as a table: one row per variant, ADE / FDE at each horizon and the mean
/// squared error over the longest.
pub fn format_table(r: &PredictionReport) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let ids = |v: &[RecordingId]| {
        v.iter()
            .map(|i| i.0.to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let _ = writeln!(
        out,
        "samples: {} for training (recordings {}), {} held out (recordings {}); history {} s at 10 Hz",
        r.train_samples,
        ids(&r.train_recordings),
        r.test_samples,
        ids(&r.test_recordings),
        r.history_s
    );
    let mut head = format!("{:<22}", "variant");
    for h in HORIZONS_S {
        let _ = write!(
            head,
            " {:>9} {:>9}",
            format!("ADE {h}s"),
            format!("FDE {h}s")
        );
    }
    let last = HORIZONS_S[HORIZONS_S.len() - 1];
    let _ = write!(head, " {:>11}", format!("MSE {last}s m²"));
    let _ = writeln!(out, "{head}");
    for v in &r.variants {
        let mut row = format!("{:<22}", v.variant);
        for h in &v.horizons {
            let _ = write!(row, " {:>9.3} {:>9.3}", h.ade_m, h.fde_m);
        }
        let mse = v.at(last).map_or(f64::NAN, |h| h.mse_m2);
        let _ = write!(row, " {:>11.3}", mse);
        let _ = writeln!(out, "{row}");
    }
    out.push_str("(metres, on the held-out recordings; the learned models are not built yet)\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn held_out_recordings_are_scored_and_tabled() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("p.db")).await.unwrap();
        for hash in ["a", "b"] {
            let mut rec = crate::predict::samples::tests::crossing();
            rec.meta.video_sha256 = hash.into();
            store.write_recording(&rec).await.unwrap();
        }
        let cfg = SampleConfig::default();
        let sets = sample_sets(&store, &cfg, 4).await.unwrap();
        // Two recordings: the second is held out, whole.
        assert_eq!(sets.train_recordings, [RecordingId(1)]);
        assert_eq!(sets.test_recordings, [RecordingId(2)]);
        assert_eq!(sets.train.len(), sets.test.len());
        assert!(sets.test.iter().all(|s| s.recording == RecordingId(2)));
        let r = report(&sets, &cfg);
        assert_eq!(r.variants.len(), 2);
        // Straight lines at constant speed: both baselines are exact.
        for v in &r.variants {
            assert_eq!(v.n_samples, sets.test.len());
            assert!(v.at(3.0).unwrap().fde_m < 1e-9, "{v:?}");
        }
        let table = format_table(&r);
        assert!(table.contains("constant velocity"), "{table}");
        assert!(table.contains("ADE 3s"), "{table}");
    }
}
