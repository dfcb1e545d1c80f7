//! `stabilize`: every frame of a video registered to its frame 0, as a CSV.

use super::progress::Bar;
use anyhow::Result;
use std::path::PathBuf;
use urbanflow_ingest::stabilize::{self, Method};

#[derive(clap::Args)]
pub struct StabilizeArgs {
    video: PathBuf,
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value_t = Method::Klt)]
    method: Method,
    /// Work on frames down-sampled by this factor (1, 2, 4, 8); 2 is the default
    /// (sub-0.3 px and faster than half the decode rate on 1080p).
    #[arg(long, default_value_t = stabilize::DEFAULT_DOWNSAMPLE, value_parser = clap::value_parser!(u32).range(1..=8))]
    downsample: u32,
}

pub fn run(a: StabilizeArgs) -> Result<()> {
    let bar = Bar::frames("aligning");
    let s = stabilize::stabilize_video(&a.video, a.method, a.downsample, |done, total| {
        bar.update(done, total)
    })?;
    bar.finish();
    stabilize::write_csv(&a.out, &s)?;
    let n = s.alignments.len();
    println!(
        "aligned {n} frames in {:.1} s ({:.1} frames/s); {} failed{}; wrote {}",
        s.elapsed_s,
        n as f64 / s.elapsed_s,
        s.failed_frames.len(),
        if s.failed_frames.is_empty() {
            String::new()
        } else {
            format!(" (frames {:?})", s.failed_frames)
        },
        a.out.display()
    );
    Ok(())
}
