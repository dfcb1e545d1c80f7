//! `bench detect`: detections against the truth footprints of a synthetic recording, as
//! the paper's Table II measured its detector — precision, recall (and recall of the
//! vehicles standing still on their own), mean IoU of the oriented boxes, per class, and
//! frames per second of the whole run (stabilization and background included).
//!
//! Matching is per frame, greedy by IoU (≥ 0.5), one to one, over every truth vehicle.
//! Visible rows (gt `visible = 1`) are what recall counts; a detection matched to a
//! hidden or mostly-outside vehicle, or centred on one, is neither right nor wrong.

use crate::detect::VideoDetections;
use serde::Serialize;
use std::collections::BTreeMap;
use urbanflow::detection::Detection;
use urbanflow::geometry::{Vec2, WorldFromRef, convex_iou, point_in_convex};
use urbanflow::truth::{TrackRow, Truth};
use urbanflow::types::VehicleClass;

/// The IoU a detection needs to count as finding a vehicle.
pub const MATCH_IOU: f64 = 0.5;
/// Below this speed a vehicle counts as stopped, m/s (as gt/tracks_meta.csv counts).
pub const STOPPED_MPS: f64 = 0.1;

#[derive(Debug, Clone, Default, Serialize)]
pub struct ClassResult {
    /// Visible truth rows of this class.
    pub truth_rows: usize,
    pub recall: f64,
    pub mean_iou: f64,
    /// Share of the found ones given this class.
    pub class_accuracy: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct DetectReport {
    pub detector: String,
    pub frames: usize,
    pub truth_rows: usize,
    pub detections: usize,
    pub precision: f64,
    pub recall: f64,
    pub recall_stopped: f64,
    pub recall_moving: f64,
    pub mean_iou: f64,
    pub fps: f64,
    /// Missed visible rows that no detection touched, and those found only at IoU < 0.5.
    pub missed_unseen: usize,
    pub missed_low_iou: usize,
    pub per_class: BTreeMap<String, ClassResult>,
    /// Wall time shares: stabilization (with decoding and background samples), the
    /// background model, detection (with decoding).
    pub stabilize_s: f64,
    pub background_s: f64,
    pub detect_s: f64,
}

#[derive(Default)]
struct Tally {
    rows: usize,
    found: usize,
    iou_sum: f64,
    right_class: usize,
}

impl Tally {
    fn recall(&self) -> f64 {
        ratio(self.found, self.rows)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// Scores detections against the truth.
pub fn score(truth: &Truth, run: &VideoDetections, detector: &str) -> DetectReport {
    let scored_frames: std::collections::HashSet<u32> = run
        .stabilization
        .alignments
        .iter()
        .enumerate()
        .filter(|(_, a)| a.ok)
        .map(|(i, _)| i as u32)
        .collect();
    let mut r = score_detections(truth, &run.detections, &scored_frames, detector);
    let total_s = run.times.total_s();
    r.fps = if total_s > 0.0 {
        run.stabilization.alignments.len() as f64 / total_s
    } else {
        0.0
    };
    r.stabilize_s = run.times.stabilize_s;
    r.background_s = run.times.background_s;
    r.detect_s = run.times.detect_s;
    r
}

/// Scores detections on the frames `scored_frames` (those that were aligned); the
/// speed fields are left 0.
pub fn score_detections(
    truth: &Truth,
    detections: &[Detection],
    scored_frames: &std::collections::HashSet<u32>,
    detector: &str,
) -> DetectReport {
    let world = truth.meta.world();
    let mut by_frame: BTreeMap<u32, (Vec<&TrackRow>, Vec<&Detection>)> = BTreeMap::new();
    for r in &truth.tracks {
        by_frame.entry(r.frame).or_default().0.push(r);
    }
    for d in detections {
        by_frame.entry(d.frame).or_default().1.push(d);
    }
    let mut scores = Scores::default();
    for (frame, (rows, dets)) in &by_frame {
        if scored_frames.contains(frame) {
            scores.add_frame(rows, dets, &world);
        }
    }
    scores.report(detector, scored_frames.len(), detections.len())
}

/// One frame's truth rows matched to its detections: greedily by IoU (≥ [`MATCH_IOU`]),
/// one to one.
struct FrameMatch {
    /// Per truth row, its detection and their IoU.
    row_match: Vec<Option<(usize, f64)>>,
    /// Per detection, whether a truth row took it.
    det_used: Vec<bool>,
    /// Per truth row, the best IoU of any detection (matched or not).
    best_iou: Vec<f64>,
}

impl FrameMatch {
    fn of(feet: &[[Vec2; 4]], boxes: &[[Vec2; 4]]) -> FrameMatch {
        let mut cand: Vec<(f64, usize, usize)> = Vec::new();
        let mut best_iou = vec![0.0f64; feet.len()];
        for (i, f) in feet.iter().enumerate() {
            for (j, b) in boxes.iter().enumerate() {
                let iou = convex_iou(f, b);
                best_iou[i] = best_iou[i].max(iou);
                if iou >= MATCH_IOU {
                    cand.push((iou, i, j));
                }
            }
        }
        cand.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut row_match: Vec<Option<(usize, f64)>> = vec![None; feet.len()];
        let mut det_used = vec![false; boxes.len()];
        for (iou, i, j) in cand {
            if row_match[i].is_none() && !det_used[j] {
                row_match[i] = Some((j, iou));
                det_used[j] = true;
            }
        }
        FrameMatch {
            row_match,
            det_used,
            best_iou,
        }
    }
}

/// The tallies of [`score_detections`] over the frames scored so far.
#[derive(Default)]
struct Scores {
    all: Tally,
    stopped: Tally,
    moving: Tally,
    classes: BTreeMap<VehicleClass, Tally>,
    /// Detections that found a visible vehicle, and those on no vehicle at all.
    tp: usize,
    fp: usize,
    /// Visible rows missed with no overlapping detection, and found only below the IoU.
    unseen: usize,
    low_iou: usize,
}

impl Scores {
    fn add_frame(&mut self, rows: &[&TrackRow], dets: &[&Detection], world: &WorldFromRef) {
        let feet: Vec<[Vec2; 4]> = rows.iter().map(|r| r.footprint_ref_px(world)).collect();
        let boxes: Vec<[Vec2; 4]> = dets.iter().map(|d| d.corners()).collect();
        let FrameMatch {
            row_match,
            det_used,
            best_iou,
        } = FrameMatch::of(&feet, &boxes);
        for (i, r) in rows.iter().enumerate() {
            if r.visible == 0 {
                continue;
            }
            let is_stopped = r.speed_mps < STOPPED_MPS;
            let class = self.classes.entry(r.class).or_default();
            for t in [
                &mut self.all,
                if is_stopped {
                    &mut self.stopped
                } else {
                    &mut self.moving
                },
                class,
            ] {
                t.rows += 1;
                if let Some((j, iou)) = row_match[i] {
                    t.found += 1;
                    t.iou_sum += iou;
                    if dets[j].class == r.class {
                        t.right_class += 1;
                    }
                }
            }
            if row_match[i].is_none() {
                if best_iou[i] > 0.0 {
                    self.low_iou += 1;
                } else {
                    self.unseen += 1;
                }
            }
        }
        for (j, d) in dets.iter().enumerate() {
            if det_used[j] {
                let i = row_match
                    .iter()
                    .position(|m| m.is_some_and(|(k, _)| k == j));
                if i.is_some_and(|i| rows[i].visible == 1) {
                    self.tp += 1;
                }
                continue;
            }
            let on_hidden = rows
                .iter()
                .zip(&feet)
                .any(|(r, f)| r.visible == 0 && point_in_convex(f, d.center()));
            if !on_hidden {
                self.fp += 1;
            }
        }
    }

    fn report(self, detector: &str, frames: usize, detections: usize) -> DetectReport {
        let mean_iou = |t: &Tally| {
            if t.found == 0 {
                0.0
            } else {
                t.iou_sum / t.found as f64
            }
        };
        DetectReport {
            detector: detector.to_string(),
            frames,
            truth_rows: self.all.rows,
            detections,
            precision: ratio(self.tp, self.tp + self.fp),
            recall: self.all.recall(),
            recall_stopped: self.stopped.recall(),
            recall_moving: self.moving.recall(),
            mean_iou: mean_iou(&self.all),
            fps: 0.0,
            missed_unseen: self.unseen,
            missed_low_iou: self.low_iou,
            per_class: self
                .classes
                .into_iter()
                .map(|(c, t)| {
                    (
                        c.as_str().to_string(),
                        ClassResult {
                            truth_rows: t.rows,
                            recall: t.recall(),
                            mean_iou: mean_iou(&t),
                            class_accuracy: ratio(t.right_class, t.found),
                        },
                    )
                })
                .collect(),
            stabilize_s: 0.0,
            background_s: 0.0,
            detect_s: 0.0,
        }
    }
}

/// The report as a table.
pub fn format_table(r: &DetectReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "detector {}: {} frames, {} visible truth rows, {} detections\n",
        r.detector, r.frames, r.truth_rows, r.detections
    ));
    s.push_str(&format!(
        "precision {:.4}  recall {:.4}  (stopped {:.4}, moving {:.4})  mean IoU {:.4}\n",
        r.precision, r.recall, r.recall_stopped, r.recall_moving, r.mean_iou
    ));
    s.push_str(&format!(
        "missed: {} with no overlapping detection, {} found only at IoU < {MATCH_IOU}\n",
        r.missed_unseen, r.missed_low_iou
    ));
    s.push_str(&format!(
        "{:<8} {:>10} {:>8} {:>9} {:>10}\n",
        "class", "truth rows", "recall", "mean IoU", "class acc"
    ));
    for (c, v) in &r.per_class {
        s.push_str(&format!(
            "{:<8} {:>10} {:>8.4} {:>9.4} {:>10.4}\n",
            c, v.truth_rows, v.recall, v.mean_iou, v.class_accuracy
        ));
    }
    s.push_str(&format!(
        "speed: {:.1} frames/s end to end (stabilize {:.1} s, background {:.1} s, detect {:.1} s)\n",
        r.fps, r.stabilize_s, r.background_s, r.detect_s
    ));
    s
}
