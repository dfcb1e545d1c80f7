//! Multi-object tracking over detections in the world frame, free of video and model
//! runtimes.
//!
//! - [`assign`]: gated minimum-cost assignment of tracks to detections.
//! - [`kalman`]: the constant-velocity filter, its gate, and the RTS smoother.
//! - [`tracker`]: the online tracker (two-pass association, lifecycle, holding waiting vehicles).
//! - [`smooth`]: the offline smoother over a finished track (states, heading, size).
//! - [`pipeline`]: a video's detections to smoothed tracks.
//! - [`mot`]: tracks against the truth (MOTA, IDF1, state errors), MOTChallenge files.
//! - [`simulate`]: noisy detections from the truth, to measure the tracker alone.

pub mod assign;
pub mod kalman;
pub mod mot;
pub mod pipeline;
pub mod simulate;
pub mod smooth;
pub mod tracker;
