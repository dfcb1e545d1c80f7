//! The `urbanflow-ingest` command line, one module per command (binary only: the
//! library does the work; these parse the arguments, call it and print the outcome).
//!
//! - [`args`]: the argument groups several commands share (the detector, the worker's
//!   options, where a bench's detections come from).
//! - [`progress`]: progress bars on a terminal, the async runtime, printing reports.

pub mod args;
pub mod batch;
pub mod bench;
pub mod detect;
pub mod doctor;
pub mod eval;
pub mod progress;
pub mod run;
pub mod stabilize;
pub mod synth;
