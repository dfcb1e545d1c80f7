//! Tracks against the truth: the CLEAR-MOT figures (MOTA, identity switches,
//! fragmentations, mostly tracked), IDF1, and the state errors on matched frames.
//!
//! A track's point matches a truth vehicle when their oriented boxes (world frame; the
//! track's box from its robust length and width and the point's heading) overlap at
//! IoU ≥ `match_iou`. Per frame the match of the previous frame is kept while it still
//! holds, the rest is a minimum-cost assignment on 1 − IoU (as the CLEAR-MOT papers and
//! py-motmetrics do). Truth rows with `visible = 0` are neither missed nor found: a point
//! matched to one, or centred on one, is neither right nor wrong.

use super::assign::assign;
use super::pipeline::Tracked;
use crate::geometry::{Vec2, box_corners, convex_iou, point_in_convex, wrap_angle};
use crate::truth::TrackRow;
use crate::types::TrackId;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

/// The figures of one evaluation.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MotReport {
    pub mota: f64,
    pub idf1: f64,
    pub id_switches: usize,
    pub fragmentations: usize,
    /// Share of truth tracks matched in at least 80% of their visible frames.
    pub mostly_tracked: f64,
    /// Share matched in at most 20%.
    pub mostly_lost: f64,
    pub truth_tracks: usize,
    pub tracks: usize,
    /// Visible truth rows, and how many were missed; track points that matched nothing.
    pub truth_rows: usize,
    pub misses: usize,
    pub false_positives: usize,
    /// On matched rows: centre distance, speed and heading errors.
    pub pos_rmse_m: f64,
    pub speed_rmse_mps: f64,
    pub heading_rmse_deg: f64,
    pub mean_iou: f64,
    /// RMS jerk (third difference of the centre) of the raw detections the tracks took
    /// and of the smoothed trajectories on the same frames, m/s³.
    pub jerk_raw_mps3: f64,
    pub jerk_smoothed_mps3: f64,
}

struct Hyp {
    track: TrackId,
    corners: [Vec2; 4],
    center: Vec2,
    speed: f64,
    heading: f64,
}

fn truth_corners(r: &TrackRow) -> [Vec2; 4] {
    box_corners(
        Vec2::new(r.x_m, r.y_m),
        r.heading_rad,
        r.length_m,
        r.width_m,
    )
}

fn iou_if_near(a: &[Vec2; 4], ac: Vec2, b: &[Vec2; 4], bc: Vec2, reach: f64) -> f64 {
    if (ac - bc).norm() > reach {
        0.0
    } else {
        convex_iou(a, b)
    }
}

fn rms(sum_sq: f64, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        (sum_sq / n as f64).sqrt()
    }
}

/// Evaluates `tracked` against the truth rows of a recording at `fps`.
pub fn evaluate(truth: &[TrackRow], tracked: &Tracked, fps: f64, match_iou: f64) -> MotReport {
    evaluate_with_matches(truth, tracked, fps, match_iou).0
}

/// Which track stands for which truth vehicle.
#[derive(Debug, Clone, Default)]
pub struct Matches {
    /// Per visible truth row that was matched: (frame, truth track id, track id).
    pub rows: Vec<(u32, i64, TrackId)>,
    /// Per identity switch: (frame, truth track id, the track before, the track after).
    pub switches: Vec<(u32, i64, TrackId, TrackId)>,
    /// The one-to-one truth-to-track assignment behind IDF1 (most frames in common).
    pub tracks: HashMap<i64, TrackId>,
}

