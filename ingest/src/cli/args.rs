//! The argument groups several `urbanflow-ingest` commands share: which detector, the
//! worker's options (`run` and `batch`), and where a bench's detections come from.

use anyhow::Result;
use std::path::PathBuf;
use urbanflow::cli::{DataDirArgs, DbArgs};
use urbanflow_ingest::bench::track::TrackSource;
use urbanflow_ingest::detect::{self, DetectOptions};
use urbanflow_ingest::worker::RunOptions;

/// Which detector, and an ONNX model's settings.
#[derive(clap::Args, Debug, Clone)]
pub struct DetectorArgs {
    /// `classical` (the embedded default) or the path of an ONNX model.
    #[arg(long, default_value = "classical")]
    detector: String,
    /// The ONNX model's output layout (found from its outputs when not given).
    #[arg(long, value_enum)]
    layout: Option<detect::onnx::Layout>,
    /// The model's classes: coco80 (Ultralytics, mmdetection), coco91 (torchvision),
    /// urbanflow (what export-training writes) or ID=CLASS,... (default by layout).
    #[arg(long)]
    classes: Option<String>,
    /// Minimum score of an ONNX detection.
    #[arg(long, default_value_t = 0.35)]
    score: f32,
    /// How the model wants its pixels.
    #[arg(long, value_enum, default_value_t = detect::onnx::InputScale::Unit)]
    input_scale: detect::onnx::InputScale,
}

impl DetectorArgs {
    pub fn choice(&self) -> Result<detect::DetectorChoice> {
        let mut choice = detect::DetectorChoice::parse(&self.detector);
        if let detect::DetectorChoice::Onnx { cfg, .. } = &mut choice {
            cfg.layout = self.layout;
            cfg.classes = match &self.classes {
                Some(c) => Some(detect::onnx::ClassMap::parse(c).map_err(anyhow::Error::msg)?),
                None => None,
            };
            anyhow::ensure!(
                (0.0..=1.0).contains(&self.score),
                "--score must be between 0 and 1, not {}",
                self.score
            );
            cfg.score_threshold = self.score;
            cfg.input_scale = self.input_scale;
        }
        Ok(choice)
    }

    /// The detection options at scale `m_per_px` with this detector.
    pub fn options(&self, m_per_px: f64) -> Result<DetectOptions> {
        let mut opts = DetectOptions::new(m_per_px);
        opts.detector = self.choice()?;
        Ok(opts)
    }
}

/// What `run` and `batch` do with each video.
#[derive(clap::Args, Debug, Clone)]
pub struct WorkerArgs {
    /// The site file (scale, arms, lanes); without one the site is inferred from the
    /// tracks and --m-per-px gives the scale. `batch` takes a video's own
    /// NAME.site.json, else the site.json beside it, before this one.
    #[arg(long)]
    site: Option<PathBuf>,
    #[arg(long)]
    m_per_px: Option<f64>,
    #[command(flatten)]
    db: DbArgs,
    #[command(flatten)]
    data_dir: DataDirArgs,
    /// After tracking, build the background again without the tracked vehicles and
    /// detect and track every frame again: better where vehicles wait cycle after
    /// cycle (recordings of a minute or more), at about 1.7 times the time.
    #[arg(long)]
    second_look: bool,
    #[command(flatten)]
    detector: DetectorArgs,
}

impl WorkerArgs {
    pub fn options(self) -> Result<RunOptions> {
        Ok(RunOptions {
            site: self.site,
            m_per_px: self.m_per_px,
            db: self.db.db,
            data_dir: self.data_dir.data_dir,
            detector: self.detector.choice()?,
            whole_frame: false,
            second_look: self.second_look,
        })
    }
}

/// Where a bench's detections come from: the video (default), a CSV, or the simulated
/// detector.
#[derive(clap::Args)]
pub struct SourceArgs {
    /// Track these detections (a `detect --out` CSV) instead of detecting.
    #[arg(long, conflicts_with = "tracker_only")]
    detections: Option<PathBuf>,
    /// The tracker alone: detections made from the truth boxes with noise, dropouts,
    /// occlusions and false alarms.
    #[arg(long)]
    tracker_only: bool,
    /// Seed of the simulated detector (with --tracker-only).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl SourceArgs {
    pub fn source<'a>(&'a self, video: &'a DetectOptions) -> TrackSource<'a> {
        if self.tracker_only {
            TrackSource::Simulated(urbanflow::tracking::simulate::DetectorNoise {
                seed: self.seed,
                ..Default::default()
            })
        } else if let Some(p) = &self.detections {
            TrackSource::Csv(p)
        } else {
            TrackSource::Video(video)
        }
    }
}
