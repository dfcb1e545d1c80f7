//! How far predicted trajectories are from what happened: average and final displacement
//! errors (ADE, FDE) at each horizon and the paper's mean squared error, over samples.

use super::baselines::TrajectoryPredictor;
use super::samples::{RATE_HZ, Sample};
use serde::Serialize;

/// The horizons the figures are given at, s.
pub const HORIZONS_S: [f64; 3] = [1.0, 2.0, 3.0];

/// Errors at one horizon, metres (MSE in square metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HorizonErrors {
    pub horizon_s: f64,
    /// Mean over samples of the mean distance over the steps up to the horizon.
    pub ade_m: f64,
    /// Mean over samples of the distance at the horizon.
    pub fde_m: f64,
    /// Mean over samples and steps up to the horizon of the squared distance.
    pub mse_m2: f64,
}

/// A predictor's errors over a set of samples.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrajectoryErrors {
    pub variant: String,
    pub n_samples: usize,
    pub horizons: Vec<HorizonErrors>,
    /// ADE and FDE at 3 s (also in `horizons`), m.
    pub ade_3s_m: f64,
    pub fde_3s_m: f64,
}

impl TrajectoryErrors {
    /// The errors at `horizon_s`, when measured.
    pub fn at(&self, horizon_s: f64) -> Option<&HorizonErrors> {
        self.horizons
            .iter()
            .find(|h| (h.horizon_s - horizon_s).abs() < 1e-9)
    }
}

/// Scores `predictor` on `samples` (each with a future at least as long as the longest
/// horizon; shorter ones are skipped).
pub fn trajectory_errors(
    predictor: &dyn TrajectoryPredictor,
    samples: &[Sample],
) -> TrajectoryErrors {
    let steps: Vec<usize> = HORIZONS_S
        .iter()
        .map(|h| (h * RATE_HZ).round() as usize)
        .collect();
    let longest = *steps.iter().max().unwrap_or(&0);
    let mut sums = vec![(0.0, 0.0, 0.0); steps.len()];
    let mut n = 0;
    let usable: Vec<&Sample> = samples
        .iter()
        .filter(|s| s.target_future.len() >= longest)
        .collect();
    let predictions = predictor.predict_many(&usable, longest);
    for (s, pred) in usable.iter().zip(&predictions) {
        let d: Vec<f64> = pred
            .iter()
            .zip(&s.target_future)
            .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
            .collect();
        for (sum, &k) in sums.iter_mut().zip(&steps) {
            sum.0 += d[..k].iter().sum::<f64>() / k as f64;
            sum.1 += d[k - 1];
            sum.2 += d[..k].iter().map(|x| x * x).sum::<f64>() / k as f64;
        }
        n += 1;
    }
    let mean = |x: f64| if n == 0 { f64::NAN } else { x / n as f64 };
    let mut e = TrajectoryErrors {
        variant: predictor.name().to_string(),
        n_samples: n,
        ade_3s_m: f64::NAN,
        fde_3s_m: f64::NAN,
        horizons: HORIZONS_S
            .iter()
            .zip(&sums)
            .map(|(&horizon_s, &(a, f, m))| HorizonErrors {
                horizon_s,
                ade_m: mean(a),
                fde_m: mean(f),
                mse_m2: mean(m),
            })
            .collect(),
    };
    if let Some(h) = e.at(3.0).copied() {
        (e.ade_3s_m, e.fde_3s_m) = (h.ade_m, h.fde_m);
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::{DT_S, State};
    use urbanflow::types::{Maneuver, RecordingId, TrackId};

    /// Predicts the true future shifted by a fixed offset.
    struct Offset(f64);
    impl TrajectoryPredictor for Offset {
        fn name(&self) -> &str {
            "offset"
        }
        fn predict(&self, s: &Sample, steps: usize) -> Vec<[f64; 2]> {
            s.target_future[..steps]
                .iter()
                .enumerate()
                .map(|(k, p)| [p[0] + self.0 * (k + 1) as f64 * DT_S, p[1]])
                .collect()
        }
    }

    fn sample() -> Sample {
        let st = State {
            x_m: 0.0,
            y_m: 0.0,
            vx_mps: 1.0,
            vy_mps: 0.0,
            heading_rad: 0.0,
            road: None,
        };
        Sample {
            recording: RecordingId(1),
            pair_index: 0,
            target: TrackId(1),
            other: TrackId(2),
            t0_frame: 0,
            target_history: vec![st; 21],
            other_history: vec![st; 21],
            target_future: (1..=30).map(|k| [k as f64 * DT_S, 0.0]).collect(),
            direction: Maneuver::GoingStraight,
            target_first: true,
            to_stop_line_m: None,
            to_conflict_s: None,
            conflict_m: [0.0, 0.0],
            context: crate::samples::context_of(None, &[st], &[st]),
        }
    }

    #[test]
    fn errors_grow_with_the_horizon_as_the_offset_does() {
        // An error of 1 m per second of horizon: FDE = the horizon, ADE its mean.
        let e = trajectory_errors(&Offset(1.0), &[sample(), sample()]);
        assert_eq!(e.n_samples, 2);
        let h1 = e.at(1.0).unwrap();
        assert!((h1.fde_m - 1.0).abs() < 1e-9);
        assert!((h1.ade_m - 0.55).abs() < 1e-9, "{}", h1.ade_m); // mean of 0.1..1.0
        let h3 = e.at(3.0).unwrap();
        assert!((h3.fde_m - 3.0).abs() < 1e-9);
        assert!((h3.ade_m - 1.55).abs() < 1e-9);
        let mse: f64 = (1..=30).map(|k| (k as f64 * 0.1).powi(2)).sum::<f64>() / 30.0;
        assert!((h3.mse_m2 - mse).abs() < 1e-9);
        // The truth itself is perfect; the constant velocity is perfect on a straight line.
        let zero = trajectory_errors(&Offset(0.0), &[sample()]);
        assert_eq!(zero.at(3.0).unwrap().fde_m, 0.0);
        let cv = trajectory_errors(&crate::baselines::ConstantVelocity, &[sample()]);
        assert!(cv.at(3.0).unwrap().ade_m < 1e-9);
        // No samples: NaN, not zero.
        assert!(
            trajectory_errors(&Offset(0.0), &[])
                .at(1.0)
                .unwrap()
                .ade_m
                .is_nan()
        );
    }
}
