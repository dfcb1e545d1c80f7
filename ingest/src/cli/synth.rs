//! `synth` and `synth-db`: synthetic drone videos with their truth, and databases of
//! synthetic recordings stored from their truth alone.

use super::progress::{Bar, Runtime, block_on, print_report};
use anyhow::{Context, Result};
use std::path::PathBuf;
use urbanflow_ingest::synth::{self, Codec, Scenario, SynthConfig};
use urbanflow_ingest::synth_db::{self, SynthDbOptions};

#[derive(clap::Args)]
pub struct SynthArgs {
    /// four_way, tee, four_way_4k or windy.
    #[arg(long, default_value = "four_way")]
    scenario: String,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    #[arg(long)]
    out: PathBuf,
    /// mp4v (fast) or avc1 (H.264, browser-playable).
    #[arg(long, value_enum, default_value_t = Codec::Mp4v)]
    codec: Codec,
    /// No brightness drift and no sensor noise.
    #[arg(long)]
    clean: bool,
    /// Only the truth, the site file and the images of frame 0: no video.
    #[arg(long)]
    truth_only: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

pub fn synth(a: SynthArgs) -> Result<()> {
    let out = a.out;
    let cfg = SynthConfig {
        scenario: Scenario::by_name(&a.scenario)?,
        seed: a.seed,
        seconds: a.seconds,
        out_dir: out.clone(),
        codec: a.codec,
        clean: a.clean,
        truth_only: a.truth_only,
    };
    tracing::info!(scenario = %cfg.scenario, seed = a.seed, seconds = a.seconds, out = %out.display(), "synthesizing");
    let bar = Bar::frames("rendering");
    let report = synth::synthesize(&cfg, |done, total| bar.update(done as u64, total as u64))
        .with_context(|| format!("synthesizing into {}", out.display()))?;
    bar.finish();
    let summary = report.truth.summary();
    tracing::info!(
        frames = summary.n_frames,
        vehicles = summary.vehicles,
        render_fps = report.render_fps,
        "synthesized"
    );
    if a.json {
        let v = serde_json::json!({
            "out": out, "video": report.video, "render_fps": report.render_fps,
            "elapsed_s": report.elapsed_s, "summary": summary,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!(
            "{}",
            urbanflow::truth::format_summary(&report.truth.meta, &summary)
        );
        println!(
            "rendered {} frames at {:.1} frames/s ({:.1} s in all)",
            summary.n_frames, report.render_fps, report.elapsed_s
        );
        println!(
            "wrote {}/{{video.mp4, reference.png, background.png, gt/}}",
            out.display()
        );
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct SynthDbArgs {
    #[arg(long, default_value = "four_way")]
    scenario: String,
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    #[arg(long, default_value_t = 10)]
    recordings: u32,
    #[arg(long, default_value_t = 300.0)]
    seconds: f64,
    #[arg(long)]
    db: PathBuf,
    /// Where the background images and Parquet files go.
    #[arg(long)]
    data_dir: PathBuf,
    #[arg(long)]
    json: bool,
}

pub fn synth_db(a: SynthDbArgs) -> Result<()> {
    let opts = SynthDbOptions {
        scenario: a.scenario,
        first_seed: a.first_seed,
        recordings: a.recordings,
        seconds: a.seconds,
        db: a.db,
        data_dir: a.data_dir,
    };
    let bar = Bar::new("recordings", "recordings");
    let report = block_on(
        Runtime::CurrentThread,
        synth_db::build(&opts, &mut |done, total| bar.update(done, total)),
    )??;
    bar.finish();
    print_report(a.json, &report, |r| {
        format!(
            "added {} recordings ({} already there), {} points; {} points in the database; {:.1} s\n",
            r.added, r.skipped, r.points, r.points_in_db, r.seconds
        )
    })
}
