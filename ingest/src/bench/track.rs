//! `bench track`: stabilization, detection and tracking of a synthetic recording against
//! its truth (MOTA, IDF1, identity switches, state errors), or the tracker alone on noisy
//! detections made from the truth.

use crate::detect::{self, DetectOptions};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;
use urbanflow::detection::Detection;
use urbanflow::geometry::WorldFromRef;
use urbanflow::tracking::mot::{
    Matches, MotReport, evaluate_with_matches, write_motchallenge, write_truth_motchallenge,
};
use urbanflow::tracking::pipeline::{Tracked, TrackingConfig, track_detections};
use urbanflow::tracking::simulate::{DetectorNoise, detections_from_truth};
use urbanflow::truth::{Truth, TruthPaths};

/// Oriented-box IoU at which a track point finds a truth vehicle.
pub const MATCH_IOU: f64 = 0.5;

/// Where the detections that are tracked come from.
pub enum TrackSource<'a> {
    /// Stabilize and detect the recording's video.
    Video(&'a DetectOptions),
    /// Detections saved earlier (`detect --out` or `bench detect --save`).
    Csv(&'a Path),
    /// The truth's footprints with this noise: the tracker measured alone.
    Simulated(DetectorNoise),
}

#[derive(Debug, Clone, Serialize)]
pub struct TrackBenchReport {
    /// "video", "csv" or "tracker-only".
    pub mode: String,
    pub frames: u32,
    pub detections: usize,
    #[serde(flatten)]
    pub mot: MotReport,
    /// Seconds spent detecting (stabilization included; 0 unless from the video) and
    /// tracking with smoothing.
    pub detect_s: f64,
    pub track_s: f64,
    /// Frames tracked per second (tracking and smoothing alone).
    pub track_fps: f64,
}

/// The world frame of a truth folder.
pub fn world_of(truth: &Truth) -> WorldFromRef {
    truth.meta.world()
}

/// The detections `source` gives for a truth folder: (mode name, detections, seconds
/// spent detecting, 0 unless from the video).
pub fn detections(
    truth_dir: &Path,
    truth: &Truth,
    source: TrackSource<'_>,
    progress: &mut dyn FnMut(&str, u64, u64),
) -> Result<(&'static str, Vec<Detection>, f64)> {
    let t0 = Instant::now();
    Ok(match source {
        TrackSource::Video(opts) => {
            let run = detect::detect_video(&TruthPaths::new(truth_dir).video(), opts, progress)?;
            ("video", run.detections, t0.elapsed().as_secs_f64())
        }
        TrackSource::Csv(path) => {
            let f = std::fs::File::open(path)
                .with_context(|| format!("cannot open detections {}", path.display()))?;
            let d = urbanflow::detection::read_csv(f)
                .with_context(|| format!("{} is not a detections CSV", path.display()))?;
            ("csv", d, 0.0)
        }
        TrackSource::Simulated(noise) => (
            "tracker-only",
            detections_from_truth(&truth.tracks, &world_of(truth), &noise),
            0.0,
        ),
    })
}

/// Runs the bench: detections from `source`, tracked and scored; the tracks and which
/// truth vehicle each stood for.
pub fn run(
    truth_dir: &Path,
    source: TrackSource<'_>,
    cfg: &TrackingConfig,
    progress: &mut dyn FnMut(&str, u64, u64),
) -> Result<(TrackBenchReport, Tracked, Matches)> {
    let truth = Truth::read(truth_dir)?;
    let world = world_of(&truth);
    let (mode, detections, detect_s) = detections(truth_dir, &truth, source, progress)?;
    let n_frames = truth.meta.n_frames;
    let t1 = Instant::now();
    let tracked = track_detections(&detections, &world, truth.meta.fps, n_frames, cfg);
    let track_s = t1.elapsed().as_secs_f64();
    let (mot, matches) = evaluate_with_matches(&truth.tracks, &tracked, truth.meta.fps, MATCH_IOU);
    Ok((
        TrackBenchReport {
            mode: mode.to_string(),
            frames: n_frames,
            detections: detections.len(),
            mot,
            detect_s,
            track_s,
            track_fps: if track_s > 0.0 {
                n_frames as f64 / track_s
            } else {
                0.0
            },
        },
        tracked,
        matches,
    ))
}

/// Writes the identity switches as CSV (`frame,truth_id,track_before,track_after`; frames
/// 0-based, as in the truth's `tracks.csv`).
pub fn write_switches(mut out: impl std::io::Write, matches: &Matches) -> std::io::Result<()> {
    writeln!(out, "frame,truth_id,track_before,track_after")?;
    for (frame, truth, before, after) in &matches.switches {
        writeln!(out, "{frame},{truth},{},{}", before.0, after.0)?;
    }
    out.flush()
}

/// Writes what `bench track --save` keeps into `dir` (created): the tracks (`tracks.txt`)
/// and the truth (`gt.txt`) in the MOTChallenge format, the identity switches
/// (`switches.csv`), and the smoothed points and tracks (`points.csv`, `tracks.csv`).
pub fn save(dir: &Path, truth: &Truth, tracked: &Tracked, matches: &Matches) -> Result<()> {
    use std::fs::File;
    use std::io::BufWriter;
    std::fs::create_dir_all(dir)?;
    let world = world_of(truth);
    write_motchallenge(
        BufWriter::new(File::create(dir.join("tracks.txt"))?),
        tracked,
        &world,
    )?;
    write_tracks(dir, tracked)?;
    write_truth_motchallenge(
        BufWriter::new(File::create(dir.join("gt.txt"))?),
        &truth.tracks,
        &world,
    )?;
    write_switches(
        BufWriter::new(File::create(dir.join("switches.csv"))?),
        matches,
    )?;
    Ok(())
}

/// Writes `points.csv` and `tracks.csv` of tracked vehicles into `dir`.
pub fn write_tracks(dir: &Path, tracked: &Tracked) -> Result<()> {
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

/// The report as a table.
pub fn format_table(r: &TrackBenchReport) -> String {
    let m = &r.mot;
    let mut s = String::new();
    s.push_str(&format!(
        "tracking ({}): {} frames, {} detections, {} truth tracks, {} tracks\n",
        r.mode, r.frames, r.detections, m.truth_tracks, m.tracks
    ));
    s.push_str(&format!(
        "MOTA {:.4}  IDF1 {:.4}  ID switches {}  fragmentations {}  mostly tracked {:.3}  mostly lost {:.3}\n",
        m.mota, m.idf1, m.id_switches, m.fragmentations, m.mostly_tracked, m.mostly_lost
    ));
    s.push_str(&format!(
        "{} visible truth rows: {} missed, {} false positives; mean IoU {:.3}\n",
        m.truth_rows, m.misses, m.false_positives, m.mean_iou
    ));
    s.push_str(&format!(
        "on matched rows: position RMSE {:.3} m, speed RMSE {:.3} m/s, heading RMSE {:.2} deg\n",
        m.pos_rmse_m, m.speed_rmse_mps, m.heading_rmse_deg
    ));
    s.push_str(&format!(
        "jerk RMS: raw {:.1} m/s^3, smoothed {:.2} m/s^3\n",
        m.jerk_raw_mps3, m.jerk_smoothed_mps3
    ));
    s.push_str(&format!(
        "speed: detection {:.1} s, tracking {:.2} s ({:.0} frames/s)\n",
        r.detect_s, r.track_s, r.track_fps
    ));
    s
}
