//! Prediction from the dataset (the paper's second half): samples of interacting pairs
//! (a target's and its counterpart's recent history, the target's future, its direction
//! and whether it went first), the kinematic baselines, and the errors they are scored
//! by. The learned models (intention and trajectory LSTMs) build on these.

pub mod baselines;
pub mod evaluate;
pub mod intent;
pub mod metrics;
pub mod samples;

pub use baselines::{ConstantTurnRate, ConstantVelocity, TrajectoryPredictor};
pub use metrics::{HORIZONS_S, HorizonErrors, TrajectoryErrors, trajectory_errors};
pub use samples::{Sample, SampleConfig, Split, State, samples_of, split_of};
