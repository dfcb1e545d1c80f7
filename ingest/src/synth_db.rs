//! `synth-db`: a database of synthetic recordings without any video, for benchmarks of
//! the serving side (queries, exports) that need millions of points now rather than
//! hours of ingest. Each recording is one seed of a scenario simulated for its length,
//! stored as its truth says ([`urbanflow::oracle`]), with the files the ingest writes
//! (background image, Parquet) under the data dir, so every export format works on it.

use crate::synth::{Codec, SynthConfig, scenario::Scenario, synthesize};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use urbanflow::dataset::RecordingMeta;
use urbanflow::site::SiteModel;
use urbanflow::store::{Store, StoreError};
use urbanflow::truth::TruthPaths;

/// What to build.
#[derive(Debug, Clone)]
pub struct SynthDbOptions {
    pub scenario: String,
    /// Seeds `first_seed .. first_seed + recordings`.
    pub first_seed: u64,
    pub recordings: u32,
    pub seconds: f64,
    pub db: PathBuf,
    pub data_dir: PathBuf,
}

#[derive(Debug, Clone, Serialize)]
pub struct SynthDbReport {
    /// Recordings added (seeds already in the database are skipped).
    pub added: u32,
    pub skipped: u32,
    pub points: u64,
    /// Points of the whole database afterwards.
    pub points_in_db: u64,
    pub seconds: f64,
}

/// Builds (or extends) the database; `progress` gets (recordings done, total).
pub async fn build(
    opts: &SynthDbOptions,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<SynthDbReport> {
    let t0 = Instant::now();
    let scenario = Scenario::by_name(&opts.scenario)?;
    let store = Store::open(&opts.db).await?;
    std::fs::create_dir_all(&opts.data_dir)
        .with_context(|| format!("creating {}", opts.data_dir.display()))?;
    let (mut added, mut skipped, mut points) = (0, 0, 0u64);
    for i in 0..opts.recordings {
        let seed = opts.first_seed + u64::from(i);
        let staging = opts
            .data_dir
            .join(format!(".staging-synth-{}-{seed}", opts.scenario));
        if staging.exists() {
            std::fs::remove_dir_all(&staging)?;
        }
        let cfg = SynthConfig {
            scenario: scenario.clone(),
            seed,
            seconds: opts.seconds,
            out_dir: staging.clone(),
            codec: Codec::Mp4v,
            clean: false,
            truth_only: true,
        };
        // Blocking for a while: run this on a runtime of its own (the CLI's current-thread one).
        let report = synthesize(&cfg, |_, _| {})
            .with_context(|| format!("simulating {} seed {seed}", opts.scenario))?;
        let site = SiteModel::read(&staging.join("site.json"))?;
        let identity = RecordingMeta {
            site: String::new(),
            name: format!("synth-{}-seed{seed}-{}s", opts.scenario, opts.seconds),
            video_path: String::new(),
            video_sha256: identity_hash(&opts.scenario, seed, opts.seconds),
            fps: 0.0,
            width_px: 0,
            height_px: 0,
            n_frames: 0,
            m_per_px: 0.0,
            center_ref_px: [0.0, 0.0],
            start_time_ms: None,
            tool_version: urbanflow::VERSION.to_string(),
            config: serde_json::json!({
                "source": "synth-db (the truth, no video)",
                "scenario": opts.scenario,
                "seed": seed,
                "seconds": opts.seconds,
                // As the worker stores it: the viewer draws its sections and lanes, the
                // inD export names its lanes from it.
                "site_model": &site,
            }),
        };
        let rec = urbanflow::oracle::recording_from_truth(&report.truth, &site, identity);
        // Only the files the exports need stay; the truth folder is not the dataset's.
        std::fs::remove_dir_all(TruthPaths::new(&staging).gt_dir()).ok();
        std::fs::remove_file(TruthPaths::new(&staging).reference_png()).ok();
        crate::parquet::write_recording(&staging, &rec)?;
        match store.write_recording(&rec).await {
            Ok(id) => {
                let dir = opts.data_dir.join(format!("recording={id}"));
                if dir.exists() {
                    std::fs::remove_dir_all(&dir)?;
                }
                std::fs::rename(&staging, &dir).with_context(|| {
                    format!("moving {} to {}", staging.display(), dir.display())
                })?;
                added += 1;
                points += rec.points.len() as u64;
                tracing::info!(recording = id.0, seed, points = rec.points.len(), "stored");
            }
            Err(StoreError::DuplicateVideo(_)) => {
                std::fs::remove_dir_all(&staging).ok();
                skipped += 1;
            }
            Err(e) => return Err(e.into()),
        }
        progress(u64::from(i) + 1, u64::from(opts.recordings));
    }
    let points_in_db = store.count_points().await?;
    store.close().await;
    Ok(SynthDbReport {
        added,
        skipped,
        points,
        points_in_db,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// A stable stand-in for the video hash: the same scenario, seed and length are the same
/// recording, so building again skips what is there.
fn identity_hash(scenario: &str, seed: u64, seconds: f64) -> String {
    use sha2::{Digest, Sha256};
    let h = Sha256::digest(format!("urbanflow synth-db {scenario} {seed} {seconds}"));
    h.iter().map(|b| format!("{b:02x}")).collect()
}
