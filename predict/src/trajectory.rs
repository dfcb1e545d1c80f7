//! The trajectory networks, in the paper's three variants: an LSTM over both vehicles'
//! recent states ([`super::features`]) whose last hidden state, with what the variant
//! adds, goes through a hidden layer to the target's future positions at 10 Hz.
//!
//! - `Plain`: the histories only;
//! - `Intention`: plus the target's direction as a one-hot vector (the true one while
//!   training; the intention network's most likely one when predicting);
//! - `IntentionReference`: plus the reference path of that direction through the site
//!   ([`super::reference`]): its points every 4 m ahead of the target, relative to it.
//!
//! The network predicts the future in the approach frame, relative to the target's
//! position at `t0`, as a correction to the constant-velocity extrapolation (in units of
//! 2 m): a network that has learnt nothing starts as the baseline.

use super::baselines::TrajectoryPredictor;
use super::features::{self, ApproachFrame, FEATURES, Normalisation};
use super::intent::{Infer, IntentModel, Train, direction_class};
use super::samples::{DIRECTIONS, DT_S, REFERENCE_POINTS, Sample};
use burn::module::{AutodiffModule, Module};
use burn::nn::loss::{MseLoss, Reduction};
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig, Relu};
use burn::optim::{AdamConfig, GradientsParams, Optimizer};
use burn::tensor::backend::Backend;
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// The scale of the network's outputs, m.
const OUTPUT_SCALE_M: f64 = 2.0;
/// The scale of the reference points' offsets, m.
const REFERENCE_SCALE_M: f64 = 20.0;

/// Which of the paper's three trajectory networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    Plain,
    Intention,
    IntentionReference,
}

impl Variant {
    pub const ALL: [Variant; 3] = [
        Variant::Plain,
        Variant::Intention,
        Variant::IntentionReference,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Variant::Plain => "LSTM",
            Variant::Intention => "LSTM + intention",
            Variant::IntentionReference => "LSTM + intention + ref",
        }
    }

    /// Inputs beside the LSTM's last hidden state.
    fn extra_len(self) -> usize {
        match self {
            Variant::Plain => 0,
            Variant::Intention => DIRECTIONS.len(),
            Variant::IntentionReference => DIRECTIONS.len() + 2 * REFERENCE_POINTS,
        }
    }
}

#[derive(Module, Debug)]
struct TrajectoryNet<B: Backend> {
    lstm: Lstm<B>,
    mid: Linear<B>,
    relu: Relu,
    out: Linear<B>,
}

impl<B: Backend> TrajectoryNet<B> {
    fn new(hidden: usize, extra: usize, horizon_len: usize, device: &B::Device) -> Self {
        TrajectoryNet {
            lstm: LstmConfig::new(FEATURES, hidden, true).init(device),
            mid: LinearConfig::new(hidden + extra, 2 * hidden).init(device),
            relu: Relu::new(),
            out: LinearConfig::new(2 * hidden, 2 * horizon_len).init(device),
        }
    }

    /// `x`: [batch, steps, FEATURES], `extra`: [batch, extra] → [batch, 2 × horizon].
    fn forward(&self, x: Tensor<B, 3>, extra: Option<Tensor<B, 2>>) -> Tensor<B, 2> {
        let [b, t, _] = x.dims();
        let (out, _) = self.lstm.forward(x, None);
        let hidden = out.dims()[2];
        let last = out.slice([0..b, t - 1..t]).reshape([b, hidden]);
        let input = match extra {
            Some(e) => Tensor::cat(vec![last, e], 1),
            None => last,
        };
        self.out.forward(self.relu.forward(self.mid.forward(input)))
    }
}

/// How a trajectory network is trained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryTrainConfig {
    pub seed: u64,
    pub hidden: usize,
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f64,
}

impl Default for TrajectoryTrainConfig {
    fn default() -> Self {
        TrajectoryTrainConfig {
            seed: 7,
            hidden: 64,
            epochs: 12,
            batch: 64,
            learning_rate: 2e-3,
        }
    }
}

/// A trained trajectory network.
pub struct TrajectoryModel {
    net: TrajectoryNet<Infer>,
    pub variant: Variant,
    pub norm: Normalisation,
    pub config: TrajectoryTrainConfig,
    /// Future positions it predicts (every 0.1 s).
    pub horizon_len: usize,
    /// Mean training loss of each epoch.
    pub losses: Vec<f32>,
}

