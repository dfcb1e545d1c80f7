//! `urbanflow evaluate-prediction`: the samples of every stored recording, split by
//! recording, and each predictor's errors on the held-out recordings, as a table like
//! the paper's Table III.

use super::baselines::{ConstantTurnRate, ConstantVelocity, TrajectoryPredictor};
use super::features::LaneUse;
use super::intent::{self, IntentModel, IntentTrainConfig, Intention};
use super::metrics::{HORIZONS_S, TrajectoryErrors, trajectory_errors};
use super::samples::{self, Sample, SampleConfig, Split, samples_of, split_of};
use super::trajectory::{
    self, IntentionSource, LstmPredictor, TrajectoryModel, TrajectoryTrainConfig, Variant,
};
use serde::{Deserialize, Serialize};
use urbanflow::store::{Store, StoreError};
use urbanflow::types::RecordingId;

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
    /// Seconds the networks took to train (`None` for models loaded from files).
    pub train_seconds: Option<f64>,
    #[serde(flatten)]
    pub intention: Option<IntentionReport>,
}

/// The intention network's figures on the held-out samples.
///
/// Accuracies "at" a distance are per vehicle, as Phillips et al. plot them: each held-out
/// target once, at the first moment it is that far before its stop line (its first
/// sample in the window) — a driver waiting 30 s at a red light gives 60 samples there,
/// and counting them all would weigh the scene by how long the light was red. The same
/// figures over every sample in the window are given beside them (`_per_sample`).
#[derive(Debug, Clone, Serialize)]
pub struct IntentionReport {
    pub intention_epochs: usize,
    pub intention_final_loss: f32,
    /// The share of the network's corrections to the lane prior kept (chosen on
    /// training recordings held out of a first training; 0: the lane prior itself).
    pub direction_shrink: f32,
    /// The same share for targets inside the intersection box.
    pub direction_shrink_in_box: f32,
    /// Over every held-out sample with a GS, TL or TR target.
    pub direction_accuracy: f64,
    /// Over those whose target is inside the intersection box.
    pub direction_accuracy_in_box: Option<f64>,
    /// Targets within 5 m before their stop line.
    pub direction_accuracy_at_entry: Option<f64>,
    pub vehicles_at_entry: usize,
    /// Targets 25 to 35 m before their stop line.
    pub direction_accuracy_at_30m: Option<f64>,
    pub vehicles_at_30m: usize,
    pub direction_accuracy_at_entry_per_sample: Option<f64>,
    pub direction_accuracy_at_30m_per_sample: Option<f64>,
    /// What the approach lane alone tells: the direction taken most often by the
    /// training tracks from the target's approach lane, scored the same way.
    pub lane_prior_direction_accuracy_at_entry: Option<f64>,
    pub lane_prior_direction_accuracy_at_30m: Option<f64>,
    /// Over every held-out sample.
    pub yield_accuracy: f64,
    /// Direction and yield accuracy by distance before the stop line, 10 m bins.
    pub by_distance: Vec<DistanceBin>,
    /// Yield accuracy by how long before the first of the two reached the conflict
    /// point the sample was cut: how far ahead who goes first is told.
    pub yield_by_time_to_conflict: Vec<TimeBin>,
    /// How well the probabilities are calibrated.
    pub direction_calibration: Calibration,
    pub yield_calibration: Calibration,
}

/// The held-out samples cut between `from_s` and `to_s` before the first vehicle of
/// their pair reached the conflict point.
#[derive(Debug, Clone, Serialize)]
pub struct TimeBin {
    pub from_s: f64,
    /// `None`: no upper bound.
    pub to_s: Option<f64>,
    pub n_samples: usize,
    /// `None` for a bin without samples.
    pub yield_accuracy: Option<f64>,
}

/// The bins of [`IntentionReport::yield_by_time_to_conflict`], s.
const TIME_BINS_S: [f64; 6] = [0.0, 1.0, 2.0, 3.0, 5.0, 10.0];

