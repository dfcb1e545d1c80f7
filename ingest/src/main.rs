//! `urbanflow-ingest`: turns drone videos into the UrbanFlow dataset, and makes the
//! synthetic drone videos (with exact ground truth) that every stage is measured on.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use urbanflow_ingest::stabilize::{self, Method};
use urbanflow_ingest::synth::{self, Codec, Scenario, SynthConfig};
use urbanflow_ingest::{batch, detect, eval, labels, track, worker};

#[derive(Parser)]
#[command(name = "urbanflow-ingest", version, about = "UrbanFlow ingest worker")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a synthetic drone video of a signalized intersection with its ground truth.
    Synth {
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
    },
    /// A database of synthetic recordings stored from their truth, no video (for the
    /// API and export benchmarks): seeds first-seed.. of a scenario, each `seconds` long.
    SynthDb {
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
    },
    /// Register every frame of a video to its frame 0: writes frame,h11..h33,score
    /// (frame_from_ref, as gt/homographies.csv; score 0 = the frame could not be aligned).
    Stabilize {
        video: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value_t = Method::Klt)]
        method: Method,
        /// Work on frames down-sampled by this factor (1, 2, 4, 8); 2 is the default
        /// (sub-0.3 px and faster than half the decode rate on 1080p).
        #[arg(long, default_value_t = stabilize::DEFAULT_DOWNSAMPLE, value_parser = clap::value_parser!(u32).range(1..=8))]
        downsample: u32,
    },
    /// Ingest one video: every stage, into the database and the data directory.
    Run {
        video: PathBuf,
        /// The site file (scale, arms, lanes); without one the site is inferred from the
        /// tracks and --m-per-px gives the scale.
        #[arg(long)]
        site: Option<PathBuf>,
        #[arg(long)]
        m_per_px: Option<f64>,
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        #[arg(long, default_value = "data")]
        data_dir: PathBuf,
        /// After tracking, build the background again without the tracked vehicles and
        /// detect and track every frame again: better where vehicles wait cycle after
        /// cycle (recordings of a minute or more), at about 1.7 times the time.
        #[arg(long)]
        second_look: bool,
        #[command(flatten)]
        detector: DetectorArgs,
    },
    /// Ingest every new video under the folders (for cron): jobs by content hash, one
    /// worker per video at a time, a bad file fails its own job and the batch goes on.
    /// Exit status 1 when any video failed.
    Batch {
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The site file for videos without their own (NAME.site.json or site.json
        /// next to them).
        #[arg(long)]
        site: Option<PathBuf>,
        #[arg(long)]
        m_per_px: Option<f64>,
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        #[arg(long, default_value = "data")]
        data_dir: PathBuf,
        /// Try the videos that failed before again.
        #[arg(long)]
        retry_failed: bool,
        /// After tracking, build the background again without the tracked vehicles and
        /// detect and track every frame again: better where vehicles wait cycle after
        /// cycle (recordings of a minute or more), at about 1.7 times the time.
        #[arg(long)]
        second_look: bool,
        #[command(flatten)]
        detector: DetectorArgs,
    },
    /// The figures of every stage for an ingested recording against its ground truth.
    Eval {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long, default_value = "data/urbanflow.db")]
        db: PathBuf,
        #[arg(long, default_value = "data")]
        data_dir: PathBuf,
        #[arg(long)]
        recording: i64,
        #[arg(long)]
        json: bool,
    },
    /// Evaluate a stage against the ground truth of a synthetic recording.
    Bench {
        #[command(subcommand)]
        stage: BenchStage,
    },
    /// Detect the vehicles of every frame: writes the detections CSV (oriented boxes in
    /// reference-frame pixels), the background and the road mask next to it.
    Detect {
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
    },
    /// Write a training set for a deep detector (frames + YOLO labels, Ultralytics
    /// layout) from a ground-truth folder.
    ExportTraining {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Every how many frames.
        #[arg(long, default_value_t = 10)]
        every: u32,
    },
    /// Check that OpenCV's video I/O and the ONNX Runtime library work here.
    Doctor,
}

