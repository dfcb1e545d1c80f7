//! The intention network: an LSTM over both vehicles' recent states (the features of
//! [`super::features`]) predicting the target's direction (GS / TL / TR) and whether it
//! goes through the conflict point first (the paper's intention and yield), trained with
//! burn on the CPU. The last hidden state feeds two linear heads: three direction logits
//! and one yield logit.

use super::features::{self, FEATURES, Normalisation};
pub use super::samples::DIRECTIONS;
use super::samples::{Sample, Split, first_per_target, split_of, thinned};
use burn::backend::{Autodiff, NdArray};
use burn::module::{AutodiffModule, Module};
use burn::nn::loss::{BinaryCrossEntropyLossConfig, CrossEntropyLossConfig};
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig};
use burn::optim::{AdamConfig, GradientsParams, Optimizer};
use burn::tensor::activation::{sigmoid, softmax};
use burn::tensor::backend::Backend;
use burn::tensor::{Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use urbanflow::types::Maneuver;

pub(crate) type Train = Autodiff<NdArray<f32>>;
pub(crate) type Infer = NdArray<f32>;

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

    /// `x`: [batch, steps, FEATURES] and the lane prior's log-probabilities [batch, 3] →
    /// direction logits [batch, 3] (corrections to the prior), yield logits [batch].
    fn forward(&self, x: Tensor<B, 3>, prior: Tensor<B, 2>) -> (Tensor<B, 2>, Tensor<B, 1>) {
        let [b, t, _] = x.dims();
        let (out, _) = self.lstm.forward(x, None);
        let hidden = out.dims()[2];
        let last = out.slice([0..b, t - 1..t]).reshape([b, hidden]);
        let direction = self.direction.forward(last.clone()) + prior;
        let first = self.first.forward(last).reshape([b]);
        (direction, first)
    }
}

/// How the intention network is trained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IntentTrainConfig {
    pub seed: u64,
    pub hidden: usize,
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f64,
    /// Training samples are thinned where the target stands ([`thinned`]): one kept per
    /// `thin_m` metres moved (0: all kept), at least every `thin_max_skip`-th.
    #[serde(default)]
    pub thin_m: f64,
    #[serde(default)]
    pub thin_max_skip: usize,
    /// L2 penalty on the weights (added to their gradients), against memorising the
    /// few hundred drivers of a training set.
    #[serde(default)]
    pub weight_decay: f64,
    /// When 2 or more: the share of the network's corrections to the lane prior that
    /// is kept ([`IntentModel::direction_shrink`]) is chosen on every `shrink_every`-th
    /// training recording, held out of a first training; 0 (model files from before):
    /// all of them kept.
    #[serde(default)]
    pub shrink_every: usize,
}

