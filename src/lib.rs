//! UrbanFlow core: the domain of a drone-video trajectory dataset, free of video, model
//! runtime and HTTP concerns.
//!
//! - [`types`]: identifiers, maneuvers, pair kinds, vehicle classes.
//! - [`geometry`]: points, angles, homographies and the world frame.
//! - [`detection`]: oriented vehicle boxes in reference-frame pixels, as detectors report them.
//! - [`rng`]: the deterministic generator behind every synthetic world.
//! - [`tracking`]: tracks from detections (the assignment so far).
//! - [`truth`]: the ground-truth folder format that synthetic recordings carry.
//! - [`dataset`]: recordings, tracks, points and pairs as plain data.
//! - [`store`]: the SQLite database (sqlx, migrations in `migrations/`).

pub mod dataset;
pub mod detection;
pub mod geometry;
pub mod rng;
pub mod store;
pub mod tracking;
pub mod truth;
pub mod types;

/// The version of this build, recorded with every recording and job.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