/// Which detector, and an ONNX model's settings.
#[derive(clap::Args, Debug, Clone)]
struct DetectorArgs {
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
    fn choice(&self) -> Result<detect::DetectorChoice> {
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
}

/// Where a bench's detections come from: the video (default), a CSV, or the simulated
/// detector.
#[derive(clap::Args)]
struct SourceArgs {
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
    fn source<'a>(&'a self, video: &'a detect::DetectOptions) -> track::TrackSource<'a> {
        if self.tracker_only {
            track::TrackSource::Simulated(urbanflow::tracking::simulate::DetectorNoise {
                seed: self.seed,
                ..Default::default()
            })
        } else if let Some(p) = &self.detections {
            track::TrackSource::Csv(p)
        } else {
            track::TrackSource::Video(video)
        }
    }
}

#[derive(Subcommand)]
enum BenchStage {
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
        /// before and after), and the detections when they were made.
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
        /// Also write the site used (site.json) here.
        #[arg(long)]
        save: Option<PathBuf>,
        #[command(flatten)]
        detector: DetectorArgs,
    },
}

/// A batch in which some video failed: the summary is printed, the exit status is 1.
#[derive(Debug)]
struct SomeFailed(usize);

impl std::fmt::Display for SomeFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} video(s) failed", self.0)
    }
}

impl std::error::Error for SomeFailed {}

fn main() -> std::process::ExitCode {
    keep_frame_buffers();
    init_logging();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<SomeFailed>().is_some() => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Every frame allocates a few canvas-sized buffers (2-30 MB: the warped frame, masks,
/// labels) on each detection thread. glibc's defaults hand buffers that size back to the
/// kernel when freed and fault them in again page by page for the next frame, which cost
/// a fifth of the detection pass in the kernel; kept in the heap below 32 MB, and
/// trimmed only past 128 MB free, they are reused.
fn keep_frame_buffers() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 << 20);
    }
}