/// The constant-velocity displacement of the target after `k` steps, approach frame.
fn cv_local(s: &Sample, frame: &ApproachFrame, k: usize) -> [f64; 2] {
    let now = s.t0();
    let t = k as f64 * DT_S;
    frame.to_local([now.vx_mps * t, now.vy_mps * t])
}

/// The training targets [batch, 2 × horizon]: the future relative to `t0` in the
/// approach frame, less the constant-velocity displacement, in output units.
fn target_tensor<B: Backend>(
    samples: &[&Sample],
    horizon: usize,
    device: &B::Device,
) -> Tensor<B, 2> {
    let mut data = Vec::with_capacity(samples.len() * 2 * horizon);
    for s in samples {
        let frame = ApproachFrame::of(&s.context);
        let now = s.t0();
        for k in 1..=horizon {
            let p = s.target_future[k - 1];
            let rel = frame.to_local([p[0] - now.x_m, p[1] - now.y_m]);
            let cv = cv_local(s, &frame, k);
            data.push(((rel[0] - cv[0]) / OUTPUT_SCALE_M) as f32);
            data.push(((rel[1] - cv[1]) / OUTPUT_SCALE_M) as f32);
        }
    }
    Tensor::from_data(TensorData::new(data, [samples.len(), 2 * horizon]), device)
}

/// What a variant adds for each sample, given the direction (an index of
/// [`DIRECTIONS`]) it is told: the one-hot direction and, for the third variant, the
/// reference points relative to the target (zeros where the site has no such path).
fn extra_tensor<B: Backend>(
    variant: Variant,
    samples: &[&Sample],
    directions: &[usize],
    device: &B::Device,
) -> Option<Tensor<B, 2>> {
    let len = variant.extra_len();
    if len == 0 {
        return None;
    }
    let mut data = Vec::with_capacity(samples.len() * len);
    for (s, &d) in samples.iter().zip(directions) {
        for k in 0..DIRECTIONS.len() {
            data.push(if k == d { 1.0 } else { 0.0 });
        }
        if variant == Variant::IntentionReference {
            let frame = ApproachFrame::of(&s.context);
            let now = s.t0();
            match &s.context.references[d] {
                Some(points) => {
                    for p in points {
                        let rel = frame.to_local([p[0] - now.x_m, p[1] - now.y_m]);
                        data.push((rel[0] / REFERENCE_SCALE_M) as f32);
                        data.push((rel[1] / REFERENCE_SCALE_M) as f32);
                    }
                }
                None => data.extend(std::iter::repeat_n(0.0, 2 * REFERENCE_POINTS)),
            }
        }
    }
    Some(Tensor::from_data(
        TensorData::new(data, [samples.len(), len]),
        device,
    ))
}

/// Trains a `variant` on `samples` (those with a future of `horizon_len` steps and a
/// direction the networks know), told the true directions, deterministically for a seed.
pub fn train(
    samples: &[&Sample],
    variant: Variant,
    horizon_len: usize,
    cfg: &TrajectoryTrainConfig,
) -> TrajectoryModel {
    let device = Default::default();
    let mut net = {
        let _guard = features::training_lock();
        <Train as Backend>::seed(&device, cfg.seed);
        let net =
            TrajectoryNet::<Train>::new(cfg.hidden, variant.extra_len(), horizon_len, &device);
        // One pass draws every weight while the lock is held.
        let extra = (variant.extra_len() > 0)
            .then(|| Tensor::<Train, 2>::zeros([1, variant.extra_len()], &device));
        let _ = net.forward(Tensor::zeros([1, 1, FEATURES], &device), extra);
        net
    };
    let usable: Vec<&Sample> = samples
        .iter()
        .copied()
        .filter(|s| s.target_future.len() >= horizon_len && direction_class(s.direction).is_some())
        .collect();
    let norm = Normalisation::of(&usable);
    let mut optim = AdamConfig::new().init();
    let mse = MseLoss::new();
    let mut losses = Vec::new();
    for epoch in 0..cfg.epochs {
        let order = features::epoch_order(usable.len(), cfg.seed, epoch);
        let lr = features::learning_rate(cfg.learning_rate, epoch, cfg.epochs);
        let (mut total, mut batches) = (0.0f32, 0);
        for chunk in order.chunks(cfg.batch.max(1)) {
            let batch: Vec<&Sample> = chunk.iter().map(|&i| usable[i]).collect();
            let directions: Vec<usize> = batch
                .iter()
                .map(|s| direction_class(s.direction).unwrap_or(0))
                .collect();
            let x = norm.tensor::<Train>(&batch, &device);
            let extra = extra_tensor::<Train>(variant, &batch, &directions, &device);
            let y = target_tensor::<Train>(&batch, horizon_len, &device);
            let loss = mse.forward(net.forward(x, extra), y, Reduction::Mean);
            total += loss.clone().into_scalar();
            batches += 1;
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            net = optim.step(lr, net, grads);
        }
        losses.push(total / batches.max(1) as f32);
        tracing::debug!(
            network = variant.name(),
            epoch,
            loss = total / batches.max(1) as f32,
            "epoch"
        );
    }
    TrajectoryModel {
        net: net.valid(),
        variant,
        norm,
        config: *cfg,
        horizon_len,
        losses,
    }
}