/// [`evaluate`], with the matches behind its figures.
pub fn evaluate_with_matches(
    truth: &[TrackRow],
    tracked: &Tracked,
    fps: f64,
    match_iou: f64,
) -> (MotReport, Matches) {
    let mut c = Clear::default();
    for (rows, hyps) in frames_of(truth, tracked).values() {
        c.frame(rows, hyps, match_iou);
    }
    let (idtp, assignment) = id_assignment(&c.status, &c.pair_hits, tracked);
    let mut matches = c.matches;
    matches.tracks = assignment;
    let coverage = Coverage::of(&c.status);
    let n_gt_tracks = c.status.len();
    let (n_rows, n_matched) = (c.n_rows, c.n_matched);
    let share = |k: usize, n: usize| if n == 0 { 0.0 } else { k as f64 / n as f64 };
    let (jerk_raw, jerk_smooth) = jerks(tracked, fps);
    let report = MotReport {
        mota: if n_rows == 0 {
            0.0
        } else {
            1.0 - (c.misses + c.false_positives + c.switches) as f64 / n_rows as f64
        },
        idf1: if n_rows + c.n_hyp_counted == 0 {
            0.0
        } else {
            2.0 * idtp / (n_rows + c.n_hyp_counted) as f64
        },
        id_switches: c.switches,
        fragmentations: coverage.fragmentations,
        mostly_tracked: share(coverage.mostly_tracked, n_gt_tracks),
        mostly_lost: share(coverage.mostly_lost, n_gt_tracks),
        truth_tracks: n_gt_tracks,
        tracks: tracked.tracks.len(),
        truth_rows: n_rows,
        misses: c.misses,
        false_positives: c.false_positives,
        pos_rmse_m: rms(c.se_pos, n_matched),
        speed_rmse_mps: rms(c.se_speed, n_matched),
        heading_rmse_deg: rms(c.se_head, n_matched),
        mean_iou: if n_matched == 0 {
            0.0
        } else {
            c.iou_sum / n_matched as f64
        },
        jerk_raw_mps3: jerk_raw,
        jerk_smoothed_mps3: jerk_smooth,
    };
    (report, matches)
}

/// Fallback footprint of a track without a size of its own (length, width), m.
const DEFAULT_TRACK_SIZE_M: (f64, f64) = (4.5, 1.8);

/// Beyond its length plus this, a track's point is too far from a truth vehicle to
/// overlap it (the IoU is not computed), m.
const MATCH_REACH_BEYOND_LENGTH_M: f64 = 12.0;

/// Each frame's truth rows and track points (as boxes).
fn frames_of<'a>(
    truth: &'a [TrackRow],
    tracked: &Tracked,
) -> BTreeMap<u32, (Vec<&'a TrackRow>, Vec<Hyp>)> {
    let size: HashMap<TrackId, (f64, f64)> = tracked
        .tracks
        .iter()
        .map(|t| (t.track_id, (t.length_m, t.width_m)))
        .collect();
    let mut frames: BTreeMap<u32, (Vec<&TrackRow>, Vec<Hyp>)> = BTreeMap::new();
    for r in truth {
        frames.entry(r.frame).or_default().0.push(r);
    }
    for p in &tracked.points {
        let (l, w) = size
            .get(&p.track_id)
            .copied()
            .unwrap_or(DEFAULT_TRACK_SIZE_M);
        let center = Vec2::new(p.x_m, p.y_m);
        frames.entry(p.frame).or_default().1.push(Hyp {
            track: p.track_id,
            corners: box_corners(center, p.heading_rad, l, w),
            center,
            speed: p.vx_mps.hypot(p.vy_mps),
            heading: p.heading_rad,
        });
    }
    frames
}

/// The CLEAR-MOT tallies over the frames seen so far.
#[derive(Default)]
struct Clear {
    matches: Matches,
    last_match: HashMap<i64, TrackId>,
    /// Per truth track, in frame order, whether each visible row was matched.
    status: HashMap<i64, Vec<bool>>,
    /// Frames in which a truth vehicle and a track overlapped (for IDF1).
    pair_hits: HashMap<(i64, TrackId), usize>,
    misses: usize,
    false_positives: usize,
    switches: usize,
    /// Track points that count for IDF1 (not on hidden vehicles).
    n_hyp_counted: usize,
    /// Squared errors on matched rows: position, speed, heading.
    se_pos: f64,
    se_speed: f64,
    se_head: f64,
    iou_sum: f64,
    n_matched: usize,
    /// Visible truth rows.
    n_rows: usize,
}

/// One frame's matching: per truth row its point, per point whether it was taken.
struct FrameMatch {
    gt_match: Vec<Option<usize>>,
    hyp_used: Vec<bool>,
}