impl Default for IntentTrainConfig {
    fn default() -> Self {
        IntentTrainConfig {
            seed: 7,
            // A training set holds a few hundred drivers: a small network, few epochs,
            // weight decay and thinned samples keep it from learning them one by one
            // (docs/decisions/0023 and 0024 have the runs behind these).
            hidden: 32,
            epochs: 4,
            batch: 64,
            learning_rate: 2e-3,
            weight_decay: 0.01,
            thin_m: 2.0,
            thin_max_skip: 6,
            shrink_every: 4,
        }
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
    /// The share of its corrections to the lane prior's log-probabilities that the
    /// direction keeps while the target is not yet in the intersection box, 0 (the lane
    /// prior) to 1 (the network as trained): on a few hundred drivers the corrections
    /// fit the training drivers better than new ones.
    pub direction_shrink: f32,
    /// The same share for a target inside the box, where its heading already shows
    /// where it turns.
    pub direction_shrink_in_box: f32,
}

/// Whether the target's last state is inside the intersection box (road section 0).
pub fn in_box(s: &Sample) -> bool {
    s.target_history
        .last()
        .and_then(|x| x.road)
        .is_some_and(|r| r.section_id.0 == 0)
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

/// Trains on `samples` (those whose direction the network predicts), deterministically
/// for a given seed.
pub fn train(samples: &[&Sample], cfg: &IntentTrainConfig) -> IntentModel {
    let device = Default::default();
    let mut net = {
        let _guard = features::training_lock();
        <Train as Backend>::seed(&device, cfg.seed);
        let net = IntentNet::<Train>::new(cfg.hidden, &device);
        // One pass draws every weight while the lock is held.
        let _ = net.forward(
            Tensor::zeros([1, 1, FEATURES], &device),
            Tensor::zeros([1, 3], &device),
        );
        net
    };
    let usable: Vec<&Sample> = samples
        .iter()
        .copied()
        .filter(|s| direction_class(s.direction).is_some())
        .collect();
    // The statistics of every usable sample, as the trajectory networks have them: a
    // model file holds one normalisation for all its networks.
    let norm = Normalisation::of(&usable);
    let usable = if cfg.thin_m > 0.0 {
        thinned(&usable, cfg.thin_m, cfg.thin_max_skip)
    } else {
        usable
    };
    let mut optim = AdamConfig::new()
        .with_weight_decay(
            (cfg.weight_decay > 0.0)
                .then(|| burn::optim::decay::WeightDecayConfig::new(cfg.weight_decay as f32)),
        )
        .init();
    let ce = CrossEntropyLossConfig::new().init(&device);
    let bce = BinaryCrossEntropyLossConfig::new()
        .with_logits(true)
        .init(&device);
    let mut losses = Vec::new();
    for epoch in 0..cfg.epochs {
        let order = features::epoch_order(usable.len(), cfg.seed, epoch);
        let lr = features::learning_rate(cfg.learning_rate, epoch, cfg.epochs);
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
            let (dir_logits, first_logits) =
                net.forward(x, norm.lane_prior::<Train>(&batch, &device));
            let loss = ce.forward(dir_logits, dir) + bce.forward(first_logits, first);
            total += loss.clone().into_scalar();
            batches += 1;
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(lr, net, grads);
        }
        losses.push(total / batches.max(1) as f32);
        tracing::debug!(
            network = "intention",
            epoch,
            loss = total / batches.max(1) as f32,
            "epoch"
        );
    }
    IntentModel {
        net: net.valid(),
        norm,
        config: *cfg,
        losses,
        direction_shrink: 1.0,
        direction_shrink_in_box: 1.0,
    }
}

/// The candidates for [`IntentModel::direction_shrink`].
const SHRINK_STEPS: usize = 10;

/// Trains on `samples` as [`train`] does, the shares of the direction's corrections kept
/// chosen first ([`IntentTrainConfig::shrink_every`]): a network trained without every
/// `shrink_every`-th recording scores each candidate share on those recordings
/// ([`best_shrinks`]); the best shares go to the network trained on all of them. With
/// fewer than two recordings on either side, every correction is kept.
pub fn train_shrunk(samples: &[&Sample], cfg: &IntentTrainConfig) -> IntentModel {
    let mut ids: Vec<_> = samples.iter().map(|s| s.recording).collect();
    ids.sort();
    ids.dedup();
    let held: std::collections::BTreeSet<_> = split_of(&ids, cfg.shrink_every)
        .into_iter()
        .filter(|&(_, split)| split == Split::Test)
        .map(|(id, _)| id)
        .collect();
    let (check, fit): (Vec<&Sample>, Vec<&Sample>) =
        samples.iter().partition(|s| held.contains(&s.recording));
    let (shrink, in_box) = if cfg.shrink_every < 2 || held.len() < 2 || ids.len() - held.len() < 2 {
        (1.0, 1.0)
    } else {
        best_shrinks(&train(&fit, cfg), &check)
    };
    tracing::info!(
        shrink,
        in_box,
        checked_on = held.len(),
        "share of the direction's corrections kept"
    );
    let mut model = train(samples, cfg);
    model.direction_shrink = shrink;
    model.direction_shrink_in_box = in_box;
    model
}

/// The shares (of `0, 1/SHRINK_STEPS, …, 1`) that score best on `check`, the smaller on
/// a tie: before the box, per target as the evaluation has it (each target's first
/// sample in each 10 m band up to 60 m before its stop line); in the box, per sample.
fn best_shrinks(model: &IntentModel, check: &[&Sample]) -> (f32, f32) {
    let check: Vec<&Sample> = check
        .iter()
        .copied()
        .filter(|s| direction_class(s.direction).is_some())
        .collect();
    let (approaching, inside) = scored_samples(&check);
    let mut best = [(0usize, 1.0f32); 2];
    for step in 0..=SHRINK_STEPS {
        let shrink = step as f32 / SHRINK_STEPS as f32;
        let got = model.predict_shrunk(&check, shrink, shrink);
        for (b, which) in best.iter_mut().zip([&approaching, &inside]) {
            let hits = which
                .iter()
                .filter(|&&i| got[i].most_likely() == check[i].direction)
                .count();
            if step == 0 || hits > b.0 {
                *b = (hits, shrink);
            }
        }
        tracing::debug!(
            shrink,
            approaching = approaching.len(),
            inside = inside.len(),
            "direction on the recordings held out for the shrink"
        );
    }
    (best[0].1, best[1].1)
}

/// The samples each share is scored on: before the box, each target's first sample in
/// each 10 m band up to 60 m before its stop line; inside it, every sample (indices
/// into `samples`).
fn scored_samples(samples: &[&Sample]) -> (Vec<usize>, Vec<usize>) {
    let approaching = (0..6)
        .flat_map(|k| {
            let (lo, hi) = (10.0 * k as f64, 10.0 * (k + 1) as f64);
            first_per_target(samples, |s| {
                !in_box(s) && s.to_stop_line_m.is_some_and(|d| d >= lo && d < hi)
            })
        })
        .collect();
    let inside = (0..samples.len()).filter(|&i| in_box(samples[i])).collect();
    (approaching, inside)
}

impl IntentModel {
    /// The network's intentions for `samples`, in order.
    pub fn predict(&self, samples: &[&Sample]) -> Vec<Intention> {
        self.predict_shrunk(samples, self.direction_shrink, self.direction_shrink_in_box)
    }

