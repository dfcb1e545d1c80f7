//! `urbanflow evaluate-prediction`: the samples of every stored recording, split by
//! recording, and each predictor's errors on the held-out recordings, as a table like
//! the paper's Table III.

use super::baselines::{ConstantTurnRate, ConstantVelocity, TrajectoryPredictor};
use super::intent::{self, IntentTrainConfig};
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
    pub intention: Option<IntentionReport>,
}

/// The intention network's figures on the held-out samples.
#[derive(Debug, Clone, Serialize)]
pub struct IntentionReport {
    pub train_seconds: f64,
    pub epochs: usize,
    pub final_loss: f32,
    /// Over every held-out sample with a GS, TL or TR target.
    pub direction_accuracy: f64,
    /// Samples whose target is within 5 m before its stop line.
    pub direction_accuracy_at_entry: Option<f64>,
    /// Samples whose target is 25 to 35 m before its stop line.
    pub direction_accuracy_at_30m: Option<f64>,
    pub yield_accuracy: f64,
    /// Direction and yield accuracy by distance before the stop line, 10 m bins.
    pub by_distance: Vec<DistanceBin>,
}

#[derive(Debug, Clone, Serialize)]
pub struct DistanceBin {
    pub from_m: f64,
    pub to_m: f64,
    pub n_samples: usize,
    pub direction_accuracy: f64,
    pub yield_accuracy: f64,
}

/// Trains the intention network on the training samples and scores it on the held-out.
pub fn intention_report(sets: &SampleSets, cfg: &IntentTrainConfig) -> IntentionReport {
    let t0 = std::time::Instant::now();
    let model = intent::train(&sets.train, cfg);
    let train_seconds = t0.elapsed().as_secs_f64();
    let test: Vec<&Sample> = sets
        .test
        .iter()
        .filter(|s| intent::direction_class(s.direction).is_some())
        .collect();
    let owned: Vec<Sample> = test.iter().map(|s| (*s).clone()).collect();
    let got = model.predict(&owned);
    let score = |keep: &dyn Fn(&Sample) -> bool| -> (usize, f64, f64) {
        let (mut n, mut dir, mut first) = (0, 0, 0);
        for (p, s) in got.iter().zip(&owned) {
            if keep(s) {
                n += 1;
                dir += usize::from(p.most_likely() == s.direction);
                first += usize::from((p.first > 0.5) == s.target_first);
            }
        }
        let frac = |k: usize| {
            if n == 0 {
                f64::NAN
            } else {
                k as f64 / n as f64
            }
        };
        (n, frac(dir), frac(first))
    };
    let within =
        |lo: f64, hi: f64| move |s: &Sample| s.to_stop_line_m.is_some_and(|d| d >= lo && d < hi);
    let (_, direction_accuracy, yield_accuracy) = score(&|_| true);
    let at = |lo, hi| {
        let (n, d, _) = score(&within(lo, hi));
        (n > 0).then_some(d)
    };
    let by_distance = (0..6)
        .map(|k| {
            let (lo, hi) = (10.0 * k as f64, 10.0 * (k + 1) as f64);
            let (n, d, y) = score(&within(lo, hi));
            DistanceBin {
                from_m: lo,
                to_m: hi,
                n_samples: n,
                direction_accuracy: d,
                yield_accuracy: y,
            }
        })
        .collect();
    IntentionReport {
        train_seconds,
        epochs: cfg.epochs,
        final_loss: model.losses.last().copied().unwrap_or(f32::NAN),
        direction_accuracy,
        direction_accuracy_at_entry: at(0.0, 5.0),
        direction_accuracy_at_30m: at(25.0, 35.0),
        yield_accuracy,
        by_distance,
    }
}

/// The baselines' errors on the held-out samples, and the intention network's figures
/// when `intention` says how to train it.
pub fn report(
    sets: &SampleSets,
    cfg: &SampleConfig,
    intention: Option<&IntentTrainConfig>,
) -> PredictionReport {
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
        intention: intention.map(|c| intention_report(sets, c)),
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
    out.push_str("(metres, on the held-out recordings; the trajectory LSTMs are not built yet)\n");
    if let Some(i) = &r.intention {
        let pct = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{:.3}", v));
        let _ = writeln!(
            out,
            "\nintention LSTM ({} epochs in {:.1} s, final loss {:.3}): direction accuracy {:.3} \
             (at the entry {}, 30 m before it {}), yield accuracy {:.3}",
            i.epochs,
            i.train_seconds,
            i.final_loss,
            i.direction_accuracy,
            pct(i.direction_accuracy_at_entry),
            pct(i.direction_accuracy_at_30m),
            i.yield_accuracy
        );
        let _ = writeln!(
            out,
            "{:<22} {:>9} {:>10} {:>10}",
            "before the stop line", "samples", "direction", "yield"
        );
        for b in &i.by_distance {
            let _ = writeln!(
                out,
                "{:<22} {:>9} {:>10.3} {:>10.3}",
                format!("{}–{} m", b.from_m, b.to_m),
                b.n_samples,
                b.direction_accuracy,
                b.yield_accuracy
            );
        }
    }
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
        let quick = IntentTrainConfig {
            hidden: 16,
            epochs: 40,
            batch: 8,
            learning_rate: 1e-2,
            ..IntentTrainConfig::default()
        };
        let r = report(&sets, &cfg, Some(&quick));
        assert_eq!(r.variants.len(), 2);
        // Straight lines at constant speed: both baselines are exact.
        for v in &r.variants {
            assert_eq!(v.n_samples, sets.test.len());
            assert!(v.at(3.0).unwrap().fde_m < 1e-9, "{v:?}");
        }
        // Recording 2 is recording 1 again: the network learnt on one generalises.
        let i = r.intention.as_ref().unwrap();
        assert_eq!(i.direction_accuracy, 1.0, "{i:?}");
        assert_eq!(i.yield_accuracy, 1.0, "{i:?}");
        let table = format_table(&r);
        assert!(table.contains("intention LSTM"), "{table}");
        assert!(table.contains("constant velocity"), "{table}");
        assert!(table.contains("ADE 3s"), "{table}");
    }
}