impl Clear {
    fn frame(&mut self, rows: &[&TrackRow], hyps: &[Hyp], match_iou: f64) {
        let gt_corners: Vec<[Vec2; 4]> = rows.iter().map(|r| truth_corners(r)).collect();
        let reach: Vec<f64> = rows
            .iter()
            .map(|r| r.length_m + MATCH_REACH_BEYOND_LENGTH_M)
            .collect();
        let iou: Vec<Vec<f64>> = rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let c = Vec2::new(r.x_m, r.y_m);
                hyps.iter()
                    .map(|h| iou_if_near(&gt_corners[i], c, &h.corners, h.center, reach[i]))
                    .collect()
            })
            .collect();
        let m = self.assign_frame(rows, hyps, &iou, match_iou);
        self.count_rows(rows, hyps, &iou, &m, match_iou);
        self.count_points(rows, hyps, &gt_corners, &m);
    }

    /// Last frame's matches that still hold kept, the rest by minimum cost.
    fn assign_frame(
        &self,
        rows: &[&TrackRow],
        hyps: &[Hyp],
        iou: &[Vec<f64>],
        match_iou: f64,
    ) -> FrameMatch {
        let mut gt_match: Vec<Option<usize>> = vec![None; rows.len()];
        let mut hyp_used = vec![false; hyps.len()];
        for (i, r) in rows.iter().enumerate() {
            if let Some(prev) = self.last_match.get(&r.track_id)
                && let Some(j) = hyps.iter().position(|h| h.track == *prev)
                && !hyp_used[j]
                && iou[i][j] >= match_iou
            {
                gt_match[i] = Some(j);
                hyp_used[j] = true;
            }
        }
        let free_gt: Vec<usize> = (0..rows.len()).filter(|&i| gt_match[i].is_none()).collect();
        let free_hyp: Vec<usize> = (0..hyps.len()).filter(|&j| !hyp_used[j]).collect();
        let cost: Vec<f64> = free_gt
            .iter()
            .flat_map(|&i| free_hyp.iter().map(move |&j| (i, j)))
            .map(|(i, j)| 1.0 - iou[i][j])
            .collect();
        for (a, b) in assign(&cost, free_gt.len(), free_hyp.len(), 1.0 - match_iou) {
            gt_match[free_gt[a]] = Some(free_hyp[b]);
            hyp_used[free_hyp[b]] = true;
        }
        FrameMatch { gt_match, hyp_used }
    }

    /// Misses, matches, switches and state errors of the visible truth rows.
    fn count_rows(
        &mut self,
        rows: &[&TrackRow],
        hyps: &[Hyp],
        iou: &[Vec<f64>],
        m: &FrameMatch,
        match_iou: f64,
    ) {
        for (i, r) in rows.iter().enumerate() {
            if r.visible == 0 {
                continue;
            }
            self.n_rows += 1;
            for (j, h) in hyps.iter().enumerate() {
                if iou[i][j] >= match_iou {
                    *self.pair_hits.entry((r.track_id, h.track)).or_default() += 1;
                }
            }
            let st = self.status.entry(r.track_id).or_default();
            match m.gt_match[i] {
                None => {
                    self.misses += 1;
                    st.push(false);
                }
                Some(j) => {
                    st.push(true);
                    let h = &hyps[j];
                    self.matches.rows.push((r.frame, r.track_id, h.track));
                    if let Some(&before) = self.last_match.get(&r.track_id)
                        && before != h.track
                    {
                        self.switches += 1;
                        self.matches
                            .switches
                            .push((r.frame, r.track_id, before, h.track));
                    }
                    self.last_match.insert(r.track_id, h.track);
                    self.n_matched += 1;
                    self.iou_sum += iou[i][j];
                    self.se_pos += (h.center - Vec2::new(r.x_m, r.y_m)).norm_squared();
                    self.se_speed += (h.speed - r.speed_mps).powi(2);
                    self.se_head += wrap_angle(h.heading - r.heading_rad).to_degrees().powi(2);
                }
            }
        }
    }

    /// The track points that count, and the false positives among them: a point matched
    /// to a hidden vehicle, or unmatched on one, is neither.
    fn count_points(
        &mut self,
        rows: &[&TrackRow],
        hyps: &[Hyp],
        gt_corners: &[[Vec2; 4]],
        m: &FrameMatch,
    ) {
        let mut hyp_ignored = vec![false; hyps.len()];
        for (i, r) in rows.iter().enumerate() {
            if r.visible == 0
                && let Some(j) = m.gt_match[i]
            {
                hyp_ignored[j] = true;
            }
        }
        for (j, h) in hyps.iter().enumerate() {
            let on_hidden = rows
                .iter()
                .zip(gt_corners)
                .any(|(r, c)| r.visible == 0 && point_in_convex(c, h.center));
            if hyp_ignored[j] || (!m.hyp_used[j] && on_hidden) {
                continue;
            }
            self.n_hyp_counted += 1;
            if !m.hyp_used[j] {
                self.false_positives += 1;
            }
        }
    }
}