impl TrajectoryModel {
    /// The target's predicted world positions for each sample, told its direction (an
    /// index of [`DIRECTIONS`]; the plain variant ignores it), `steps` ≤ the horizon.
    pub fn predict(
        &self,
        samples: &[&Sample],
        directions: &[usize],
        steps: usize,
    ) -> Vec<Vec<[f64; 2]>> {
        let device = Default::default();
        let steps = steps.min(self.horizon_len);
        let mut out = Vec::with_capacity(samples.len());
        for (chunk, dirs) in samples.chunks(256).zip(directions.chunks(256)) {
            let x = self.norm.tensor::<Infer>(chunk, &device);
            let extra = extra_tensor::<Infer>(self.variant, chunk, dirs, &device);
            let y: Vec<f32> = self
                .net
                .forward(x, extra)
                .into_data()
                .to_vec()
                .unwrap_or_default();
            for (i, s) in chunk.iter().enumerate() {
                let frame = ApproachFrame::of(&s.context);
                let now = s.t0();
                let row = &y[i * 2 * self.horizon_len..];
                out.push(
                    (1..=steps)
                        .map(|k| {
                            let cv = cv_local(s, &frame, k);
                            let local = [
                                cv[0] + f64::from(row[2 * (k - 1)]) * OUTPUT_SCALE_M,
                                cv[1] + f64::from(row[2 * (k - 1) + 1]) * OUTPUT_SCALE_M,
                            ];
                            let w = frame.to_world(local);
                            [now.x_m + w[0], now.y_m + w[1]]
                        })
                        .collect(),
                );
            }
        }
        out
    }

    /// The network's weights (burn's binary record at full precision).
    pub fn weights(&self) -> Result<Vec<u8>, burn::record::RecorderError> {
        features::weights_of(&self.net)
    }

    /// A network saved by [`TrajectoryModel::weights`].
    pub fn from_weights(
        bytes: Vec<u8>,
        variant: Variant,
        norm: Normalisation,
        config: TrajectoryTrainConfig,
        horizon_len: usize,
    ) -> Result<TrajectoryModel, burn::record::RecorderError> {
        let device = Default::default();
        let net = features::with_weights(
            TrajectoryNet::<Infer>::new(config.hidden, variant.extra_len(), horizon_len, &device),
            bytes,
        )?;
        Ok(TrajectoryModel {
            net,
            variant,
            norm,
            config,
            horizon_len,
            losses: Vec::new(),
        })
    }
}

/// Where a network variant with an intention input gets it from.
#[derive(Clone, Copy)]
pub enum IntentionSource<'a> {
    /// The intention network's most likely direction.
    Predicted(&'a IntentModel),
    /// The direction the target took (an upper bound: what a perfect intention gives).
    Truth,
}

/// A trajectory network as a [`TrajectoryPredictor`].
pub struct LstmPredictor<'a> {
    pub name: String,
    pub model: &'a TrajectoryModel,
    pub intention: IntentionSource<'a>,
}

impl LstmPredictor<'_> {
    fn directions(&self, samples: &[&Sample]) -> Vec<usize> {
        match self.intention {
            _ if self.model.variant == Variant::Plain => vec![0; samples.len()],
            IntentionSource::Truth => samples
                .iter()
                .map(|s| direction_class(s.direction).unwrap_or(0))
                .collect(),
            IntentionSource::Predicted(m) => m
                .predict(samples)
                .iter()
                .map(|i| direction_class(i.most_likely()).unwrap_or(0))
                .collect(),
        }
    }
}

