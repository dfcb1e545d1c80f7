//! `urbanflow-ingest eval`: the figures of every stage bench for a recording that was
//! ingested (`run` or `batch`), read back from the database and its files, against a
//! ground-truth folder in the format of `shared/truth-format.md`. A truth folder with a
//! `site.json` (the synthetic generator writes one) is the truth of sections and lanes;
//! without one, the truth positions are located with the recording's own site, so the
//! lane figure then measures positions against lane boundaries only (`true_site` false).

use crate::bench::detect::score_detections;
use crate::bench::stabilize::corner_error_px;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::HashSet;
use std::path::Path;
use urbanflow::geometry::Homography;
use urbanflow::labels::eval::evaluate as evaluate_labels;
use urbanflow::site::SiteModel;
use urbanflow::site::infer::reframe;
use urbanflow::store::Store;
use urbanflow::tracking::mot::evaluate_with_matches;
use urbanflow::tracking::pipeline::Tracked;
use urbanflow::truth::Truth;
use urbanflow::types::RecordingId;

#[derive(Debug, Clone, Serialize)]
pub struct StabilizationFigures {
    pub corner_err_px_median: f64,
    pub corner_err_px_p99: f64,
    pub failed_frames: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct DetectionFigures {
    pub precision: f64,
    pub recall: f64,
    pub recall_stopped: f64,
    pub mean_iou: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrackingFigures {
    pub mota: f64,
    pub idf1: f64,
    pub id_switches: usize,
    pub fragmentations: usize,
    pub mostly_tracked: f64,
    pub pos_rmse_m: f64,
    pub speed_rmse_mps: f64,
    pub heading_rmse_deg: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct LabelFigures {
    pub maneuver_accuracy: f64,
    pub section_accuracy: f64,
    pub lane_accuracy: f64,
    pub true_site: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct PairFigures {
    pub pair_precision: f64,
    pub pair_recall: f64,
    pub first_through_accuracy: f64,
    pub pet_mae_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    pub recording: i64,
    pub stabilization: StabilizationFigures,
    pub detection: DetectionFigures,
    pub tracking: TrackingFigures,
    pub labels: LabelFigures,
    pub pairs: PairFigures,
}

#[derive(serde::Deserialize)]
struct StabRow {
    frame: u32,
    h11: f64,
    h12: f64,
    h13: f64,
    h21: f64,
    h22: f64,
    h23: f64,
    h31: f64,
    h32: f64,
    h33: f64,
    score: f64,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// What a stored stabilization says against the truth.
struct StabilizationErrors {
    /// The corner error of every aligned frame but the reference, sorted, px.
    errors_px: Vec<f64>,
    /// The frames aligned.
    aligned: HashSet<u32>,
    /// Frames that could not be aligned.
    failed: usize,
}

/// The corner errors of a recording's `stabilization.csv` at `path` against the truth.
fn stabilization_errors(path: &Path, truth: &Truth) -> Result<StabilizationErrors> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let (w, h) = (truth.meta.width as f64, truth.meta.height as f64);
    let mut errs = Vec::new();
    let mut aligned = HashSet::new();
    let mut failed = 0;
    for row in rdr.deserialize::<StabRow>() {
        let r = row.with_context(|| format!("{} is not a stabilization CSV", path.display()))?;
        if r.score <= 0.0 {
            failed += 1;
            continue;
        }
        aligned.insert(r.frame);
        if r.frame == 0 {
            continue;
        }
        if let Some(t) = truth.homographies.get(r.frame as usize) {
            let est = Homography::from_row_major([
                r.h11, r.h12, r.h13, r.h21, r.h22, r.h23, r.h31, r.h32, r.h33,
            ]);
            errs.push(corner_error_px(&est, &t.frame_from_ref(), w, h));
        }
    }
    errs.sort_by(f64::total_cmp);
    Ok(StabilizationErrors {
        errors_px: errs,
        aligned,
        failed,
    })
}

/// Evaluates recording `id` of database `db` (files under `data_dir`) against `truth_dir`.
pub async fn run(truth_dir: &Path, db: &Path, data_dir: &Path, id: i64) -> Result<EvalReport> {
    let truth = Truth::read(truth_dir)?;
    let store = Store::open_read_only(db).await?;
    let rec = store.read_recording(RecordingId(id)).await;
    store.close().await;
    let rec = rec.with_context(|| format!("recording {id} of {}", db.display()))?;
    if rec.meta.n_frames != truth.meta.n_frames {
        bail!(
            "recording {id} has {} frames, the truth in {} has {}: not the same video",
            rec.meta.n_frames,
            truth_dir.display(),
            truth.meta.n_frames
        );
    }
    let dir = data_dir.join(format!("recording={id}"));

    let stab = stabilization_errors(&dir.join("stabilization.csv"), &truth)?;

    // Detection.
    let path = dir.join("detections.csv");
    let dets = urbanflow::detection::read_csv(
        std::fs::File::open(&path).with_context(|| format!("cannot read {}", path.display()))?,
    )
    .with_context(|| format!("{} is not a detections CSV", path.display()))?;
    let d = score_detections(&truth, &dets, &stab.aligned, "stored");

    // Tracking, in the truth's world frame.
    let site_path = dir.join("site.json");
    let site = SiteModel::read(&site_path)?;
    let mut tracked = Tracked {
        tracks: rec.tracks.clone(),
        points: rec.points.clone(),
        raw: vec![None; rec.points.len()],
    };
    reframe(
        &mut tracked.points,
        &site.world(),
        &crate::bench::track::world_of(&truth),
    );
    let (mot, matches) = evaluate_with_matches(
        &truth.tracks,
        &tracked,
        truth.meta.fps,
        crate::bench::track::MATCH_IOU,
    );

    // Labels and pairs.
    let true_site_path = truth_dir.join("site.json");
    let (true_site, has_true_site) = if true_site_path.is_file() {
        (SiteModel::read(&true_site_path)?, true)
    } else {
        // The truth frame with our arms (shifted to the truth's centre).
        let mut s = site.clone();
        s.center_ref_px = truth.meta.center_ref_px;
        s.m_per_px = truth.meta.m_per_px;
        (s, false)
    };
    let l = evaluate_labels(
        &truth,
        &true_site,
        &site,
        &rec.tracks,
        &rec.points,
        &rec.pairs,
        &matches,
    );
    Ok(EvalReport {
        recording: id,
        stabilization: StabilizationFigures {
            corner_err_px_median: percentile(&stab.errors_px, 0.5),
            corner_err_px_p99: percentile(&stab.errors_px, 0.99),
            failed_frames: stab.failed,
        },
        detection: DetectionFigures {
            precision: d.precision,
            recall: d.recall,
            recall_stopped: d.recall_stopped,
            mean_iou: d.mean_iou,
        },
        tracking: TrackingFigures {
            mota: mot.mota,
            idf1: mot.idf1,
            id_switches: mot.id_switches,
            fragmentations: mot.fragmentations,
            mostly_tracked: mot.mostly_tracked,
            pos_rmse_m: mot.pos_rmse_m,
            speed_rmse_mps: mot.speed_rmse_mps,
            heading_rmse_deg: mot.heading_rmse_deg,
        },
        labels: LabelFigures {
            maneuver_accuracy: l.maneuver_accuracy,
            section_accuracy: l.section_accuracy,
            lane_accuracy: l.lane_accuracy,
            true_site: has_true_site,
        },
        pairs: PairFigures {
            pair_precision: l.pair_precision,
            pair_recall: l.pair_recall,
            first_through_accuracy: l.first_through_accuracy,
            pet_mae_s: l.pet_mae_s,
        },
    })
}

/// The report as a table.
pub fn format_table(r: &EvalReport) -> String {
    let (s, d, t, l, p) = (
        &r.stabilization,
        &r.detection,
        &r.tracking,
        &r.labels,
        &r.pairs,
    );
    format!(
        "recording {}\n\
         stabilization: corner error median {:.3} px, p99 {:.3} px, {} frames failed\n\
         detection:     precision {:.4}, recall {:.4} (stopped {:.4}), mean IoU {:.4}\n\
         tracking:      MOTA {:.4}, IDF1 {:.4}, {} ID switches, {} fragmentations, mostly tracked {:.3}; RMSE position {:.3} m, speed {:.3} m/s, heading {:.2} deg\n\
         labels:        maneuver {:.4}, section {:.4}, lane {:.4}{}\n\
         pairs:         precision {:.4}, recall {:.4}, first through {:.4}, PET MAE {:.3} s\n",
        r.recording,
        s.corner_err_px_median,
        s.corner_err_px_p99,
        s.failed_frames,
        d.precision,
        d.recall,
        d.recall_stopped,
        d.mean_iou,
        t.mota,
        t.idf1,
        t.id_switches,
        t.fragmentations,
        t.mostly_tracked,
        t.pos_rmse_m,
        t.speed_rmse_mps,
        t.heading_rmse_deg,
        l.maneuver_accuracy,
        l.section_accuracy,
        l.lane_accuracy,
        if l.true_site {
            ""
        } else {
            " (no site.json in the truth: lanes of the truth located with our site)"
        },
        p.pair_precision,
        p.pair_recall,
        p.first_through_accuracy,
        p.pet_mae_s
    )
}