/// IDF1's one-to-one truth-to-track assignment with the most frames in common: the
/// frames it gets right (IDTP) and the assignment.
fn id_assignment(
    status: &HashMap<i64, Vec<bool>>,
    pair_hits: &HashMap<(i64, TrackId), usize>,
    tracked: &Tracked,
) -> (f64, HashMap<i64, TrackId>) {
    let gt_ids: Vec<i64> = status.keys().copied().collect();
    let hyp_ids: Vec<TrackId> = tracked.tracks.iter().map(|t| t.track_id).collect();
    let hyp_col: HashMap<TrackId, usize> =
        hyp_ids.iter().enumerate().map(|(k, id)| (*id, k)).collect();
    let gt_row: HashMap<i64, usize> = gt_ids.iter().enumerate().map(|(k, id)| (*id, k)).collect();
    let mut cost = vec![0.0; gt_ids.len() * hyp_ids.len()];
    for ((g, h), n) in pair_hits {
        if let (Some(&r), Some(&c)) = (gt_row.get(g), hyp_col.get(h)) {
            cost[r * hyp_ids.len() + c] = -(*n as f64);
        }
    }
    let assignment = assign(&cost, gt_ids.len(), hyp_ids.len(), -0.5);
    let idtp: f64 = assignment
        .iter()
        .map(|&(r, c)| -cost[r * hyp_ids.len() + c])
        .sum();
    let tracks = assignment
        .into_iter()
        .map(|(r, c)| (gt_ids[r], hyp_ids[c]))
        .collect();
    (idtp, tracks)
}

/// Matched in at least this share of its visible frames, a truth track is mostly
/// tracked...
const MOSTLY_TRACKED_SHARE: f64 = 0.8;
/// ...and in at most this share, mostly lost.
const MOSTLY_LOST_SHARE: f64 = 0.2;

/// How well the truth tracks were covered.
struct Coverage {
    /// Interruptions of a tracked stretch taken up again later.
    fragmentations: usize,
    mostly_tracked: usize,
    mostly_lost: usize,
}

impl Coverage {
    fn of(status: &HashMap<i64, Vec<bool>>) -> Coverage {
        let mut frags = 0;
        let (mut mt, mut ml) = (0usize, 0usize);
        for st in status.values() {
            let share = st.iter().filter(|&&m| m).count() as f64 / st.len() as f64;
            if share >= MOSTLY_TRACKED_SHARE {
                mt += 1;
            } else if share <= MOSTLY_LOST_SHARE {
                ml += 1;
            }
            let mut was = false;
            let mut gap = false;
            for &m in st {
                if m {
                    if gap {
                        frags += 1;
                    }
                    was = true;
                    gap = false;
                } else if was {
                    gap = true;
                }
            }
        }
        Coverage {
            fragmentations: frags,
            mostly_tracked: mt,
            mostly_lost: ml,
        }
    }
}

/// RMS jerk of the raw centres and of the smoothed ones, over every run of four
/// consecutive frames of a track that all had a detection.
fn jerks(tracked: &Tracked, fps: f64) -> (f64, f64) {
    let (mut raw, mut smooth, mut n) = (0.0, 0.0, 0usize);
    let pts = &tracked.points;
    for i in 3..pts.len() {
        let w = &pts[i - 3..=i];
        let same_track = w.iter().all(|p| p.track_id == w[0].track_id);
        let consecutive = w.windows(2).all(|a| a[1].frame == a[0].frame + 1);
        let raws: Option<Vec<Vec2>> = (i - 3..=i)
            .map(|k| {
                tracked
                    .raw
                    .get(k)
                    .copied()
                    .flatten()
                    .map(|r| Vec2::new(r[0], r[1]))
            })
            .collect();
        let (true, true, Some(r)) = (same_track, consecutive, raws) else {
            continue;
        };
        let third = |p: [Vec2; 4]| (p[3] - 3.0 * p[2] + 3.0 * p[1] - p[0]) * fps.powi(3);
        raw += third([r[0], r[1], r[2], r[3]]).norm_squared();
        let s: Vec<Vec2> = w.iter().map(|p| Vec2::new(p.x_m, p.y_m)).collect();
        smooth += third([s[0], s[1], s[2], s[3]]).norm_squared();
        n += 1;
    }
    (rms(raw, n), rms(smooth, n))
}

