//! On-demand predictions from a loaded model set: from the recent states of a target and
//! its counterpart (10 Hz, oldest first, world metres of a site), the target's direction
//! probabilities, the probability that it goes through the conflict point first, and its
//! predicted trajectory (the best variant: with the intention and the reference path).

use super::bundle::Bundle;
use super::intent::direction_class;
use super::samples::{DIRECTIONS, DT_S, Sample, State, context_of};
use super::trajectory::Variant;
use serde::Serialize;
use urbanflow::site::SiteModel;
use urbanflow::types::{Maneuver, RecordingId, TrackId};

/// Why a request cannot be answered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InputError {
    #[error(
        "{which} has {got} states; the model needs at least {need} ({seconds} s at 10 Hz, oldest first)"
    )]
    TooShort {
        which: &'static str,
        got: usize,
        need: usize,
        seconds: f64,
    },
    #[error("{which} state {index} has a value that is not a finite number")]
    NotFinite { which: &'static str, index: usize },
    #[error(
        "{which} state {index} is {dist_m:.0} m from the intersection centre; states are world metres from it"
    )]
    FarOff {
        which: &'static str,
        index: usize,
        dist_m: f64,
    },
}

/// One direction's probability.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DirectionProbability {
    pub direction: Maneuver,
    pub probability: f32,
}

/// A predicted position.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PredictedPoint {
    /// Seconds after the last observed state.
    pub t_s: f64,
    pub x_m: f64,
    pub y_m: f64,
}

/// What the models say.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Prediction {
    pub model_version: String,
    /// GS, TL, TR.
    pub directions: Vec<DirectionProbability>,
    pub most_likely: Maneuver,
    /// Probability that the target goes through the conflict point first.
    pub target_first_probability: f32,
    pub trajectory_variant: Variant,
    pub trajectory: Vec<PredictedPoint>,
}

/// States farther than this from the centre are not of this site (or not in metres).
const FAR_M: f64 = 2_000.0;

fn check(
    which: &'static str,
    states: &[State],
    need: usize,
    seconds: f64,
) -> Result<(), InputError> {
    if states.len() < need {
        return Err(InputError::TooShort {
            which,
            got: states.len(),
            need,
            seconds,
        });
    }
    for (index, s) in states.iter().enumerate() {
        let values = [s.x_m, s.y_m, s.vx_mps, s.vy_mps, s.heading_rad];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(InputError::NotFinite { which, index });
        }
        let dist_m = s.dist_center_m();
        if dist_m > FAR_M {
            return Err(InputError::FarOff {
                which,
                index,
                dist_m,
            });
        }
    }
    Ok(())
}

impl Bundle {
    /// States in a history the models need.
    pub fn history_len(&self) -> usize {
        self.meta.sample.config().history_len()
    }

    /// Predicts for a target with states `target` and its counterpart with `other`
    /// (each at least [`Bundle::history_len`] states every 0.1 s, oldest first; the
    /// last ones are used), on `site` when known.
    pub fn predict(
        &self,
        site: Option<&SiteModel>,
        target: &[State],
        other: &[State],
    ) -> Result<Prediction, InputError> {
        let need = self.history_len();
        let seconds = self.meta.sample.history_s;
        check("target", target, need, seconds)?;
        check("other", other, need, seconds)?;
        let located = |states: &[State]| -> Vec<State> {
            states[states.len() - need..]
                .iter()
                .map(|s| State {
                    road: s
                        .road
                        .or_else(|| State::located(site, [s.x_m, s.y_m], [0.0; 2], 0.0).road),
                    ..*s
                })
                .collect()
        };
        let target_history = located(target);
        let other_history = located(other);
        let sample = Sample {
            recording: RecordingId(0),
            pair_index: 0,
            target: TrackId(0),
            other: TrackId(0),
            t0_frame: 0,
            context: context_of(site, &target_history, &other_history),
            target_history,
            other_history,
            target_future: Vec::new(),
            // Not known (it is what is predicted); the networks never read it.
            direction: Maneuver::GoingStraight,
            target_first: false,
            to_stop_line_m: None,
            to_conflict_s: None,
            conflict_m: [0.0; 2],
        };
        let intention = self.intent.predict(&[&sample])[0];
        let most_likely = intention.most_likely();
        let variant = Variant::IntentionReference;
        let model = self
            .variant(variant)
            .or_else(|| self.trajectory.last())
            .expect("a model set has trajectory networks");
        let dir = direction_class(most_likely).unwrap_or(0);
        let path = model
            .predict(&[&sample], &[dir], model.horizon_len)
            .remove(0);
        Ok(Prediction {
            model_version: self.meta.version.clone(),
            directions: DIRECTIONS
                .iter()
                .zip(intention.direction)
                .map(|(&direction, probability)| DirectionProbability {
                    direction,
                    probability,
                })
                .collect(),
            most_likely,
            target_first_probability: intention.first,
            trajectory_variant: model.variant,
            trajectory: path
                .iter()
                .enumerate()
                .map(|(k, p)| PredictedPoint {
                    t_s: ((k + 1) as f64 * DT_S * 1e6).round() / 1e6,
                    x_m: p[0],
                    y_m: p[1],
                })
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::{
        self,
        tests::{meta_for, tiny_models},
    };

    #[test]
    fn a_loaded_model_answers_a_request_and_refuses_bad_histories() {
        let (owned, models) = tiny_models();
        let mut meta = meta_for(&models);
        let bytes = bundle::to_bytes(&models, &mut meta).unwrap();
        let b = bundle::from_bytes(&bytes, "m").unwrap();
        let site = crate::samples::tests::cross();
        let s = &owned[0];
        let p = b
            .predict(Some(&site), &s.target_history, &s.other_history)
            .unwrap();
        assert_eq!(p.directions.len(), 3);
        let total: f32 = p.directions.iter().map(|d| d.probability).sum();
        assert!((total - 1.0).abs() < 1e-4);
        assert!((0.0..=1.0).contains(&p.target_first_probability));
        assert_eq!(p.trajectory.len(), 30);
        assert!((p.trajectory[29].t_s - 3.0).abs() < 1e-9);
        assert_eq!(p.trajectory_variant, Variant::IntentionReference);
        // The same as the network says of the stored sample (its road positions
        // recomputed from the site give the same features).
        let direct = b.intent.predict(&[s])[0];
        assert!((direct.first - p.target_first_probability).abs() < 1e-6);
        // Too short, not finite, far off.
        let short = b.predict(Some(&site), &s.target_history[..5], &s.other_history);
        assert!(
            matches!(
                short,
                Err(InputError::TooShort {
                    which: "target",
                    got: 5,
                    need: 21,
                    ..
                })
            ),
            "{short:?}"
        );
        let mut nan = s.other_history.clone();
        nan[3].vx_mps = f64::NAN;
        let e = b.predict(Some(&site), &s.target_history, &nan).unwrap_err();
        assert_eq!(
            e,
            InputError::NotFinite {
                which: "other",
                index: 3
            }
        );
        let mut far = s.target_history.clone();
        far[0].x_m = 1e6;
        assert!(matches!(
            b.predict(None, &far, &s.other_history),
            Err(InputError::FarOff { .. })
        ));
    }
}
