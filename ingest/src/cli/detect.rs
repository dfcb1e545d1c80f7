//! `detect` and `export-training`: the vehicles of every frame of a video as a CSV (with
//! the background and road mask beside it), and YOLO training sets from a truth folder.

use super::args::DetectorArgs;
use super::progress::with_stage_bars;
use anyhow::Result;
use std::path::{Path, PathBuf};
use urbanflow_ingest::detect;

#[derive(clap::Args)]
pub struct DetectArgs {
    video: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Metres per reference-frame pixel (sizes decide the vehicle class).
    #[arg(long)]
    m_per_px: f64,
    /// A road mask image in reference-frame pixels (non-zero = road); without it the
    /// road is where vehicles moved.
    #[arg(long)]
    road_mask: Option<PathBuf>,
    #[command(flatten)]
    detector: DetectorArgs,
}

pub fn detect(a: DetectArgs) -> Result<()> {
    anyhow::ensure!(
        a.m_per_px.is_finite() && a.m_per_px > 0.0,
        "--m-per-px must be a positive number of metres per pixel, not {}",
        a.m_per_px
    );
    let mut opts = a.detector.options(a.m_per_px)?;
    opts.road_mask = a.road_mask;
    let run = with_stage_bars(|progress| detect::detect_video(&a.video, &opts, progress))?;
    let dir = a
        .out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    detect::files::write_detections_atomically(&a.out, &run)?;
    detect::files::write_images(dir, &run)?;
    println!(
        "{} detections in {} frames in {:.1} s ({:.1} frames/s); wrote {}, background.png, road_mask.png",
        run.detections.len(),
        run.frames_detected,
        run.times.total_s(),
        run.stabilization.alignments.len() as f64 / run.times.total_s(),
        a.out.display()
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct ExportTrainingArgs {
    #[arg(long)]
    truth: PathBuf,
    #[arg(long)]
    out: PathBuf,
    /// Every how many frames.
    #[arg(long, default_value_t = 10)]
    every: u32,
}

pub fn export_training(a: ExportTrainingArgs) -> Result<()> {
    let s = detect::export::export_from_truth(&a.truth, &a.out, a.every)?;
    println!(
        "wrote {} training and {} validation images with {} boxes to {} (data.yaml, classes 0 car, 1 van, 2 truck, 3 bus)",
        s.train_images,
        s.val_images,
        s.boxes,
        a.out.display()
    );
    Ok(())
}