/// Reliability of predicted probabilities: in bins of the probability given, the share
/// of cases that came true; the expected calibration error (ECE) is the mean gap,
/// weighted by the bins' sizes.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub ece: f64,
    pub bins: Vec<CalibrationBin>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CalibrationBin {
    pub from: f64,
    pub to: f64,
    pub n: usize,
    pub mean_probability: f64,
    pub observed: f64,
}

/// The calibration of (probability, came true) pairs in ten equal bins.
pub fn calibration(cases: &[(f64, bool)]) -> Calibration {
    let mut sums = [(0usize, 0.0f64, 0usize); 10];
    for &(p, hit) in cases {
        let k = ((p * 10.0).floor() as usize).min(9);
        sums[k].0 += 1;
        sums[k].1 += p;
        sums[k].2 += usize::from(hit);
    }
    let total = cases.len().max(1) as f64;
    let mut ece = 0.0;
    let bins = sums
        .iter()
        .enumerate()
        .filter(|(_, s)| s.0 > 0)
        .map(|(k, &(n, p, hits))| {
            let mean_probability = p / n as f64;
            let observed = hits as f64 / n as f64;
            ece += n as f64 / total * (mean_probability - observed).abs();
            CalibrationBin {
                from: k as f64 / 10.0,
                to: (k + 1) as f64 / 10.0,
                n,
                mean_probability,
                observed,
            }
        })
        .collect();
    Calibration {
        ece: if cases.is_empty() { f64::NAN } else { ece },
        bins,
    }
}

/// How every network is trained.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainConfig {
    pub intent: IntentTrainConfig,
    pub trajectory: TrajectoryTrainConfig,
}

impl TrainConfig {
    /// Every network with `seed`; the intention network for `intention_epochs`, the
    /// trajectory networks for `trajectory_epochs`.
    pub fn with(seed: u64, intention_epochs: usize, trajectory_epochs: usize) -> TrainConfig {
        TrainConfig {
            intent: IntentTrainConfig {
                seed,
                epochs: intention_epochs,
                ..IntentTrainConfig::default()
            },
            trajectory: TrajectoryTrainConfig {
                seed,
                epochs: trajectory_epochs,
                ..TrajectoryTrainConfig::default()
            },
        }
    }
}

/// The trained networks: intention, then the trajectory variants in [`Variant::ALL`]
/// order.
pub struct Models {
    pub intent: IntentModel,
    pub trajectory: Vec<TrajectoryModel>,
    pub train_seconds: f64,
}

/// Trains the intention network and the three trajectory networks on `train`, two at a
/// time (the machine's cores; each is deterministic on its own).
pub fn train_models(train: &[&Sample], cfg: &TrainConfig, horizon_len: usize) -> Models {
    let t0 = std::time::Instant::now();
    let timed = |what: &str, t: std::time::Instant| {
        tracing::info!(
            network = what,
            seconds = t.elapsed().as_secs_f64(),
            "trained"
        );
    };
    let (intent, trajectory) = std::thread::scope(|scope| {
        // The intention network and the plain variant on one thread, the two variants
        // with more inputs on the other.
        let first = scope.spawn(|| {
            let t = std::time::Instant::now();
            let intent = intent::train_shrunk(train, &cfg.intent);
            timed("intention", t);
            let t = std::time::Instant::now();
            let plain = trajectory::train(train, Variant::Plain, horizon_len, &cfg.trajectory);
            timed(Variant::Plain.name(), t);
            (intent, plain)
        });
        let rest: Vec<TrajectoryModel> = [Variant::Intention, Variant::IntentionReference]
            .iter()
            .map(|&v| {
                let t = std::time::Instant::now();
                let m = trajectory::train(train, v, horizon_len, &cfg.trajectory);
                timed(v.name(), t);
                m
            })
            .collect();
        let (intent, plain) = first.join().expect("a training thread panicked");
        let mut all = vec![plain];
        all.extend(rest);
        (intent, all)
    });
    Models {
        intent,
        trajectory,
        train_seconds: t0.elapsed().as_secs_f64(),
    }
}

