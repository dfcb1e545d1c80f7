//! The intention network: an LSTM over both vehicles' recent states predicting the
//! target's direction (GS / TL / TR) and whether it goes through the conflict point
//! first (the paper's intention and yield), trained with burn on the CPU.
//!
//! Inputs per 0.1 s step, for the target then its counterpart: x, y, vx, vy, cos and sin
//! of the heading, distance to the intersection centre (metres, m/s; in the frame of the
//! target's approach: origin at the intersection centre, x along the target's heading at
//! the start of the history), standardised with the training set's means and deviations. The last hidden state
//! feeds two linear heads: three direction logits and one yield logit.

use super::samples::Sample;
use crate::types::Maneuver;
use burn::backend::{Autodiff, NdArray};
use burn::module::{AutodiffModule, Module};
use burn::nn::loss::{BinaryCrossEntropyLossConfig, CrossEntropyLossConfig};
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig};
use burn::optim::{AdamConfig, GradientsParams, Optimizer};
use burn::tensor::activation::{sigmoid, softmax};
use burn::tensor::backend::Backend;
use burn::tensor::{Int, Tensor, TensorData};

/// Features per vehicle and step.
const PER_VEHICLE: usize = 7;
/// Features per step (target, then counterpart).
pub const FEATURES: usize = 2 * PER_VEHICLE;
/// The directions, in the order of the network's outputs.
pub const DIRECTIONS: [Maneuver; 3] = [
    Maneuver::GoingStraight,
    Maneuver::TurningLeft,
    Maneuver::TurningRight,
];

type Train = Autodiff<NdArray<f32>>;
type Infer = NdArray<f32>;

#[derive(Module, Debug)]
struct IntentNet<B: Backend> {
    lstm: Lstm<B>,
    direction: Linear<B>,
    first: Linear<B>,
}

impl<B: Backend> IntentNet<B> {
    fn new(hidden: usize, device: &B::Device) -> Self {
        IntentNet {
            lstm: LstmConfig::new(FEATURES, hidden, true).init(device),
            direction: LinearConfig::new(hidden, DIRECTIONS.len()).init(device),
            first: LinearConfig::new(hidden, 1).init(device),
        }
    }

    /// `x`: [batch, steps, FEATURES] → direction logits [batch, 3], yield logits [batch].
    fn forward(&self, x: Tensor<B, 3>) -> (Tensor<B, 2>, Tensor<B, 1>) {
        let [b, t, _] = x.dims();
        let (out, _) = self.lstm.forward(x, None);
        let hidden = out.dims()[2];
        let last = out.slice([0..b, t - 1..t]).reshape([b, hidden]);
        let direction = self.direction.forward(last.clone());
        let first = self.first.forward(last).reshape([b]);
        (direction, first)
    }
}

/// How the intention network is trained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentTrainConfig {
    pub seed: u64,
    pub hidden: usize,
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f64,
}

impl Default for IntentTrainConfig {
    fn default() -> Self {
        IntentTrainConfig {
            seed: 7,
            hidden: 64,
            epochs: 20,
            batch: 64,
            learning_rate: 2e-3,
        }
    }
}

/// Means and deviations of the features over the training set.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalisation {
    pub mean: [f32; FEATURES],
    pub std: [f32; FEATURES],
}

/// A state's features in the frame of the target's approach: the intersection centre at
/// the origin, x along the target's heading at the start of its history, so that what is
/// learnt on one arm holds on the others.
fn vehicle_features(s: &super::samples::State, theta: f64) -> [f32; PER_VEHICLE] {
    let (c, n) = (theta.cos(), theta.sin());
    let rot = |x: f64, y: f64| (c * x + n * y, -n * x + c * y);
    let (x, y) = rot(s.x_m, s.y_m);
    let (vx, vy) = rot(s.vx_mps, s.vy_mps);
    let h = s.heading_rad - theta;
    [
        x as f32,
        y as f32,
        vx as f32,
        vy as f32,
        h.cos() as f32,
        h.sin() as f32,
        s.dist_center_m() as f32,
    ]
}

