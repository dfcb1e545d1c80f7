//! Helpers shared by the ingest integration tests.

use std::path::Path;
use urbanflow::truth::Truth;
use urbanflow_ingest::synth::{Codec, Scenario, SynthConfig, synthesize};

/// Renders a synthetic recording (mp4v, with noise) into `dir` and returns its truth.
pub fn synth(dir: &Path, scenario: &str, seed: u64, seconds: f64) -> Truth {
    let cfg = SynthConfig {
        scenario: Scenario::by_name(scenario).unwrap(),
        seed,
        seconds,
        out_dir: dir.to_path_buf(),
        codec: Codec::Mp4v,
        clean: false,
        truth_only: false,
    };
    synthesize(&cfg, |_, _| {}).unwrap().truth
}