/// The intention network alone, for studying it (no trajectory networks).
pub fn train_intention(train: &[&Sample], cfg: &TrainConfig) -> Models {
    let t0 = std::time::Instant::now();
    let intent = intent::train_shrunk(train, &cfg.intent);
    Models {
        intent,
        trajectory: Vec::new(),
        train_seconds: t0.elapsed().as_secs_f64(),
    }
}

/// The figures of one band of distances before the stop line.
#[derive(Debug, Clone, Serialize)]
pub struct DistanceBin {
    pub from_m: f64,
    pub to_m: f64,
    /// Held-out targets seen in the band, and their accuracy at their first sample there.
    pub n_vehicles: usize,
    pub direction_accuracy: f64,
    pub lane_prior_direction_accuracy: f64,
    /// Every sample in the band.
    pub n_samples: usize,
    pub direction_accuracy_per_sample: f64,
    pub yield_accuracy_per_sample: f64,
}

/// The direction taken most often from the target's approach lane by the training
/// tracks (their [`LaneUse`]; every lane's when it was never seen).
fn lane_prior(train: &[Sample]) -> impl Fn(&Sample) -> urbanflow::types::Maneuver {
    let train: Vec<&Sample> = train.iter().collect();
    let lane_use = LaneUse::of(&train);
    move |s: &Sample| {
        let c = lane_use.tracks(s.context.target_lane);
        let k = (0..3).max_by_key(|&k| (c[k], 3 - k)).unwrap_or(0);
        intent::DIRECTIONS[k]
    }
}

/// The share of `hits` that are true (NaN when there are none).
fn share(hits: impl Iterator<Item = bool>) -> f64 {
    let (n, k) = hits.fold((0usize, 0usize), |(n, k), h| (n + 1, k + usize::from(h)));
    if n == 0 {
        f64::NAN
    } else {
        k as f64 / n as f64
    }
}