impl TrajectoryPredictor for LstmPredictor<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, sample: &Sample, steps: usize) -> Vec<[f64; 2]> {
        self.predict_many(&[sample], steps)
            .pop()
            .unwrap_or_default()
    }

    fn predict_many(&self, samples: &[&Sample], steps: usize) -> Vec<Vec<[f64; 2]>> {
        let dirs = self.directions(samples);
        self.model.predict(samples, &dirs, steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baselines::ConstantVelocity;
    use crate::metrics::trajectory_errors;
    use crate::samples::{SampleConfig, samples_of, tests::crossing};
    use urbanflow::types::RecordingId;

    fn quick() -> TrajectoryTrainConfig {
        TrajectoryTrainConfig {
            hidden: 16,
            epochs: 40,
            batch: 8,
            learning_rate: 1e-2,
            ..TrajectoryTrainConfig::default()
        }
    }

    /// The crossing with car 2 braking to a stop: constant velocity overshoots, a network
    /// can learn the deceleration from the history's speeds.
    fn braking() -> Vec<Sample> {
        let mut rec = crossing();
        for p in rec.points.iter_mut().filter(|p| p.track_id.0 == 2) {
            let t = f64::from(p.frame) / 30.0;
            // v = 10 − t (m/s) until it stops at t = 10 s.
            let t = t.min(10.0);
            p.y_m = -80.0 + 10.0 * t - 0.5 * t * t;
            p.vy_mps = 10.0 - t;
        }
        samples_of(RecordingId(1), &rec, &SampleConfig::default())
    }

    #[test]
    fn every_variant_learns_and_beats_constant_velocity_on_braking() {
        let owned = braking();
        let s: Vec<&Sample> = owned.iter().collect();
        let cv = trajectory_errors(&ConstantVelocity, &owned)
            .at(3.0)
            .unwrap()
            .ade_m;
        for variant in Variant::ALL {
            let model = train(&s, variant, 30, &quick());
            assert!(
                model.losses.last() < model.losses.first(),
                "{variant:?}: {:?}",
                model.losses
            );
            let p = LstmPredictor {
                name: variant.name().into(),
                model: &model,
                intention: IntentionSource::Truth,
            };
            let e = trajectory_errors(&p, &owned).at(3.0).unwrap().ade_m;
            assert!(
                e < 0.5 * cv,
                "{variant:?}: ADE {e} against constant velocity {cv}"
            );
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_model_and_weights_round_trip() {
        let owned = braking();
        let s: Vec<&Sample> = owned.iter().collect();
        let cfg = TrajectoryTrainConfig {
            epochs: 2,
            ..quick()
        };
        let dirs = vec![1; s.len()];
        let a = train(&s, Variant::IntentionReference, 30, &cfg);
        // Loading a model draws from the process's generator: a server or a test loading
        // models on another thread meanwhile must not change what the seed gives.
        let weights = a.weights().unwrap();
        use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
        let (done, loads) = (AtomicBool::new(false), AtomicUsize::new(0));
        let b = std::thread::scope(|scope| {
            scope.spawn(|| {
                while !done.load(Ordering::Relaxed) {
                    let m = TrajectoryModel::from_weights(
                        weights.clone(),
                        a.variant,
                        a.norm.clone(),
                        cfg,
                        30,
                    );
                    assert!(m.is_ok());
                    loads.fetch_add(1, Ordering::Relaxed);
                }
            });
            while loads.load(Ordering::Relaxed) == 0 {
                std::thread::yield_now();
            }
            let b = train(&s, Variant::IntentionReference, 30, &cfg);
            done.store(true, Ordering::Relaxed);
            b
        });
        assert_eq!(a.predict(&s, &dirs, 30), b.predict(&s, &dirs, 30));
        let back =
            TrajectoryModel::from_weights(a.weights().unwrap(), a.variant, a.norm.clone(), cfg, 30)
                .unwrap();
        assert_eq!(a.predict(&s, &dirs, 30), back.predict(&s, &dirs, 30));
        let c = train(
            &s,
            Variant::IntentionReference,
            30,
            &TrajectoryTrainConfig { seed: 8, ..cfg },
        );
        assert_ne!(a.predict(&s, &dirs, 30), c.predict(&s, &dirs, 30));
    }
}
