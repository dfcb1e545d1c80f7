//! What the networks see: each sample's states as features in the frame of the target's
//! approach (origin at the intersection centre, x along the direction of travel on the
//! approach arm, so that what is learnt on one arm holds on the others), standardised
//! with the training set's means and deviations; and the pieces of training that every
//! network shares (a deterministic shuffle, one training at a time per process).
//!
//! Per 0.1 s step, for the target then its counterpart: x, y, vx, vy (m, m/s), cos and
//! sin of the heading, distance to the centre, speed, whether inside the intersection
//! box, whether on an arm's entry side, the road coordinates s and d (m), the lane as
//! one-hot flags (lane 1, 2, 3 or more; entry lanes count from the centre line), and the
//! time to reach the centre at the current speed (s, at most 30), and the change of speed
//! over the last 0.5 s (m/s²; drivers brake for a turn long before it); then the number of
//! entry lanes of the target's approach, whether it has more entry than exit lanes (a
//! turn bay), which directions it offers (the site has an exit arm that way), and the
//! lane use of the target's and the counterpart's approach lanes: the shares of GS, TL and
//! TR among the training tracks that came from that lane ([`LaneUse`], learnt with the
//! normalisation — what a map's lane arrows would say, and how drivers use them).

use super::samples::{Context, DT_S, LaneKey, Sample, State};
use burn::module::Module;
use burn::record::{BinBytesRecorder, FullPrecisionSettings, Recorder, RecorderError};
use burn::tensor::backend::Backend;
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};
use urbanflow::types::RecordingId;

/// Features per vehicle and step.
pub const PER_VEHICLE: usize = 17;
/// Features of the scene per step: lanes, bay, offered directions, both lane uses.
const SCENE: usize = 5 + 6;
/// Features per step.
pub const FEATURES: usize = 2 * PER_VEHICLE + SCENE;

/// The features' names, in order (recorded with every model).
pub fn feature_names() -> Vec<String> {
    let per = [
        "x_m",
        "y_m",
        "vx_mps",
        "vy_mps",
        "cos_heading",
        "sin_heading",
        "dist_center_m",
        "speed_mps",
        "in_box",
        "on_entry",
        "s_m",
        "d_m",
        "lane_1",
        "lane_2",
        "lane_3_or_more",
        "time_to_center_s",
        "accel_mps2",
    ];
    let mut out = Vec::with_capacity(FEATURES);
    for who in ["target", "other"] {
        out.extend(per.iter().map(|f| format!("{who}.{f}")));
    }
    out.push("target.lanes_in".into());
    out.push("target.bay".into());
    for d in ["gs", "tl", "tr"] {
        out.push(format!("target.offers_{d}"));
    }
    for who in ["target", "other"] {
        for d in ["gs", "tl", "tr"] {
            out.push(format!("{who}.lane_use_{d}"));
        }
    }
    out
}

/// How drivers used each approach lane in the training set: per lane, how many tracks
/// coming from it went straight, turned left and turned right.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LaneUse {
    /// Sorted by key.
    pub lanes: Vec<LaneCount>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaneCount {
    pub lane: LaneKey,
    /// Tracks that went GS, TL, TR.
    pub tracks: [u32; 3],
}

impl LaneUse {
    /// Counts every target of `samples` once per approach lane it was seen in (a
    /// vehicle waiting at a red light gives many samples, but it is one driver).
    pub fn of(samples: &[&Sample]) -> LaneUse {
        let mut seen = std::collections::BTreeSet::<(RecordingId, i64, LaneKey)>::new();
        let mut counts = std::collections::BTreeMap::<LaneKey, [u32; 3]>::new();
        for s in samples {
            let (Some(lane), Some(k)) = (
                s.context.target_lane,
                super::intent::direction_class(s.direction),
            ) else {
                continue;
            };
            if seen.insert((s.recording, s.target.0, lane)) {
                counts.entry(lane).or_default()[k] += 1;
            }
        }
        LaneUse {
            lanes: counts
                .into_iter()
                .map(|(lane, tracks)| LaneCount { lane, tracks })
                .collect(),
        }
    }

    /// The tracks counted from `lane`; those of every lane when it was never seen.
    pub fn tracks(&self, lane: Option<LaneKey>) -> [u32; 3] {
        let found = lane.and_then(|k| {
            self.lanes
                .binary_search_by_key(&k, |c| c.lane)
                .ok()
                .map(|i| self.lanes[i].tracks)
        });
        found.unwrap_or_else(|| {
            self.lanes.iter().fold([0; 3], |mut t, c| {
                for (sum, n) in t.iter_mut().zip(c.tracks) {
                    *sum += n;
                }
                t
            })
        })
    }