fn init_logging() {
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    let fmt = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if std::io::stderr().is_terminal() {
        fmt.compact().init();
    } else {
        fmt.json().init();
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Synth {
            scenario,
            seed,
            seconds,
            out,
            codec,
            clean,
            truth_only,
            json,
        } => {
            let scenario = Scenario::by_name(&scenario)?;
            let cfg = SynthConfig {
                scenario,
                seed,
                seconds,
                out_dir: out.clone(),
                codec,
                clean,
                truth_only,
            };
            tracing::info!(scenario = %cfg.scenario, seed, seconds, out = %out.display(), "synthesizing");
            let bar = progress_bar("rendering");
            let report = synth::synthesize(&cfg, |done, total| {
                if let Some(b) = &bar {
                    b.set_length(total as u64);
                    b.set_position(done as u64);
                }
            })
            .with_context(|| format!("synthesizing into {}", out.display()))?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            let summary = report.truth.summary();
            tracing::info!(
                frames = summary.n_frames,
                vehicles = summary.vehicles,
                render_fps = report.render_fps,
                "synthesized"
            );
            if json {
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
        Command::Stabilize {
            video,
            out,
            method,
            downsample,
        } => {
            let bar = progress_bar("aligning");
            let s = stabilize::stabilize_video(&video, method, downsample, |done, total| {
                if let Some(b) = &bar {
                    b.set_length(total.max(done));
                    b.set_position(done);
                }
            })?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            stabilize::write_csv(&out, &s)?;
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
                out.display()
            );
            Ok(())
        }
        Command::Bench {
            stage: BenchStage::Stabilize { truth, json, only },
        } => {
            let configs = [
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
            let configs: Vec<(Method, u32)> = configs
                .into_iter()
                .filter(|(m, _)| only.is_empty() || only.contains(m))
                .collect();
            let report = stabilize::bench::run(&truth, &configs)?;
            print_report(json, &report, stabilize::bench::format_table)
        }
        Command::Bench {
            stage:
                BenchStage::Detect {
                    truth,
                    json,
                    save,
                    true_background,
                    whole_frame,
                    detector,
                },
        } => {
            let t = urbanflow::truth::Truth::read(&truth)?;
            let mut opts = detect::DetectOptions::new(t.meta.m_per_px);
            opts.detector = detector.choice()?;
            opts.classical.coarse_search = !whole_frame;
            if true_background {
                let p = truth.join("background.png");
                anyhow::ensure!(p.is_file(), "{} has no background.png", truth.display());
                opts.background_image = Some(p);
            }
            let mut bars = StageBars::default();
            let run = detect::detect_video(
                &urbanflow::truth::TruthPaths::new(&truth).video(),
                &opts,
                &mut |stage, done, total| bars.update(stage, done, total),
            )?;
            bars.finish();
            if let Some(dir) = save {
                save_detections(&dir, &run)?;
            }
            let report = detect::bench::score(&t, &run, &opts.detector.name());
            print_report(json, &report, detect::bench::format_table)
        }
        Command::Bench {
            stage:
                BenchStage::Track {
                    truth,
                    json,
                    source,
                    save,
                    detector,
                },
        } => {
            let t = urbanflow::truth::Truth::read(&truth)?;
            let mut opts = detect::DetectOptions::new(t.meta.m_per_px);
            opts.detector = detector.choice()?;
            let source = source.source(&opts);
            let mut bars = StageBars::default();
            let (report, tracked, matches) = track::run(
                &truth,
                source,
                &Default::default(),
                &mut |stage, done, total| bars.update(stage, done, total),
            )?;
            bars.finish();
            if let Some(dir) = save {
                std::fs::create_dir_all(&dir)?;
                let world = track::world_of(&t);
                urbanflow::tracking::mot::write_motchallenge(
                    std::io::BufWriter::new(std::fs::File::create(dir.join("tracks.txt"))?),
                    &tracked,
                    &world,
                )?;
                write_tracks(&dir, &tracked)?;
                urbanflow::tracking::mot::write_truth_motchallenge(
                    std::io::BufWriter::new(std::fs::File::create(dir.join("gt.txt"))?),
                    &t.tracks,
                    &world,
                )?;
                track::write_switches(
                    std::io::BufWriter::new(std::fs::File::create(dir.join("switches.csv"))?),
                    &matches,
                )?;
            }
            print_report(json, &report, track::format_table)
        }
        Command::Bench {
            stage:
                BenchStage::Labels {
                    truth,
                    json,
                    site,
                    source,
                    save,
                    detector,
                },
        } => {
            let t = urbanflow::truth::Truth::read(&truth)?;
            let mut opts = detect::DetectOptions::new(t.meta.m_per_px);
            opts.detector = detector.choice()?;
            let source = source.source(&opts);
            let choice = match &site {
                Some(p) => labels::SiteChoice::File(p),
                None => labels::SiteChoice::Infer,
            };
            let mut bars = StageBars::default();
            let (report, out) = labels::run(
                &truth,
                source,
                choice,
                &Default::default(),
                &mut |stage, done, total| bars.update(stage, done, total),
            )?;
            bars.finish();
            if let Some(dir) = save {
                std::fs::create_dir_all(&dir)?;
                out.site.write(&dir.join("site.json"))?;
                write_tracks(&dir, &out.tracked)?;
                let mut w = csv::Writer::from_path(dir.join("pairs.csv"))?;
                for p in &out.pairs {
                    w.serialize(p)?;
                }
                w.flush()?;
            }
            print_report(json, &report, labels::format_table)
        }
        Command::Run {
            video,
            site,
            m_per_px,
            db,
            data_dir,
            second_look,
            detector,
        } => {
            let opts = worker::RunOptions {
                site,
                m_per_px,
                db,
                data_dir,
                detector: detector.choice()?,
                whole_frame: false,
                second_look,
            };
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            let mut bars = StageBars::default();
            let outcome = rt.block_on(worker::run(&video, &opts, &mut |stage, done, total| {
                bars.update(stage, done, total)
            }))?;
            bars.finish();
            match outcome {
                worker::RunOutcome::AlreadyIngested { recording } => println!(
                    "{} is already recording {recording} in {} (same content); nothing to do",
                    video.display(),
                    opts.db.display()
                ),
                worker::RunOutcome::Ingested(r) => {
                    for n in &r.site_notes {
                        println!("site: {n}");
                    }
                    println!(
                        "recording {}: {} tracks, {} points, {} pairs in {:.1} s; files in {}",
                        r.recording,
                        r.tracks,
                        r.points,
                        r.pairs,
                        r.seconds,
                        r.dir.display()
                    );
                }
            }
            Ok(())
        }
        Command::Batch {
            dirs,
            site,
            m_per_px,
            db,
            data_dir,
            retry_failed,
            second_look,
            detector,
        } => {
            let opts = batch::BatchOptions {
                dirs,
                retry_failed,
                run: worker::RunOptions {
                    site,
                    m_per_px,
                    db,
                    data_dir,
                    detector: detector.choice()?,
                    whole_frame: false,
                    second_look,
                },
            };
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            let bar = progress_bar_of("batch", "videos");
            let report = rt.block_on(batch::run(&opts, &mut |k, n, v| {
                if let Some(b) = &bar {
                    b.set_length(n as u64);
                    b.set_position(k as u64);
                    b.set_message(v.display().to_string());
                }
            }))?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            for (v, o) in &report.files {
                let line = match o {
                    batch::FileOutcome::Ingested { recording, seconds } => {
                        format!("ingested as recording {recording} in {seconds:.1} s")
                    }
                    batch::FileOutcome::AlreadyIngested { recording } => {
                        format!("already recording {recording}")
                    }
                    batch::FileOutcome::RunningElsewhere => {
                        "being ingested by another worker".into()
                    }
                    batch::FileOutcome::SkippedFailed(e) => {
                        format!("failed before, not retried (--retry-failed): {e}")
                    }
                    batch::FileOutcome::Failed(e) => format!("FAILED: {e}"),
                };
                println!("{}: {line}", v.display());
            }
            println!("{}", report.summary());
            if report.failed() > 0 {
                return Err(SomeFailed(report.failed()).into());
            }
            Ok(())
        }
        Command::Eval {
            truth,
            db,
            data_dir,
            recording,
            json,
        } => {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            let report = rt.block_on(eval::run(&truth, &db, &data_dir, recording))?;
            print_report(json, &report, eval::format_table)
        }
        Command::Bench {
            stage:
                BenchStage::Pipeline {
                    truth,
                    json,
                    whole_frame,
                    second_look,
                    detector,
                },
        } => {
            let report = urbanflow_ingest::pipeline_bench::run(
                &truth,
                detector.choice()?,
                whole_frame,
                second_look,
            )?;
            print_report(
                json,
                &report,
                urbanflow_ingest::pipeline_bench::format_table,
            )
        }
        Command::Detect {
            video,
            out,
            m_per_px,
            road_mask,
            detector,
        } => {
            anyhow::ensure!(
                m_per_px.is_finite() && m_per_px > 0.0,
                "--m-per-px must be a positive number of metres per pixel, not {m_per_px}"
            );
            let mut opts = detect::DetectOptions::new(m_per_px);
            opts.road_mask = road_mask;
            opts.detector = detector.choice()?;
            let mut bars = StageBars::default();
            let run = detect::detect_video(&video, &opts, &mut |stage, done, total| {
                bars.update(stage, done, total)
            })?;
            bars.finish();
            let dir = out
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .unwrap_or(std::path::Path::new("."));
            std::fs::create_dir_all(dir)?;
            let tmp = out.with_extension("csv.tmp");
            urbanflow::detection::write_csv(std::fs::File::create(&tmp)?, &run.detections)?;
            std::fs::rename(&tmp, &out)?;
            write_images(dir, &run)?;
            println!(
                "{} detections in {} frames in {:.1} s ({:.1} frames/s); wrote {}, background.png, road_mask.png",
                run.detections.len(),
                run.frames_detected,
                run.times.total_s(),
                run.stabilization.alignments.len() as f64 / run.times.total_s(),
                out.display()
            );
            Ok(())
        }
        Command::ExportTraining { truth, out, every } => {
            let s = detect::export::export_from_truth(&truth, &out, every)?;
            println!(
                "wrote {} training and {} validation images with {} boxes to {} (data.yaml, classes 0 car, 1 van, 2 truck, 3 bus)",
                s.train_images,
                s.val_images,
                s.boxes,
                out.display()
            );
            Ok(())
        }
        Command::SynthDb {
            scenario,
            first_seed,
            recordings,
            seconds,
            db,
            data_dir,
            json,
        } => {
            let opts = urbanflow_ingest::synth_db::SynthDbOptions {
                scenario,
                first_seed,
                recordings,
                seconds,
                db,
                data_dir,
            };
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            let bar = progress_bar_of("recordings", "recordings");
            let report = rt.block_on(urbanflow_ingest::synth_db::build(
                &opts,
                &mut |done, total| {
                    if let Some(b) = &bar {
                        b.set_length(total);
                        b.set_position(done);
                    }
                },
            ))?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            print_report(json, &report, |r| {
                format!(
                    "added {} recordings ({} already there), {} points; {} points in the database; {:.1} s\n",
                    r.added, r.skipped, r.points, r.points_in_db, r.seconds
                )
            })
        }
        Command::Doctor => {
            println!("opencv: {}", opencv::core::get_version_string()?);
            let backends = opencv::videoio::get_writer_backends()?;
            let names: Vec<String> = backends
                .iter()
                .filter_map(|b| opencv::videoio::get_backend_name(b).ok())
                .collect();
            println!("video writer backends: {}", names.join(", "));
            println!(
                "onnxruntime: {}",
                urbanflow_ingest::ort_runtime::describe()?
            );
            Ok(())
        }
    }
}

/// Writes `points.csv` and `tracks.csv` of tracked vehicles into `dir`.
fn write_tracks(
    dir: &std::path::Path,
    tracked: &urbanflow::tracking::pipeline::Tracked,
) -> Result<()> {
    let mut w = csv::Writer::from_path(dir.join("points.csv"))?;
    for p in &tracked.points {
        w.serialize(PointRow::from(p))?;
    }
    w.flush()?;
    let mut w = csv::Writer::from_path(dir.join("tracks.csv"))?;
    for tr in &tracked.tracks {
        w.serialize(tr)?;
    }
    w.flush()?;
    Ok(())
}

/// A track point as a flat CSV row.
#[derive(serde::Serialize)]
struct PointRow {
    track_id: i64,
    frame: u32,
    x_m: f64,
    y_m: f64,
    vx_mps: f64,
    vy_mps: f64,
    ax_mps2: f64,
    ay_mps2: f64,
    heading_rad: f64,
    section_id: Option<u32>,
    lane_id: Option<u32>,
    s_m: Option<f64>,
    d_m: Option<f64>,
    interpolated: u8,
}

impl From<&urbanflow::dataset::TrackPoint> for PointRow {
    fn from(p: &urbanflow::dataset::TrackPoint) -> Self {
        PointRow {
            track_id: p.track_id.0,
            frame: p.frame,
            x_m: p.x_m,
            y_m: p.y_m,
            vx_mps: p.vx_mps,
            vy_mps: p.vy_mps,
            ax_mps2: p.ax_mps2,
            ay_mps2: p.ay_mps2,
            heading_rad: p.heading_rad,
            section_id: p.road.map(|r| r.section_id.0),
            lane_id: p.road.map(|r| r.lane_id.0),
            s_m: p.road.map(|r| r.s_m),
            d_m: p.road.map(|r| r.d_m),
            interpolated: p.interpolated as u8,
        }
    }
}

/// One progress bar per stage of a multi-stage run.
#[derive(Default)]
struct StageBars {
    current: Option<(String, ProgressBar)>,
}

impl StageBars {
    fn update(&mut self, stage: &str, done: u64, total: u64) {
        if self.current.as_ref().is_none_or(|(s, _)| s != stage) {
            self.finish();
            self.current = progress_bar(stage).map(|b| (stage.to_string(), b));
        }
        if let Some((_, b)) = &self.current {
            b.set_length(total.max(done));
            b.set_position(done);
        }
    }

    fn finish(&mut self) {
        if let Some((_, b)) = self.current.take() {
            b.finish_and_clear();
        }
    }
}

fn write_images(dir: &std::path::Path, run: &detect::VideoDetections) -> Result<()> {
    use opencv::imgcodecs;
    let params = opencv::core::Vector::<i32>::new();
    let bg = run.background.to_mat()?;
    imgcodecs::imwrite(dir.join("background.png"), &bg, &params)?;
    imgcodecs::imwrite(dir.join("road_mask.png"), &run.road_mask, &params)?;
    Ok(())
}

fn save_detections(dir: &std::path::Path, run: &detect::VideoDetections) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    urbanflow::detection::write_csv(
        std::fs::File::create(dir.join("detections.csv"))?,
        &run.detections,
    )?;
    write_images(dir, run)
}

/// Prints a report as pretty JSON or as its table.
fn print_report<T: serde::Serialize>(
    json: bool,
    report: &T,
    table: fn(&T) -> String,
) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print!("{}", table(report));
    }
    Ok(())
}

/// A progress bar on a terminal; nothing otherwise (logs carry the news there).
fn progress_bar(what: &str) -> Option<ProgressBar> {
    progress_bar_of(what, "frames")
}

/// A progress bar counting `unit`s, on a terminal only.
fn progress_bar_of(what: &str, unit: &str) -> Option<ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let b = ProgressBar::new(0);
    let template = format!(
        "{{spinner}} {what} [{{bar:40}}] {{pos}}/{{len}} {unit} {{per_sec}} eta {{eta}} {{msg}}"
    );
    b.set_style(ProgressStyle::with_template(&template).expect("valid template"));
    Some(b)
}
