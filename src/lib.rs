//! UrbanFlow core: the domain of a drone-video trajectory dataset, free of video, model
//! runtime and HTTP concerns.
//!
//! - [`types`]: identifiers, maneuvers, pair kinds, vehicle classes.
//! - [`geometry`]: points, angles, homographies and the world frame.
//! - [`detection`]: oriented vehicle boxes in reference-frame pixels, as detectors report them.
//! - [`site`]: the site model (arms, lanes, stop lines) and road coordinates.
//! - [`labels`]: maneuvers and interacting pairs (conflict point, first through, PET).
//! - [`oracle`]: the truth of a synthetic recording as a stored recording (benchmarks).
//! - [`rng`]: the deterministic generator behind every synthetic world.
//! - [`tracking`]: detections to smoothed tracks, and their evaluation.
//! - [`truth`]: the ground-truth folder format that synthetic recordings carry.
//! - [`dataset`]: recordings, tracks, points and pairs as plain data.
//! - [`cli`]: the command-line argument groups and log set-up every binary shares.
//! - [`store`]: the SQLite database (sqlx, migrations in `migrations/`).

pub mod cli;
pub mod dataset;
pub mod detection;
pub mod export;
pub mod geometry;
pub mod labels;
pub mod oracle;
pub mod rng;
pub mod site;
mod stats;
pub mod store;
pub mod tracking;
pub mod truth;
pub mod types;

/// The version of this build, recorded with every recording and job.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