/// A sample's features, step by step, not yet standardised.
fn raw_features(s: &Sample) -> Vec<[f32; FEATURES]> {
    let theta = s.target_history.first().map_or(0.0, |st| st.heading_rad);
    s.target_history
        .iter()
        .zip(&s.other_history)
        .map(|(a, b)| {
            let mut f = [0.0; FEATURES];
            f[..PER_VEHICLE].copy_from_slice(&vehicle_features(a, theta));
            f[PER_VEHICLE..].copy_from_slice(&vehicle_features(b, theta));
            f
        })
        .collect()
}

impl Normalisation {
    fn of(samples: &[Sample]) -> Normalisation {
        let mut sum = [0.0f64; FEATURES];
        let mut sq = [0.0f64; FEATURES];
        let mut n = 0.0;
        for s in samples {
            for f in raw_features(s) {
                for i in 0..FEATURES {
                    sum[i] += f64::from(f[i]);
                    sq[i] += f64::from(f[i]).powi(2);
                }
                n += 1.0;
            }
        }
        let mut mean = [0.0; FEATURES];
        let mut std = [1.0; FEATURES];
        if n > 0.0 {
            for i in 0..FEATURES {
                let m = sum[i] / n;
                mean[i] = m as f32;
                std[i] = ((sq[i] / n - m * m).max(0.0).sqrt().max(1e-3)) as f32;
            }
        }
        Normalisation { mean, std }
    }