    /// The shares of GS, TL and TR from `lane` (with half a track of each added, so
    /// that a lane seen a few times is not certain).
    pub fn shares(&self, lane: Option<LaneKey>) -> [f32; 3] {
        let t = self.tracks(lane);
        let n: u32 = t.iter().sum();
        t.map(|c| ((f64::from(c) + 0.5) / (f64::from(n) + 1.5)) as f32)
    }
}

/// Rotates world vectors into the approach frame of `travel_rad`.
#[derive(Debug, Clone, Copy)]
pub struct ApproachFrame {
    cos: f64,
    sin: f64,
    travel_rad: f64,
}

impl ApproachFrame {
    pub fn of(context: &Context) -> ApproachFrame {
        let t = context.travel_rad;
        ApproachFrame {
            cos: t.cos(),
            sin: t.sin(),
            travel_rad: t,
        }
    }

    /// A world vector in the approach frame.
    pub fn to_local(&self, [x, y]: [f64; 2]) -> [f64; 2] {
        [self.cos * x + self.sin * y, -self.sin * x + self.cos * y]
    }

    /// An approach-frame vector in the world frame.
    pub fn to_world(&self, [x, y]: [f64; 2]) -> [f64; 2] {
        [self.cos * x - self.sin * y, self.sin * x + self.cos * y]
    }
}

/// A vehicle's features at step `i` of its `history`.
fn vehicle_features(history: &[State], i: usize, frame: &ApproachFrame) -> [f32; PER_VEHICLE] {
    let s = &history[i];
    let back = i.saturating_sub(5);
    let accel = if back < i {
        (s.speed_mps() - history[back].speed_mps()) / ((i - back) as f64 * DT_S)
    } else {
        0.0
    };
    let [x, y] = frame.to_local([s.x_m, s.y_m]);
    let [vx, vy] = frame.to_local([s.vx_mps, s.vy_mps]);
    let h = s.heading_rad - frame.travel_rad;
    let speed = s.speed_mps();
    let dist = s.dist_center_m();
    let (in_box, on_entry, s_m, d_m, lane) = match s.road {
        Some(r) if r.section_id.0 == 0 => (1.0, 0.0, r.s_m.clamp(-100.0, 100.0), r.d_m, 0.0),
        Some(r) => (
            0.0,
            f64::from(r.d_m > 0.0),
            r.s_m.clamp(-100.0, 100.0),
            r.d_m,
            // Entry lanes only (exit lanes are numbered after them).
            if r.d_m > 0.0 {
                f64::from(r.lane_id.0)
            } else {
                0.0
            },
        ),
        None => (0.0, 0.0, 0.0, 0.0, 0.0),
    };
    [
        x as f32,
        y as f32,
        vx as f32,
        vy as f32,
        h.cos() as f32,
        h.sin() as f32,
        dist as f32,
        speed as f32,
        in_box as f32,
        on_entry as f32,
        s_m as f32,
        d_m as f32,
        f32::from(lane == 1.0),
        f32::from(lane == 2.0),
        f32::from(lane >= 3.0),
        (dist / speed.max(0.5)).min(30.0) as f32,
        accel as f32,
    ]
}

/// A sample's features, step by step, not yet standardised, with the lane use of
/// `lane_use`.
pub fn raw_features(s: &Sample, lane_use: &LaneUse) -> Vec<[f32; FEATURES]> {
    let frame = ApproachFrame::of(&s.context);
    let mut scene = [0.0f32; SCENE];
    scene[0] = s.context.lanes_in as f32;
    scene[1] = f32::from(s.context.lanes_in > s.context.lanes_out);
    for (k, r) in s.context.references.iter().enumerate() {
        scene[2 + k] = f32::from(r.is_some());
    }
    scene[5..8].copy_from_slice(&lane_use.shares(s.context.target_lane));
    scene[8..11].copy_from_slice(&lane_use.shares(s.context.other_lane));
    (0..s.target_history.len().min(s.other_history.len()))
        .map(|i| {
            let mut f = [0.0; FEATURES];
            f[..PER_VEHICLE].copy_from_slice(&vehicle_features(&s.target_history, i, &frame));
            f[PER_VEHICLE..2 * PER_VEHICLE].copy_from_slice(&vehicle_features(
                &s.other_history,
                i,
                &frame,
            ));
            f[2 * PER_VEHICLE..].copy_from_slice(&scene);
            f
        })
        .collect()
}