/// The axis-aligned bounds (x0, y0, x1, y1) of four corners.
fn aabb(corners: &[Vec2; 4]) -> (f64, f64, f64, f64) {
    corners.iter().fold(
        (f64::MAX, f64::MAX, f64::MIN, f64::MIN),
        |(a, b, c, d), q| (a.min(q.x), b.min(q.y), c.max(q.x), d.max(q.y)),
    )
}

/// Writes tracks in the MOTChallenge text format, one line per track point:
/// `frame,id,bb_left,bb_top,bb_width,bb_height,conf,x,y,z` — frames 1-based (as
/// MOTChallenge counts them), the axis-aligned bounds of the oriented box in
/// reference-frame pixels, conf 1 (-1 is the format's "unknown"; 1 keeps TrackEval's
/// confidence filter happy), x, y the centre in world metres and z = -1.
pub fn write_motchallenge(
    mut w: impl std::io::Write,
    tracked: &Tracked,
    world: &crate::geometry::WorldFromRef,
) -> std::io::Result<()> {
    let size: HashMap<TrackId, (f64, f64)> = tracked
        .tracks
        .iter()
        .map(|t| (t.track_id, (t.length_m, t.width_m)))
        .collect();
    let mut pts: Vec<&crate::dataset::TrackPoint> = tracked.points.iter().collect();
    pts.sort_by_key(|p| (p.frame, p.track_id));
    for p in pts {
        let (l, wd) = size.get(&p.track_id).copied().unwrap_or((4.5, 1.8));
        let corners = box_corners(Vec2::new(p.x_m, p.y_m), p.heading_rad, l, wd)
            .map(|c| world.ref_from_world(c));
        let (x0, y0, x1, y1) = aabb(&corners);
        writeln!(
            w,
            "{},{},{:.2},{:.2},{:.2},{:.2},1,{:.3},{:.3},-1",
            p.frame + 1,
            p.track_id,
            x0,
            y0,
            x1 - x0,
            y1 - y0,
            p.x_m,
            p.y_m
        )?;
    }
    Ok(())
}