    /// A batch of samples as one tensor [batch, steps, FEATURES].
    fn tensor<B: Backend>(&self, samples: &[&Sample], device: &B::Device) -> Tensor<B, 3> {
        let steps = samples.first().map_or(0, |s| s.target_history.len());
        let mut data = Vec::with_capacity(samples.len() * steps * FEATURES);
        for s in samples {
            for f in raw_features(s) {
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

/// The class of a direction, `None` for a maneuver the network does not predict (U-turn).
pub fn direction_class(m: Maneuver) -> Option<usize> {
    DIRECTIONS.iter().position(|&d| d == m)
}

/// A trained intention network.
pub struct IntentModel {
    net: IntentNet<Infer>,
    pub norm: Normalisation,
    pub config: IntentTrainConfig,
    /// Mean training loss of each epoch.
    pub losses: Vec<f32>,
}

/// What the network says of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intention {
    /// Probabilities of [`DIRECTIONS`].
    pub direction: [f32; 3],
    /// Probability that the target goes through the conflict point first.
    pub first: f32,
}

impl Intention {
    pub fn most_likely(&self) -> Maneuver {
        let i = (0..3)
            .max_by(|&a, &b| self.direction[a].total_cmp(&self.direction[b]))
            .unwrap_or(0);
        DIRECTIONS[i]
    }
}

/// A deterministic shuffle (SplitMix64 keyed by the seed and the epoch).
fn shuffled(n: usize, seed: u64) -> Vec<usize> {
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

/// Trains on `samples` (those whose direction the network predicts), deterministically
/// for a given seed.
pub fn train(samples: &[Sample], cfg: &IntentTrainConfig) -> IntentModel {
    let device = Default::default();
    // The backend's random generator is one per process and burn draws the initial
    // weights lazily, at their first use: a training holds this lock throughout, so
    // that trainings on other threads cannot interleave their draws with its own.
    static TRAINING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = TRAINING.lock().unwrap_or_else(|e| e.into_inner());
    <Train as Backend>::seed(&device, cfg.seed);
    let mut net = IntentNet::<Train>::new(cfg.hidden, &device);
    let usable: Vec<&Sample> = samples
        .iter()
        .filter(|s| direction_class(s.direction).is_some())
        .collect();
    let norm = Normalisation::of(samples);
    let mut optim = AdamConfig::new().init();
    let ce = CrossEntropyLossConfig::new().init(&device);
    let bce = BinaryCrossEntropyLossConfig::new()
        .with_logits(true)
        .init(&device);
    let mut losses = Vec::new();
    for epoch in 0..cfg.epochs {
        let order = shuffled(
            usable.len(),
            cfg.seed ^ (epoch as u64).wrapping_mul(0x1234_5678_9ABC_DEF1),
        );
        let (mut total, mut batches) = (0.0f32, 0);
        for chunk in order.chunks(cfg.batch.max(1)) {
            let batch: Vec<&Sample> = chunk.iter().map(|&i| usable[i]).collect();
            let x = norm.tensor::<Train>(&batch, &device);
            let dir: Vec<i64> = batch
                .iter()
                .map(|s| direction_class(s.direction).unwrap_or(0) as i64)
                .collect();
            let first: Vec<i64> = batch.iter().map(|s| i64::from(s.target_first)).collect();
            let n = batch.len();
            let dir = Tensor::<Train, 1, Int>::from_data(TensorData::new(dir, [n]), &device);
            let first = Tensor::<Train, 1, Int>::from_data(TensorData::new(first, [n]), &device);
            let (dir_logits, first_logits) = net.forward(x);
            let loss = ce.forward(dir_logits, dir) + bce.forward(first_logits, first);
            total += loss.clone().into_scalar();
            batches += 1;
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(cfg.learning_rate, net, grads);
        }
        losses.push(total / batches.max(1) as f32);
    }
    IntentModel {
        net: net.valid(),
        norm,
        config: *cfg,
        losses,
    }
}

impl IntentModel {
    /// The network's intentions for `samples`, in order.
    pub fn predict(&self, samples: &[Sample]) -> Vec<Intention> {
        let device = Default::default();
        let mut out = Vec::with_capacity(samples.len());
        for chunk in samples.chunks(256) {
            let refs: Vec<&Sample> = chunk.iter().collect();
            let (dir, first) = self.net.forward(self.norm.tensor::<Infer>(&refs, &device));
            let dir: Vec<f32> = softmax(dir, 1).into_data().to_vec().unwrap_or_default();
            let first: Vec<f32> = sigmoid(first).into_data().to_vec().unwrap_or_default();
            for (i, p) in first.iter().enumerate() {
                out.push(Intention {
                    direction: [dir[3 * i], dir[3 * i + 1], dir[3 * i + 2]],
                    first: *p,
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::samples::{SampleConfig, samples_of, tests::crossing};
    use crate::types::RecordingId;

    fn samples() -> Vec<Sample> {
        samples_of(RecordingId(1), &crossing(), &SampleConfig::default())
    }

    fn quick() -> IntentTrainConfig {
        IntentTrainConfig {
            hidden: 16,
            epochs: 60,
            batch: 8,
            learning_rate: 1e-2,
            ..IntentTrainConfig::default()
        }
    }

    #[test]
    fn learns_who_turns_and_who_goes_first_on_a_crossing() {
        let s = samples();
        let model = train(&s, &quick());
        assert!(
            model.losses.last() < model.losses.first(),
            "{:?}",
            model.losses
        );
        let got = model.predict(&s);
        assert_eq!(got.len(), s.len());
        for (p, x) in got.iter().zip(&s) {
            assert_eq!(p.most_likely(), x.direction, "{p:?}");
            assert_eq!(p.first > 0.5, x.target_first, "{p:?}");
            let total: f32 = p.direction.iter().sum();
            assert!((total - 1.0).abs() < 1e-4);
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_model() {
        let s = samples();
        let cfg = IntentTrainConfig {
            epochs: 3,
            ..quick()
        };
        let a = train(&s, &cfg).predict(&s);
        let b = train(&s, &cfg).predict(&s);
        assert_eq!(a, b);
        let c = train(&s, &IntentTrainConfig { seed: 8, ..cfg }).predict(&s);
        assert_ne!(a, c);
    }
}
