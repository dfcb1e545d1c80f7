//! `urbanflow-ingest`: turns drone videos into the UrbanFlow dataset, and makes the
//! synthetic drone videos (with exact ground truth) that every stage is measured on.
//! The commands live in [`cli`], one module each.

mod cli;

use anyhow::Result;
use clap::{Parser, Subcommand};
use cli::batch::SomeFailed;

#[derive(Parser)]
#[command(name = "urbanflow-ingest", version, about = "UrbanFlow ingest worker")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a synthetic drone video of a signalized intersection with its ground truth.
    Synth(cli::synth::SynthArgs),
    /// A database of synthetic recordings stored from their truth, no video (for the
    /// API and export benchmarks): seeds first-seed.. of a scenario, each `seconds` long.
    SynthDb(cli::synth::SynthDbArgs),
    /// Register every frame of a video to its frame 0: writes frame,h11..h33,score
    /// (frame_from_ref, as gt/homographies.csv; score 0 = the frame could not be aligned).
    Stabilize(cli::stabilize::StabilizeArgs),
    /// Ingest one video: every stage, into the database and the data directory.
    Run(cli::run::RunArgs),
    /// Ingest every new video under the folders (for cron): jobs by content hash, one
    /// worker per video at a time, a bad file fails its own job and the batch goes on.
    /// Exit status 1 when any video failed.
    Batch(cli::batch::BatchArgs),
    /// The figures of every stage for an ingested recording against its ground truth.
    Eval(cli::eval::EvalArgs),
    /// Evaluate a stage against the ground truth of a synthetic recording.
    Bench {
        #[command(subcommand)]
        stage: cli::bench::BenchStage,
    },
    /// Detect the vehicles of every frame: writes the detections CSV (oriented boxes in
    /// reference-frame pixels), the background and the road mask next to it.
    Detect(cli::detect::DetectArgs),
    /// Write a training set for a deep detector (frames + YOLO labels, Ultralytics
    /// layout) from a ground-truth folder.
    ExportTraining(cli::detect::ExportTrainingArgs),
    /// Check that OpenCV's video I/O and the ONNX Runtime library work here.
    Doctor,
}

fn main() -> std::process::ExitCode {
    keep_frame_buffers();
    urbanflow::cli::init_logging(urbanflow::cli::LogFormat::ByTerminal);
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Synth(a) => cli::synth::synth(a),
        Command::SynthDb(a) => cli::synth::synth_db(a),
        Command::Stabilize(a) => cli::stabilize::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Batch(a) => cli::batch::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Bench { stage } => cli::bench::run(stage),
        Command::Detect(a) => cli::detect::detect(a),
        Command::ExportTraining(a) => cli::detect::export_training(a),
        Command::Doctor => cli::doctor::run(),
    }
}
