//! Every stage measured against the truth of a synthetic recording, apart from the
//! production modules it measures: the `bench` subcommands and `eval`.
//!
//! - [`stabilize`]: every registration method against the truth's homographies (Table I).
//! - [`detect`]: detections against the truth's footprints (Table II).
//! - [`track`]: tracks against the truth (CLEAR-MOT, IDF1, state errors).
//! - [`labels`]: the whole chain to maneuvers and pairs, scored.
//! - [`pipeline`]: whole-pipeline throughput against decoding alone, CPU per stage, memory.
//! - [`eval`]: a stored recording's figures for every stage, with the functions above.

pub mod detect;
pub mod eval;
pub mod labels;
pub mod pipeline;
pub mod stabilize;
pub mod track;