/// What the networks learn of the training set besides their weights: the lane use,
/// and the means and deviations of the features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalisation {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    #[serde(default)]
    pub lane_use: LaneUse,
}

impl Normalisation {
    pub fn of(samples: &[&Sample]) -> Normalisation {
        let lane_use = LaneUse::of(samples);
        let mut sum = [0.0f64; FEATURES];
        let mut sq = [0.0f64; FEATURES];
        let mut n = 0.0;
        for s in samples {
            for f in raw_features(s, &lane_use) {
                for i in 0..FEATURES {
                    sum[i] += f64::from(f[i]);
                    sq[i] += f64::from(f[i]).powi(2);
                }
                n += 1.0;
            }
        }
        let mut mean = vec![0.0; FEATURES];
        let mut std = vec![1.0; FEATURES];
        if n > 0.0 {
            for i in 0..FEATURES {
                let m = sum[i] / n;
                mean[i] = m as f32;
                std[i] = ((sq[i] / n - m * m).max(0.0).sqrt().max(1e-3)) as f32;
            }
        }
        Normalisation {
            mean,
            std,
            lane_use,
        }
    }

    /// The log-shares of GS, TL and TR of each sample's approach lane ([`LaneUse`]) as
    /// one tensor [batch, 3]: the prior the intention network corrects.
    pub fn lane_prior<B: Backend>(&self, samples: &[&Sample], device: &B::Device) -> Tensor<B, 2> {
        let data: Vec<f32> = samples
            .iter()
            .flat_map(|s| self.lane_use.shares(s.context.target_lane).map(f32::ln))
            .collect();
        Tensor::from_data(TensorData::new(data, [samples.len(), 3]), device)
    }

    /// Whether it standardises this build's features.
    pub fn fits(&self) -> bool {
        self.mean.len() == FEATURES && self.std.len() == FEATURES
    }

    /// A batch of samples (all with histories of one length) as one tensor
    /// [batch, steps, FEATURES].
    pub fn tensor<B: Backend>(&self, samples: &[&Sample], device: &B::Device) -> Tensor<B, 3> {
        let steps = samples.first().map_or(0, |s| s.target_history.len());
        let mut data = Vec::with_capacity(samples.len() * steps * FEATURES);
        for s in samples {
            for f in raw_features(s, &self.lane_use) {
                for ((x, m), sd) in f.iter().zip(&self.mean).zip(&self.std) {
                    data.push((x - m) / sd);
                }
            }
        }
        Tensor::from_data(
            TensorData::new(data, [samples.len(), steps, FEATURES]),
            device,
        )
    }
}

/// A network's weights as burn's binary record at full precision.
pub fn weights_of<B: Backend, M: Module<B>>(net: &M) -> Result<Vec<u8>, RecorderError> {
    BinBytesRecorder::<FullPrecisionSettings>::default().record(net.clone().into_record(), ())
}

/// `net` with the weights of `bytes` (saved by [`weights_of`]). Loading into a network
/// not yet used draws its initial weights first, so it holds the [`training_lock`]: a
/// model loaded on one thread never takes numbers from a training seeded on another.
pub fn with_weights<B: Backend, M: Module<B>>(net: M, bytes: Vec<u8>) -> Result<M, RecorderError> {
    let _guard = training_lock();
    let record =
        BinBytesRecorder::<FullPrecisionSettings>::default().load(bytes, &Default::default())?;
    Ok(net.load_record(record))
}

/// A deterministic shuffle of `0..n` (SplitMix64 keyed by `seed`).
pub fn shuffled(n: usize, seed: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    for i in (1..n).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    order
}

/// The order of an epoch's samples.
pub fn epoch_order(n: usize, seed: u64, epoch: usize) -> Vec<usize> {
    shuffled(n, seed ^ (epoch as u64).wrapping_mul(0x1234_5678_9ABC_DEF1))
}

/// The learning rate of `epoch` out of `epochs`: `base` for the first half, then down
/// linearly to a tenth of it.
pub fn learning_rate(base: f64, epoch: usize, epochs: usize) -> f64 {
    let half = epochs / 2;
    if epoch < half || epochs <= 1 {
        base
    } else {
        let f = (epoch - half) as f64 / (epochs - half).max(1) as f64;
        base * (1.0 - 0.9 * f)
    }
}

