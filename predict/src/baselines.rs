//! The kinematic baselines the learned models are measured against: constant velocity
//! and constant turn rate and speed (CTRV), from the target's last observed states.

use super::samples::{DT_S, Sample};
use urbanflow::geometry::wrap_angle;

/// A trajectory predictor: the target's positions at `t0 + DT_S`, `t0 + 2 DT_S`, … for
/// `steps` steps.
pub trait TrajectoryPredictor {
    fn name(&self) -> &str;
    fn predict(&self, sample: &Sample, steps: usize) -> Vec<[f64; 2]>;
    /// The predictions for many samples, in order (networks run them in batches).
    fn predict_many(&self, samples: &[&Sample], steps: usize) -> Vec<Vec<[f64; 2]>> {
        samples.iter().map(|s| self.predict(s, steps)).collect()
    }
}

/// Keeps the last velocity.
pub struct ConstantVelocity;

impl TrajectoryPredictor for ConstantVelocity {
    fn name(&self) -> &str {
        "constant velocity"
    }

    fn predict(&self, sample: &Sample, steps: usize) -> Vec<[f64; 2]> {
        let s = sample.t0();
        (1..=steps)
            .map(|k| {
                let t = k as f64 * DT_S;
                [s.x_m + s.vx_mps * t, s.y_m + s.vy_mps * t]
            })
            .collect()
    }
}

/// Keeps the last speed and the turn rate of the last `window_s` (heading change over
/// time; a stopped vehicle stays where it is).
pub struct ConstantTurnRate {
    pub window_s: f64,
}

impl Default for ConstantTurnRate {
    fn default() -> Self {
        ConstantTurnRate { window_s: 0.5 }
    }
}

impl TrajectoryPredictor for ConstantTurnRate {
    fn name(&self) -> &str {
        "constant turn rate"
    }

    fn predict(&self, sample: &Sample, steps: usize) -> Vec<[f64; 2]> {
        let h = &sample.target_history;
        let now = sample.t0();
        let back = ((self.window_s / DT_S).round() as usize).clamp(1, h.len() - 1);
        let before = &h[h.len() - 1 - back];
        let speed = now.speed_mps();
        // Headings of slow vehicles are noise: no turning below 1 m/s.
        let omega = if speed > 1.0 && before.speed_mps() > 1.0 {
            wrap_angle(now.heading_rad - before.heading_rad) / (back as f64 * DT_S)
        } else {
            0.0
        };
        // Moving along the velocity's direction (the heading can lag it).
        let mut theta = if speed > 0.1 {
            now.vy_mps.atan2(now.vx_mps)
        } else {
            now.heading_rad
        };
        let (mut x, mut y) = (now.x_m, now.y_m);
        (0..steps)
            .map(|_| {
                // The mid-point rule over each step: exact enough at 0.1 s.
                let mid = theta + 0.5 * omega * DT_S;
                x += speed * DT_S * mid.cos();
                y += speed * DT_S * mid.sin();
                theta += omega * DT_S;
                [x, y]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::State;
    use urbanflow::types::{Maneuver, RecordingId, TrackId};

    /// A vehicle on a circle of radius 20 m at 10 m/s (0.5 rad/s, counter-clockwise),
    /// observed for 2 s up to the angle 0.
    fn on_circle() -> (Sample, Vec<[f64; 2]>) {
        let (r, w) = (20.0, 0.5);
        let at = |t: f64| {
            let a = w * t - std::f64::consts::FRAC_PI_2;
            State {
                x_m: r * a.cos(),
                y_m: r * (a.sin() + 1.0),
                vx_mps: -r * w * a.sin(),
                vy_mps: r * w * a.cos(),
                heading_rad: a + std::f64::consts::FRAC_PI_2,
                road: None,
            }
        };
        let history: Vec<State> = (-20..=0).map(|k| at(k as f64 * DT_S)).collect();
        let future: Vec<[f64; 2]> = (1..=30)
            .map(|k| {
                let s = at(k as f64 * DT_S);
                [s.x_m, s.y_m]
            })
            .collect();
        let sample = Sample {
            recording: RecordingId(1),
            pair_index: 0,
            target: TrackId(1),
            other: TrackId(2),
            t0_frame: 60,
            target_history: history.clone(),
            other_history: history.clone(),
            target_future: future.clone(),
            direction: Maneuver::TurningLeft,
            target_first: true,
            to_stop_line_m: None,
            to_conflict_s: None,
            conflict_m: [0.0, 0.0],
            context: crate::samples::context_of(None, &history, &history),
        };
        (sample, future)
    }

    #[test]
    fn constant_turn_rate_follows_a_circle_and_constant_velocity_leaves_it() {
        let (sample, truth) = on_circle();
        let ctrv = ConstantTurnRate::default().predict(&sample, 30);
        let cv = ConstantVelocity.predict(&sample, 30);
        let err = |p: &[f64; 2], q: &[f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
        assert!(
            err(&ctrv[29], &truth[29]) < 0.05,
            "{:?} vs {:?}",
            ctrv[29],
            truth[29]
        );
        // After 3 s on the tangent: 30 m straight on, against 20·(sin 1.5, 1 − cos 1.5).
        assert!((cv[29][0] - 30.0).abs() < 1e-9 && cv[29][1].abs() < 1e-9);
        assert!(err(&cv[29], &truth[29]) > 10.0);
        // At 0.1 s both are a step along the tangent.
        assert!((cv[0][0] - 1.0).abs() < 1e-9);
        assert!(err(&ctrv[0], &truth[0]) < 0.01);
    }
}