/// The intention network's figures on the held-out samples.
pub fn intention_report(sets: &SampleSets, model: &IntentModel) -> IntentionReport {
    let owned: Vec<&Sample> = sets
        .test
        .iter()
        .filter(|s| intent::direction_class(s.direction).is_some())
        .collect();
    let got: Vec<Intention> = model.predict(&owned);
    let prior = lane_prior(&sets.train);
    let within = |s: &Sample, lo: f64, hi: f64| s.to_stop_line_m.is_some_and(|d| d >= lo && d < hi);
    // Samples in a band, and each target's first one there.
    let in_band = |lo: f64, hi: f64| -> Vec<usize> {
        (0..owned.len())
            .filter(|&i| within(owned[i], lo, hi))
            .collect()
    };
    let first_per_vehicle =
        |lo: f64, hi: f64| samples::first_per_target(&owned, |s| within(s, lo, hi));
    let direction_hit = |i: &usize| got[*i].most_likely() == owned[*i].direction;
    let prior_hit = |i: &usize| prior(owned[*i]) == owned[*i].direction;
    let yield_hit = |i: &usize| (got[*i].first > 0.5) == owned[*i].target_first;
    let opt = |x: f64| (!x.is_nan()).then_some(x);
    let all: Vec<usize> = (0..owned.len()).collect();
    let entry = in_band(0.0, 5.0);
    let entry_vehicles = first_per_vehicle(0.0, 5.0);
    let thirty = in_band(25.0, 35.0);
    let thirty_vehicles = first_per_vehicle(25.0, 35.0);
    let by_distance = (0..6)
        .map(|k| {
            let (lo, hi) = (10.0 * k as f64, 10.0 * (k + 1) as f64);
            let band = in_band(lo, hi);
            let vehicles = first_per_vehicle(lo, hi);
            DistanceBin {
                from_m: lo,
                to_m: hi,
                n_vehicles: vehicles.len(),
                direction_accuracy: share(vehicles.iter().map(direction_hit)),
                lane_prior_direction_accuracy: share(vehicles.iter().map(prior_hit)),
                n_samples: band.len(),
                direction_accuracy_per_sample: share(band.iter().map(direction_hit)),
                yield_accuracy_per_sample: share(band.iter().map(yield_hit)),
            }
        })
        .collect();
    let yield_by_time_to_conflict = TIME_BINS_S
        .iter()
        .enumerate()
        .map(|(k, &from_s)| {
            let to_s = TIME_BINS_S.get(k + 1).copied();
            let band: Vec<usize> = (0..owned.len())
                .filter(|&i| {
                    owned[i]
                        .to_conflict_s
                        .is_some_and(|t| t >= from_s && to_s.is_none_or(|hi| t < hi))
                })
                .collect();
            TimeBin {
                from_s,
                to_s,
                n_samples: band.len(),
                yield_accuracy: opt(share(band.iter().map(yield_hit))),
            }
        })
        .collect();
    let direction_cases: Vec<(f64, bool)> = got
        .iter()
        .zip(&owned)
        .map(|(p, s)| {
            let k = intent::direction_class(p.most_likely()).unwrap_or(0);
            (f64::from(p.direction[k]), p.most_likely() == s.direction)
        })
        .collect();
    let yield_cases: Vec<(f64, bool)> = got
        .iter()
        .zip(&owned)
        .map(|(p, s)| (f64::from(p.first), s.target_first))
        .collect();
    IntentionReport {
        intention_epochs: model.config.epochs,
        intention_final_loss: model.losses.last().copied().unwrap_or(f32::NAN),
        direction_shrink: model.direction_shrink,
        direction_shrink_in_box: model.direction_shrink_in_box,
        direction_accuracy: share(all.iter().map(direction_hit)),
        direction_accuracy_in_box: opt(share(
            all.iter()
                .filter(|&&i| intent::in_box(owned[i]))
                .map(direction_hit),
        )),
        direction_accuracy_at_entry: opt(share(entry_vehicles.iter().map(direction_hit))),
        vehicles_at_entry: entry_vehicles.len(),
        direction_accuracy_at_30m: opt(share(thirty_vehicles.iter().map(direction_hit))),
        vehicles_at_30m: thirty_vehicles.len(),
        direction_accuracy_at_entry_per_sample: opt(share(entry.iter().map(direction_hit))),
        direction_accuracy_at_30m_per_sample: opt(share(thirty.iter().map(direction_hit))),
        lane_prior_direction_accuracy_at_entry: opt(share(entry_vehicles.iter().map(prior_hit))),
        lane_prior_direction_accuracy_at_30m: opt(share(thirty_vehicles.iter().map(prior_hit))),
        yield_accuracy: share(all.iter().map(yield_hit)),
        by_distance,
        yield_by_time_to_conflict,
        direction_calibration: calibration(&direction_cases),
        yield_calibration: calibration(&yield_cases),
    }
}

/// The baselines' and, when given, the networks' errors on the held-out samples, and
/// the intention network's figures. The variants with an intention input are scored
/// with the intention network's most likely direction, and again with the true one.
pub fn report(sets: &SampleSets, cfg: &SampleConfig, models: Option<&Models>) -> PredictionReport {
    let mut predictors: Vec<Box<dyn TrajectoryPredictor + '_>> = vec![
        Box::new(ConstantVelocity),
        Box::new(ConstantTurnRate::default()),
    ];
    if let Some(m) = models {
        for t in &m.trajectory {
            predictors.push(Box::new(LstmPredictor {
                name: t.variant.name().to_string(),
                model: t,
                intention: IntentionSource::Predicted(&m.intent),
            }));
        }
        for t in m.trajectory.iter().filter(|t| t.variant != Variant::Plain) {
            predictors.push(Box::new(LstmPredictor {
                name: format!("{} (true)", t.variant.name()),
                model: t,
                intention: IntentionSource::Truth,
            }));
        }
    }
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
        train_seconds: models.map(|m| m.train_seconds),
        intention: models.map(|m| intention_report(sets, &m.intent)),
    }
}

