//! UrbanFlow prediction from the dataset (the paper's second half), on the core's types
//! and store, with burn on the CPU: samples of interacting pairs (a target's and its
//! counterpart's recent history, the target's future, its direction and whether it went
//! first), the kinematic baselines, and the errors they are scored by; what the networks
//! see (`features`), the reference paths through a site (`reference`), the intention and
//! trajectory LSTMs (`intent`, `trajectory`) and their evaluation (`evaluate`), the model
//! files they are saved in (`bundle`), a model set trained and recorded in the database
//! (`training`) and a prediction served from one (`serve`).

pub mod baselines;
pub mod bundle;
pub mod evaluate;
pub mod features;
pub mod intent;
pub mod metrics;
pub mod reference;
pub mod samples;
pub mod serve;
pub mod training;
pub mod trajectory;

pub use baselines::{ConstantTurnRate, ConstantVelocity, TrajectoryPredictor};
pub use metrics::{HORIZONS_S, HorizonErrors, TrajectoryErrors, trajectory_errors};
pub use samples::{Sample, SampleConfig, Split, State, samples_of, split_of};
