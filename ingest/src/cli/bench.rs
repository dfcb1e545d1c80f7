//! `bench …`: each stage against the ground truth of a synthetic recording.

use super::args::{DetectorArgs, SourceArgs};
use super::progress::{print_report, with_stage_bars};
use anyhow::Result;
use std::path::PathBuf;
use urbanflow::truth::{Truth, TruthPaths};
use urbanflow_ingest::bench::{self, labels::SiteChoice};
use urbanflow_ingest::detect;
use urbanflow_ingest::stabilize::Method;

#[derive(clap::Subcommand)]
pub enum BenchStage {
    /// Stabilization: every method and down-sampling, like the paper's Table I.
    Stabilize {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        json: bool,
        /// Only these methods, e.g. `klt` or `klt,ecc` (all down-samplings of each).
        #[arg(long, value_delimiter = ',', value_enum)]
        only: Vec<Method>,
    },
    /// Detection: precision, recall, mean IoU of the boxes, like the paper's Table II.
    Detect {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        json: bool,
        /// Also write the background, the road mask and the detections here.
        #[arg(long)]
        save: Option<PathBuf>,
        /// Use the truth's empty scene (background.png) as the background: the
        /// detector measured apart from the background model.
        #[arg(long)]
        true_background: bool,
        /// The classical detector tests every road pixel of every frame instead of
        /// searching the frame at half resolution first (the same masks, slower: the
        /// baseline of that search).
        #[arg(long)]
        whole_frame: bool,
        #[command(flatten)]
        detector: DetectorArgs,
    },
    /// Tracking: MOTA, IDF1, identity switches and state errors, end to end from the
    /// video (or from saved detections, or the tracker alone on noisy truth boxes).
    Track {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        source: SourceArgs,
        /// Also write the tracks (tracks.txt) and the truth (gt.txt) in the MOTChallenge
        /// format here, the identity switches (switches.csv: frame, truth id, the track
        /// before and after), and the smoothed points and tracks (points.csv, tracks.csv).
        #[arg(long)]
        save: Option<PathBuf>,
        #[command(flatten)]
        detector: DetectorArgs,
    },
    /// The whole pipeline against decoding alone (same file, same run), stage shares,
    /// peak memory.
    Pipeline {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        json: bool,
        /// Without the classical detector's half-resolution search (its baseline).
        #[arg(long)]
        whole_frame: bool,
        /// With the second look of `run --second-look`.
        #[arg(long)]
        second_look: bool,
        #[command(flatten)]
        detector: DetectorArgs,
    },
    /// Labels: maneuvers, sections and lanes, interacting pairs, who went first, PET —
    /// the whole chain, with the site from a file or inferred from the tracks.
    Labels {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        json: bool,
        /// The site file; without one the site is inferred from the tracks (the scale
        /// is the truth's).
        #[arg(long)]
        site: Option<PathBuf>,
        #[command(flatten)]
        source: SourceArgs,
        /// Also write the site used (site.json), the labelled points and tracks
        /// (points.csv, tracks.csv) and the pairs (pairs.csv) here.
        #[arg(long)]
        save: Option<PathBuf>,
        #[command(flatten)]
        detector: DetectorArgs,
    },
}

/// The configurations `bench stabilize` compares: (method, down-sampling).
const STABILIZE_CONFIGS: [(Method, u32); 10] = [
    (Method::Klt, 1),
    (Method::Klt, 2),
    (Method::Klt, 4),
    (Method::OrbEcc, 4),
    (Method::SiftEcc, 4),
    (Method::AkazeEcc, 4),
    (Method::Ecc, 4),
    (Method::Ecc, 8),
    (Method::Orb, 2),
    (Method::Sift, 2),
];

pub fn run(stage: BenchStage) -> Result<()> {
    match stage {
        BenchStage::Stabilize { truth, json, only } => {
            let configs: Vec<(Method, u32)> = STABILIZE_CONFIGS
                .into_iter()
                .filter(|(m, _)| only.is_empty() || only.contains(m))
                .collect();
            let report = bench::stabilize::run(&truth, &configs)?;
            print_report(json, &report, bench::stabilize::format_table)
        }
        BenchStage::Detect {
            truth,
            json,
            save,
            true_background,
            whole_frame,
            detector,
        } => bench_detect(truth, json, save, true_background, whole_frame, &detector),
        BenchStage::Track {
            truth,
            json,
            source,
            save,
            detector,
        } => {
            let t = Truth::read(&truth)?;
            let opts = detector.options(t.meta.m_per_px)?;
            let (report, tracked, matches) = with_stage_bars(|progress| {
                bench::track::run(&truth, source.source(&opts), &Default::default(), progress)
            })?;
            if let Some(dir) = save {
                bench::track::save(&dir, &t, &tracked, &matches)?;
            }
            print_report(json, &report, bench::track::format_table)
        }
        BenchStage::Labels {
            truth,
            json,
            site,
            source,
            save,
            detector,
        } => {
            let t = Truth::read(&truth)?;
            let opts = detector.options(t.meta.m_per_px)?;
            let choice = match &site {
                Some(p) => SiteChoice::File(p),
                None => SiteChoice::Infer,
            };
            let (report, out) = with_stage_bars(|progress| {
                bench::labels::run(
                    &truth,
                    source.source(&opts),
                    choice,
                    &Default::default(),
                    progress,
                )
            })?;
            if let Some(dir) = save {
                bench::labels::save(&dir, &out)?;
            }
            print_report(json, &report, bench::labels::format_table)
        }
        BenchStage::Pipeline {
            truth,
            json,
            whole_frame,
            second_look,
            detector,
        } => {
            let report =
                bench::pipeline::run(&truth, detector.choice()?, whole_frame, second_look)?;
            print_report(json, &report, bench::pipeline::format_table)
        }
    }
}

fn bench_detect(
    truth: PathBuf,
    json: bool,
    save: Option<PathBuf>,
    true_background: bool,
    whole_frame: bool,
    detector: &DetectorArgs,
) -> Result<()> {
    let t = Truth::read(&truth)?;
    let mut opts = detector.options(t.meta.m_per_px)?;
    opts.classical.coarse_search = !whole_frame;
    if true_background {
        let p = truth.join("background.png");
        anyhow::ensure!(p.is_file(), "{} has no background.png", truth.display());
        opts.background_image = Some(p);
    }
    let run = with_stage_bars(|progress| {
        detect::detect_video(&TruthPaths::new(&truth).video(), &opts, progress)
    })?;
    if let Some(dir) = save {
        detect::files::save(&dir, &run)?;
    }
    let report = bench::detect::score(&t, &run, &opts.detector.name());
    print_report(json, &report, bench::detect::format_table)
}