/// Held while a network draws its initial weights. The backend's random generator is
/// one per process and burn draws weights lazily, at their first use (loading weights
/// into a fresh network draws too): a training seeds the generator and runs one pass
/// under this lock, and [`with_weights`] loads under it, so that nothing on another
/// thread interleaves its draws with a training's and a seed gives one model; the rest
/// of a training draws nothing and runs beside the others.
pub fn training_lock() -> std::sync::MutexGuard<'static, ()> {
    static TRAINING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    TRAINING.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::{SampleConfig, samples_of, tests::crossing};
    use urbanflow::types::RecordingId;

    #[test]
    fn features_are_in_the_targets_approach_frame() {
        let s = samples_of(RecordingId(1), &crossing(), &SampleConfig::default());
        assert_eq!(feature_names().len(), FEATURES);
        // Car 1 drives east on the west arm: in its approach frame it drives along +x
        // from x < 0, at y = -2 (right of the centre line, entry lane 1).
        let f = raw_features(&s[0], &LaneUse::default());
        let now = f[f.len() - 1];
        assert!(
            (now[0] + 40.0).abs() < 1e-4 && (now[1] + 2.0).abs() < 1e-4,
            "{now:?}"
        );
        assert!((now[2] - 10.0).abs() < 1e-4 && now[3].abs() < 1e-4);
        assert_eq!((now[8], now[9]), (0.0, 1.0));
        assert_eq!((now[12], now[13], now[14]), (1.0, 0.0, 0.0), "lane 1");
        assert!((now[10] - 28.0).abs() < 1e-4 && (now[11] - 2.0).abs() < 1e-4);
        assert!((now[15] - 4.005).abs() < 1e-2);
        assert_eq!(now[16], 0.0, "constant speed");
        // Car 2 comes from the south: in car 1's frame it is to the right (y < 0) and
        // drives towards +y.
        let other = &now[PER_VEHICLE..];
        assert!(
            other[1] < -30.0 && (other[3] - 10.0).abs() < 1e-4,
            "{other:?}"
        );
        assert_eq!(now[2 * PER_VEHICLE], 2.0);
        assert_eq!(
            now[2 * PER_VEHICLE + 1],
            1.0,
            "two lanes in, one out: a bay"
        );
        assert_eq!(
            &now[2 * PER_VEHICLE + 2..2 * PER_VEHICLE + 5],
            &[1.0, 1.0, 1.0],
            "four arms: every direction"
        );
        // No lane use learnt: a third each.
        assert!(
            now[2 * PER_VEHICLE + 5..2 * PER_VEHICLE + 11]
                .iter()
                .all(|&x| (x - 1.0 / 3.0).abs() < 1e-6)
        );

        let frame = ApproachFrame::of(&s[0].context);
        let back = frame.to_world(frame.to_local([3.0, 4.0]));
        assert!((back[0] - 3.0).abs() < 1e-12 && (back[1] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn lane_use_counts_each_driver_once_per_lane() {
        let owned = samples_of(RecordingId(1), &crossing(), &SampleConfig::default());
        let s: Vec<&Sample> = owned.iter().collect();
        let lu = LaneUse::of(&s);
        // Two drivers, each seen in one lane (many samples each): two lanes, one track each.
        assert_eq!(lu.lanes.len(), 2, "{lu:?}");
        let mine = s[0].context.target_lane;
        let k = crate::intent::direction_class(s[0].direction).unwrap();
        let t = lu.tracks(mine);
        assert_eq!(t.iter().sum::<u32>(), 1);
        assert_eq!(t[k], 1);
        let shares = lu.shares(mine);
        assert!((shares[k] - 1.5 / 2.5).abs() < 1e-6, "{shares:?}");
        // A lane never seen: the counts of every lane.
        let unseen = LaneKey {
            travel_deg5: 71,
            ..mine.unwrap()
        };
        assert_eq!(lu.tracks(Some(unseen)).iter().sum::<u32>(), 2);
        assert_eq!(lu.tracks(None), lu.tracks(Some(unseen)));
        // The features carry both vehicles' lane use.
        let f = raw_features(s[0], &lu);
        let scene = &f[0][2 * PER_VEHICLE..];
        assert_eq!(&scene[5..8], &shares);
        assert_eq!(&scene[8..11], &lu.shares(s[0].context.other_lane));
    }

    #[test]
    fn the_learning_rate_holds_then_falls_to_a_tenth() {
        assert_eq!(learning_rate(1.0, 0, 10), 1.0);
        assert_eq!(learning_rate(1.0, 4, 10), 1.0);
        assert!(learning_rate(1.0, 9, 10) < 0.3);
        assert!(learning_rate(1.0, 9, 10) >= 0.1);
    }
}
