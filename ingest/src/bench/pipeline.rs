//! `bench pipeline`: the whole ingest of one video (every stage up to the staged files,
//! not the database) against decoding the same file alone, in the same run: frames per
//! second of each, their ratio, each stage's share of the time, the CPU time each takes
//! against what the target ratio allows, and the peak resident memory of the process.

use crate::detect::DetectorChoice;
use crate::worker::{self, RunOptions};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;
use urbanflow::truth::TruthPaths;

#[derive(Debug, Clone, Serialize)]
pub struct PipelineReport {
    pub frames: u32,
    pub decode_only_fps: f64,
    pub pipeline_fps: f64,
    /// pipeline_fps / decode_only_fps.
    pub ratio: f64,
    /// Stage name and share of the pipeline's wall time.
    pub stage_shares: Vec<(String, f64)>,
    /// Cores kept busy (process CPU time over wall time): decoding alone, then the
    /// pipeline's stages that decode. Two cores make 2.0.
    pub stage_cores: Vec<(String, f64)>,
    /// CPU time of the process (all threads) in the pipeline's stages that decode, s.
    pub stage_cpu_s: Vec<(String, f64)>,
    /// CPU time of one decoding pass alone, s.
    pub decode_pass_cpu_s: f64,
    /// What [`TARGET_RATIO`] allows on this machine's cores: the CPU time of a pipeline
    /// running at that ratio with every core busy, s.
    pub cpu_budget_s: f64,
    /// Decoding passes the pipeline makes (two; three with the second look).
    pub decoding_passes: u32,
    /// The pipeline's CPU time beside its decoding passes, s, and what the budget
    /// leaves for it.
    pub beside_decoding_cpu_s: f64,
    pub beside_decoding_budget_s: f64,
    /// Peak resident set size of the process, MiB (VmHWM).
    pub peak_rss_mib: f64,
}

/// The throughput target of the worker: the pipeline at 0.3× decode-only.
pub const TARGET_RATIO: f64 = 0.3;

/// The peak resident set size of this process so far, MiB (Linux: VmHWM).
pub fn peak_rss_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Runs the bench on the truth folder's video with its `site.json` (or the truth's scale
/// and an inferred site).
pub fn run(
    truth_dir: &Path,
    detector: DetectorChoice,
    whole_frame: bool,
    second_look: bool,
) -> Result<PipelineReport> {
    let truth = urbanflow::truth::Truth::read(truth_dir)?;
    let video = TruthPaths::new(truth_dir).video();
    let (t, c) = (Instant::now(), crate::video::process_cpu_s());
    let decode = crate::bench::stabilize::decode_fps(&video)?;
    let decode_cpu_s = crate::video::process_cpu_s() - c;
    let decode_cores = decode_cpu_s / t.elapsed().as_secs_f64();
    let decode_pass_cpu_s = decode_cpu_s / crate::bench::stabilize::DECODE_PASSES as f64;
    let site = truth_dir.join("site.json");
    let tmp = std::env::temp_dir().join(format!("urbanflow-bench-{}", std::process::id()));
    let opts = RunOptions {
        site: site.is_file().then_some(site),
        m_per_px: (!truth_dir.join("site.json").is_file()).then_some(truth.meta.m_per_px),
        db: tmp.join("unused.db"),
        data_dir: tmp.clone(),
        detector,
        whole_frame,
        second_look,
    };
    let t = Instant::now();
    let sha = worker::sha256_file(&video)?;
    let hash_s = t.elapsed().as_secs_f64();
    let p = worker::process(&video, &sha, &opts, &mut |_, _, _| {})?;
    let total = t.elapsed().as_secs_f64();
    std::fs::remove_dir_all(&tmp).ok();
    let frames = p.recording.meta.n_frames;
    let mut shares = vec![("hash".to_string(), hash_s / total)];
    shares.extend(p.timings.iter().map(|(k, v)| (k.to_string(), v / total)));
    let pipeline = frames as f64 / total;
    let stage_cpu_s: Vec<(String, f64)> = p
        .cores
        .iter()
        .filter_map(|(k, cores)| {
            let wall = p.timings.iter().find(|(t, _)| t == k)?.1;
            Some((k.to_string(), cores * wall))
        })
        .collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let cpu_budget_s = frames as f64 / (TARGET_RATIO * decode) * cores;
    // The stages that decode: stabilization (with the background's samples) and
    // detection, one pass each (and the second look's detection, when asked).
    let passes = if second_look { 3 } else { 2 };
    let decoding_s = passes as f64 * decode_pass_cpu_s;
    let pipeline_cpu_s: f64 = stage_cpu_s.iter().map(|(_, s)| s).sum();
    Ok(PipelineReport {
        frames,
        decode_only_fps: decode,
        pipeline_fps: pipeline,
        ratio: pipeline / decode,
        stage_shares: shares,
        stage_cores: std::iter::once(("decode_only".to_string(), decode_cores))
            .chain(p.cores.iter().map(|(k, v)| (k.to_string(), *v)))
            .collect(),
        stage_cpu_s,
        decode_pass_cpu_s,
        decoding_passes: passes,
        cpu_budget_s,
        beside_decoding_cpu_s: pipeline_cpu_s - decoding_s,
        beside_decoding_budget_s: cpu_budget_s - decoding_s,
        peak_rss_mib: peak_rss_mib().unwrap_or(f64::NAN),
    })
}

pub fn format_table(r: &PipelineReport) -> String {
    let mut s = format!(
        "{} frames: decode only {:.1} frames/s, whole pipeline {:.1} frames/s, ratio {:.3}\n",
        r.frames, r.decode_only_fps, r.pipeline_fps, r.ratio
    );
    s.push_str(&format!("{:<16} {:>7}\n", "stage", "share"));
    for (k, v) in &r.stage_shares {
        s.push_str(&format!("{:<16} {:>6.1}%\n", k, 100.0 * v));
    }
    s.push_str(&format!("{:<16} {:>7} {:>7}\n", "stage", "cores", "CPU s"));
    for (k, v) in &r.stage_cores {
        let cpu = match k.as_str() {
            "decode_only" => Some(r.decode_pass_cpu_s),
            _ => r.stage_cpu_s.iter().find(|(s, _)| s == k).map(|(_, c)| *c),
        };
        let cpu = cpu.map_or(String::new(), |c| format!("{c:.2}"));
        s.push_str(&format!("{:<16} {:>7.2} {:>7}\n", k, v, cpu));
    }
    s.push_str(&format!(
        "CPU at {TARGET_RATIO}x on every core: {:.1} s; {} decoding passes {:.1} s; \
         the rest {:.1} s against the {:.1} s left\n",
        r.cpu_budget_s,
        r.decoding_passes,
        r.decoding_passes as f64 * r.decode_pass_cpu_s,
        r.beside_decoding_cpu_s,
        r.beside_decoding_budget_s
    ));
    s.push_str(&format!("peak RSS {:.0} MiB\n", r.peak_rss_mib));
    s
}