/// The trajectory variants' errors, one row each, under a header.
fn trajectory_table(out: &mut String, r: &PredictionReport) {
    use std::fmt::Write;
    // The variant column as wide as its longest name.
    let name_w = r
        .variants
        .iter()
        .map(|v| v.variant.chars().count())
        .max()
        .unwrap_or(0)
        .max("variant".len());
    let mut head = format!("{:<name_w$}", "variant");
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
        let mut row = format!("{:<name_w$}", v.variant);
        for h in &v.horizons {
            let _ = write!(row, " {:>9.3} {:>9.3}", h.ade_m, h.fde_m);
        }
        let mse = v.at(last).map_or(f64::NAN, |h| h.mse_m2);
        let _ = write!(row, " {:>11.3}", mse);
        let _ = writeln!(out, "{row}");
    }
    out.push_str(
        "(metres, on the held-out recordings; \"(true)\": told the direction the target took)\n",
    );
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
    if r.test_samples == 0 {
        // Nothing to score: a table of NaNs says less than this line.
        out.push_str("no held-out samples: the figures need more recordings with pairs (every --test-every-th one by id is held out)\n");
    } else {
        trajectory_table(&mut out, r);
    }
    if let Some(t) = r.train_seconds {
        let _ = writeln!(out, "networks trained in {t:.1} s");
    }
    if let Some(i) = r.intention.as_ref().filter(|_| r.test_samples > 0) {
        let pct = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{:.3}", v));
        let _ = writeln!(
            out,
            "\nintention LSTM ({} epochs, final loss {:.3}, corrections to the lane prior kept \
             {:.1}, {:.1} in the box): direction accuracy {:.3} over every sample ({} in the box); per vehicle at the entry {} ({} \
             vehicles; {} per sample), 30 m before it {} ({} vehicles; {} per sample); yield \
             accuracy {:.3}",
            i.intention_epochs,
            i.intention_final_loss,
            i.direction_shrink,
            i.direction_shrink_in_box,
            i.direction_accuracy,
            pct(i.direction_accuracy_in_box),
            pct(i.direction_accuracy_at_entry),
            i.vehicles_at_entry,
            pct(i.direction_accuracy_at_entry_per_sample),
            pct(i.direction_accuracy_at_30m),
            i.vehicles_at_30m,
            pct(i.direction_accuracy_at_30m_per_sample),
            i.yield_accuracy
        );
        let _ = writeln!(
            out,
            "{:<22} {:>9} {:>10} {:>11} {:>9} {:>11} {:>10}",
            "before the stop line",
            "vehicles",
            "direction",
            "lane prior",
            "samples",
            "(direction",
            "yield)"
        );
        for b in &i.by_distance {
            let _ = writeln!(
                out,
                "{:<22} {:>9} {:>10.3} {:>11.3} {:>9} {:>11.3} {:>10.3}",
                format!("{}–{} m", b.from_m, b.to_m),
                b.n_vehicles,
                b.direction_accuracy,
                b.lane_prior_direction_accuracy,
                b.n_samples,
                b.direction_accuracy_per_sample,
                b.yield_accuracy_per_sample
            );
        }
        let _ = writeln!(
            out,
            "{:<22} {:>9} {:>10}",
            "before the conflict", "samples", "yield"
        );
        for b in &i.yield_by_time_to_conflict {
            let span = match b.to_s {
                Some(to) => format!("{}–{} s", b.from_s, to),
                None => format!("{} s or more", b.from_s),
            };
            let _ = writeln!(
                out,
                "{:<22} {:>9} {:>10}",
                span,
                b.n_samples,
                pct(b.yield_accuracy)
            );
        }
        let _ = writeln!(
            out,
            "calibration (expected calibration error): direction {:.3}, yield {:.3}",
            i.direction_calibration.ece, i.yield_calibration.ece
        );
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
            let mut rec = crate::samples::tests::crossing();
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
        let quick = TrainConfig {
            intent: IntentTrainConfig {
                hidden: 16,
                epochs: 40,
                batch: 8,
                learning_rate: 1e-2,
                ..IntentTrainConfig::default()
            },
            trajectory: TrajectoryTrainConfig {
                hidden: 8,
                epochs: 2,
                batch: 8,
                ..TrajectoryTrainConfig::default()
            },
        };
        let train: Vec<&Sample> = sets.train.iter().collect();
        let models = train_models(&train, &quick, cfg.horizon_len());
        let r = report(&sets, &cfg, Some(&models));
        // The baselines, three networks, and two of them told the true direction.
        assert_eq!(r.variants.len(), 7);
        // Straight lines at constant speed: both baselines are exact.
        for v in &r.variants[..2] {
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
        assert!(table.contains("LSTM + intention + ref"), "{table}");
        // The crossing's samples are cut up to 4.2 s before car 1 reaches the conflict
        // point: every one lands in a bin below 5 s, and all are told right.
        let bins = &i.yield_by_time_to_conflict;
        assert_eq!(bins.len(), 6);
        let counted: usize = bins.iter().map(|b| b.n_samples).sum();
        assert_eq!(counted, sets.test.len());
        assert_eq!(bins[5].n_samples + bins[4].n_samples, 0, "{bins:?}");
        assert!(
            bins[..4].iter().all(|b| b.yield_accuracy == Some(1.0)),
            "{bins:?}"
        );
        assert_eq!(bins[5].yield_accuracy, None);
        assert!(table.contains("before the conflict"), "{table}");
        assert!(table.contains("10 s or more"), "{table}");
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["direction_accuracy_at_entry"], serde_json::json!(1.0));
        assert!(json["variants"][4]["ade_3s_m"].is_number(), "{json}");
        // Every row's figures start in the same column, the longest name's included.
        let rows: Vec<&str> = table
            .lines()
            .filter(|l| {
                l.starts_with("constant velocity") || l.starts_with("LSTM + intention + ref (true)")
            })
            .collect();
        assert_eq!(rows.len(), 2, "{table}");
        assert_eq!(rows[0].len(), rows[1].len(), "{table}");

        // Nothing held out (one recording): no table of NaNs, but why there is none.
        let one = SampleSets {
            train: sets.train.clone(),
            test: Vec::new(),
            train_recordings: sets.train_recordings.clone(),
            test_recordings: Vec::new(),
        };
        let empty = format_table(&report(&one, &cfg, Some(&models)));
        assert!(empty.contains("no held-out samples"), "{empty}");
        assert!(!empty.contains("NaN") && !empty.contains("ADE"), "{empty}");
    }

    #[test]
    fn calibration_compares_what_was_said_with_what_came_true() {
        // Said 0.9, true 9 times in 10: calibrated. Said 0.75, true 1 time in 2: 0.25 off.
        let mut cases: Vec<(f64, bool)> = (0..10).map(|i| (0.9, i < 9)).collect();
        cases.extend([(0.75, true), (0.75, false)]);
        let c = calibration(&cases);
        assert_eq!(c.bins.len(), 2);
        assert_eq!(c.bins[1].n, 10);
        assert!((c.bins[1].observed - 0.9).abs() < 1e-12);
        assert!((c.ece - 2.0 / 12.0 * 0.25).abs() < 1e-9, "{}", c.ece);
        assert!(calibration(&[]).ece.is_nan());
    }
}
