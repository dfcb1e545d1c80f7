//! Multi-object tracking over detections in the world frame (issue 5 builds the tracker
//! here; the core crate keeps it free of video and model runtimes).
//!
//! - [`assign`]: gated minimum-cost assignment of tracks to detections.
//! - [`kalman`]: the constant-velocity filter, its gate, and the RTS smoother.
//! - [`tracker`]: the online tracker (two-pass association, lifecycle, holding waiting vehicles).

pub mod assign;
pub mod kalman;
pub mod tracker;