/// The truth's visible rows in the same MOTChallenge format (a `gt.txt` for TrackEval or
/// py-motmetrics), conf 1, class and visibility columns left out.
pub fn write_truth_motchallenge(
    mut w: impl std::io::Write,
    rows: &[TrackRow],
    world: &crate::geometry::WorldFromRef,
) -> std::io::Result<()> {
    let mut rows: Vec<&TrackRow> = rows.iter().filter(|r| r.visible == 1).collect();
    rows.sort_by_key(|r| (r.frame, r.track_id));
    for r in rows {
        let corners = truth_corners(r).map(|c| world.ref_from_world(c));
        let (x0, y0, x1, y1) = aabb(&corners);
        writeln!(
            w,
            "{},{},{:.2},{:.2},{:.2},{:.2},1,{:.3},{:.3},-1",
            r.frame + 1,
            r.track_id,
            x0,
            y0,
            x1 - x0,
            y1 - y0,
            r.x_m,
            r.y_m
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{Track, TrackPoint};
    use crate::types::VehicleClass;

    /// Two vehicles driving east on parallel lanes 4 m apart at 10 m/s, 100 frames.
    fn truth() -> Vec<TrackRow> {
        let mut rows = Vec::new();
        for f in 0..100u32 {
            for (id, y) in [(1i64, 0.0), (2, 4.0)] {
                let x = -20.0 + f as f64 / 3.0;
                rows.push(TrackRow {
                    frame: f,
                    track_id: id,
                    x_ref_px: 0.0,
                    y_ref_px: 0.0,
                    x_m: x,
                    y_m: y,
                    heading_rad: 0.0,
                    speed_mps: 10.0,
                    length_m: 4.5,
                    width_m: 1.8,
                    class: VehicleClass::Car,
                    visible: 1,
                });
            }
        }
        rows
    }

    /// Tracks following the truth, with `id_of(truth id, frame)` as their ids (None = not
    /// tracked in that frame).
    fn tracked(rows: &[TrackRow], id_of: impl Fn(i64, u32) -> Option<i64>) -> Tracked {
        let mut out = Tracked::default();
        let mut ids = std::collections::BTreeSet::new();
        for r in rows {
            let Some(id) = id_of(r.track_id, r.frame) else {
                continue;
            };
            ids.insert(id);
            out.points.push(TrackPoint {
                track_id: TrackId(id),
                frame: r.frame,
                x_m: r.x_m + 0.1,
                y_m: r.y_m,
                vx_mps: 10.0,
                vy_mps: 0.0,
                ax_mps2: 0.0,
                ay_mps2: 0.0,
                heading_rad: 0.0,
                road: None,
                interpolated: false,
            });
            out.raw.push(Some([r.x_m + 0.1, r.y_m]));
        }
        out.points.sort_by_key(|p| (p.track_id, p.frame));
        out.tracks = ids
            .into_iter()
            .map(|id| Track {
                track_id: TrackId(id),
                class: VehicleClass::Car,
                length_m: 4.5,
                width_m: 1.8,
                first_frame: 0,
                last_frame: 99,
                maneuver: None,
                entry_section: None,
                exit_section: None,
            })
            .collect();
        out
    }

    #[test]
    fn perfect_tracks_score_one() {
        let rows = truth();
        let r = evaluate(&rows, &tracked(&rows, |id, _| Some(id)), 30.0, 0.5);
        assert!(
            (r.mota - 1.0).abs() < 1e-12 && (r.idf1 - 1.0).abs() < 1e-12,
            "{r:?}"
        );
        assert_eq!((r.id_switches, r.fragmentations, r.misses), (0, 0, 0));
        assert!((r.pos_rmse_m - 0.1).abs() < 1e-9);
        assert!(r.mostly_tracked == 1.0);
    }

    #[test]
    fn a_swap_is_one_switch_per_vehicle_and_costs_idf1() {
        let rows = truth();
        // From frame 50 on the two tracks trade vehicles.
        let (r, m) = evaluate_with_matches(
            &rows,
            &tracked(&rows, |id, f| Some(if f < 50 { id } else { 3 - id })),
            30.0,
            0.5,
        );
        assert_eq!(r.id_switches, 2);
        let mut switches = m.switches.clone();
        switches.sort_by_key(|s| s.1);
        assert_eq!(
            switches,
            vec![
                (50, 1, TrackId(1), TrackId(2)),
                (50, 2, TrackId(2), TrackId(1))
            ]
        );
        assert!((r.mota - (1.0 - 2.0 / 200.0)).abs() < 1e-12);
        assert!((r.idf1 - 0.5).abs() < 1e-12, "{}", r.idf1);
    }

    #[test]
    fn a_gap_is_a_fragmentation_and_its_misses() {
        let rows = truth();
        let r = evaluate(
            &rows,
            &tracked(&rows, |id, f| {
                (id == 2 || !(40..50).contains(&f)).then_some(id)
            }),
            30.0,
            0.5,
        );
        assert_eq!((r.fragmentations, r.misses, r.id_switches), (1, 10, 0));
        assert!((r.mota - 0.95).abs() < 1e-12);
    }

    #[test]
    fn points_far_from_every_vehicle_are_false_positives() {
        let rows = truth();
        let mut t = tracked(&rows, |id, _| Some(id));
        for p in t.points.iter_mut().filter(|p| p.track_id == TrackId(2)) {
            p.y_m += 3.0; // a lane off: IoU 0
        }
        let r = evaluate(&rows, &t, 30.0, 0.5);
        assert_eq!((r.misses, r.false_positives), (100, 100));
        assert!((r.mota - 0.0).abs() < 1e-12);
    }

    #[test]
    fn the_motchallenge_file_has_one_line_per_point() {
        let rows = truth();
        let t = tracked(&rows, |id, _| Some(id));
        let world = crate::geometry::WorldFromRef {
            m_per_px: 0.1,
            center_ref_px: Vec2::new(500.0, 300.0),
        };
        let mut buf = Vec::new();
        write_motchallenge(&mut buf, &t, &world).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 200);
        let f: Vec<f64> = lines[0].split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(f.len(), 10);
        assert_eq!((f[0], f[1]), (1.0, 1.0));
        // 4.5 m x 1.8 m heading east at 0.1 m/px: a 45 x 18 px box.
        assert!(
            (f[4] - 45.0).abs() < 0.01 && (f[5] - 18.0).abs() < 0.01,
            "{lines:?}"
        );
    }
}