    /// The intentions with `shrink` of the direction's corrections kept before the box
    /// and `shrink_in_box` inside it.
    fn predict_shrunk(
        &self,
        samples: &[&Sample],
        shrink: f32,
        shrink_in_box: f32,
    ) -> Vec<Intention> {
        let device = Default::default();
        let mut out = Vec::with_capacity(samples.len());
        for chunk in samples.chunks(256) {
            let prior = self.norm.lane_prior::<Infer>(chunk, &device);
            let (dir, first) = self
                .net
                .forward(self.norm.tensor::<Infer>(chunk, &device), prior.clone());
            let dir = if shrink == 1.0 && shrink_in_box == 1.0 {
                dir
            } else {
                let shares: Vec<f32> = chunk
                    .iter()
                    .flat_map(|s| [if in_box(s) { shrink_in_box } else { shrink }; 3])
                    .collect();
                let shares = Tensor::<Infer, 2>::from_data(
                    TensorData::new(shares, [chunk.len(), 3]),
                    &device,
                );
                (dir - prior.clone()) * shares + prior
            };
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

    /// The network's weights (burn's binary record at full precision).
    pub fn weights(&self) -> Result<Vec<u8>, burn::record::RecorderError> {
        features::weights_of(&self.net)
    }

    /// A network saved by [`IntentModel::weights`] with the normalisation and
    /// configuration it was trained with.
    pub fn from_weights(
        bytes: Vec<u8>,
        norm: Normalisation,
        config: IntentTrainConfig,
        direction_shrink: f32,
        direction_shrink_in_box: f32,
    ) -> Result<IntentModel, burn::record::RecorderError> {
        let net = features::with_weights(
            IntentNet::<Infer>::new(config.hidden, &Default::default()),
            bytes,
        )?;
        Ok(IntentModel {
            net,
            norm,
            config,
            losses: Vec::new(),
            direction_shrink,
            direction_shrink_in_box,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::{SampleConfig, samples_of, tests::crossing};
    use urbanflow::types::RecordingId;

    fn owned() -> Vec<Sample> {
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
        let owned = owned();
        let s: Vec<&Sample> = owned.iter().collect();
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
    fn shrunk_to_nothing_the_direction_is_what_the_lane_says() {
        let owned = owned();
        let s: Vec<&Sample> = owned.iter().collect();
        let mut model = train(&s, &quick());
        model.direction_shrink = 0.0;
        model.direction_shrink_in_box = 0.0;
        let got = model.predict(&s);
        let prior: Vec<f32> = burn::tensor::activation::softmax(
            model.norm.lane_prior::<Infer>(&s, &Default::default()),
            1,
        )
        .into_data()
        .to_vec()
        .unwrap();
        for (i, p) in got.iter().enumerate() {
            for k in 0..3 {
                assert!((p.direction[k] - prior[3 * i + k]).abs() < 1e-5, "{p:?}");
            }
        }
        // The yield head is not shrunk: it still knows who went first.
        for (p, x) in got.iter().zip(&s) {
            assert_eq!(p.first > 0.5, x.target_first, "{p:?}");
        }
    }

    #[test]
    fn the_shrink_is_chosen_where_it_scores_best_and_kept_whole_without_recordings_to_check() {
        let owned = owned();
        let s: Vec<&Sample> = owned.iter().collect();
        let model = train(&s, &quick());
        let (firsts, inside) = scored_samples(&s);
        assert!(!firsts.is_empty() && !inside.is_empty());
        let mut m = IntentModel::from_weights(
            model.weights().unwrap(),
            model.norm.clone(),
            model.config,
            1.0,
            1.0,
        )
        .unwrap();
        let mut score = |shrink: f32, shrink_in_box: f32, which: &[usize]| {
            m.direction_shrink = shrink;
            m.direction_shrink_in_box = shrink_in_box;
            let got = m.predict(&s);
            which
                .iter()
                .filter(|&&i| got[i].most_likely() == s[i].direction)
                .count()
        };
        let (best, best_in_box) = best_shrinks(&model, &s);
        assert!((0.0..=1.0).contains(&best) && (0.0..=1.0).contains(&best_in_box));
        let at_best = score(best, best_in_box, &firsts);
        let at_best_in_box = score(best, best_in_box, &inside);
        for step in 0..=SHRINK_STEPS {
            let shrink = step as f32 / SHRINK_STEPS as f32;
            // Each share acts on its own samples only.
            assert_eq!(score(shrink, best_in_box, &inside), at_best_in_box);
            assert_eq!(score(best, shrink, &firsts), at_best);
            let here = score(shrink, best_in_box, &firsts);
            assert!(at_best >= here, "{best}: {at_best} < {shrink}: {here}");
            if shrink < best {
                assert!(here < at_best, "a smaller share scores as well: {shrink}");
            }
            let here = score(best, shrink, &inside);
            assert!(
                at_best_in_box >= here,
                "in the box {best_in_box}: {at_best_in_box} < {shrink}: {here}"
            );
            if shrink < best_in_box {
                assert!(
                    here < at_best_in_box,
                    "a smaller share scores as well in the box: {shrink}"
                );
            }
        }
        // One recording: nothing to hold out, every correction kept.
        let whole = train_shrunk(&s, &quick());
        assert_eq!(
            (whole.direction_shrink, whole.direction_shrink_in_box),
            (1.0, 1.0)
        );
    }

    #[test]
    fn the_same_seed_gives_the_same_model() {
        let owned = owned();
        let s: Vec<&Sample> = owned.iter().collect();
        let cfg = IntentTrainConfig {
            epochs: 3,
            ..quick()
        };
        let model = train(&s, &cfg);
        let a = model.predict(&s);
        let b = train(&s, &cfg).predict(&s);
        assert_eq!(a, b);
        // Saved and loaded, the network answers the same.
        let back =
            IntentModel::from_weights(model.weights().unwrap(), model.norm.clone(), cfg, 1.0, 1.0)
                .unwrap()
                .predict(&s);
        assert_eq!(a, back);
        let c = train(&s, &IntentTrainConfig { seed: 8, ..cfg }).predict(&s);
        assert_ne!(a, c);
    }
}
