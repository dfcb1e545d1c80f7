//! Offline smoothing of a finished track: the Rauch–Tung–Striebel smoother over its
//! measured centres gives position and velocity per frame, acceleration comes from the
//! smoothed velocity, heading from the direction of travel (held while the vehicle stands,
//! when the velocity says nothing about it), length and width from robust statistics of
//! the whole boxes the track took. Frames without a detection are filled by the smoother
//! and flagged as interpolated.

use super::kalman::{CvModel, Gaussian};
use crate::dataset::{Track, TrackPoint};
use crate::geometry::wrap_angle;
use crate::stats::median;
use crate::types::{TrackId, VehicleClass};
use nalgebra::Vector2;
use std::collections::{BTreeMap, HashMap};
use std::f64::consts::{FRAC_PI_2, PI};

/// Tuning of the smoother.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothConfig {
    /// The motion model of the smoother (its acceleration noise sets how much it bends).
    pub model: CvModel,
    /// Above this speed the direction of travel is the heading, m/s; below it the heading
    /// is held from the nearest frame that was faster.
    pub heading_min_mps: f64,
    /// Acceleration is the slope of the smoothed velocity over ±this long, s.
    pub accel_half_window_s: f64,
    /// A box whose length differs from the track's counts with this much more
    /// measurement uncertainty per metre of difference, m/m (its centre may be off by
    /// half the difference; weighted more than that, such boxes barely pull the track).
    /// A box cut by the frame's border counts by the length it was completed to.
    pub misfit_sd_per_m: f64,
    /// A gap unseen longer than this is bridged at constant velocity between the
    /// stretches on either side, each smoothed on its own, s: over tens of seconds
    /// unseen (a vehicle that stood in the background) the motion model's bends would
    /// carry the track far from both ends and back.
    pub max_smoothed_gap_s: f64,
}

impl Default for SmoothConfig {
    fn default() -> Self {
        SmoothConfig {
            model: CvModel {
                accel_psd: 1.0,
                meas_sd_m: 0.2,
            },
            heading_min_mps: 1.5,
            accel_half_window_s: 0.4,
            misfit_sd_per_m: 2.0,
            max_smoothed_gap_s: 3.0,
        }
    }
}

/// One detection as a track took it, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackObservation {
    /// Box centre, m.
    pub x_m: f64,
    pub y_m: f64,
    /// Box length and width, m.
    pub length_m: f64,
    pub width_m: f64,
    pub class: VehicleClass,
    pub score: f32,
    /// The box shows the whole vehicle (not completed at the frame border, not an
    /// axis-aligned box whose length and width are unknown): it counts for the size.
    pub whole: bool,
    /// The box's long axis in the world frame (rad, modulo π); `None` when the detector
    /// does not know it (axis-aligned boxes).
    pub axis_rad: Option<f64>,
}

/// Smooths one track. `frames` runs from the first to the last frame of the track in
/// order (frames may be skipped, e.g. where stabilization failed), with the observation
/// the track took in each, `None` where it coasted. Returns `None` when the track has no
/// observation at all.
pub fn smooth_track(
    id: TrackId,
    frames: &[(u32, Option<TrackObservation>)],
    fps: f64,
    cfg: &SmoothConfig,
    flow: Option<&FlowField>,
) -> Option<(Track, Vec<TrackPoint>)> {
    let seen: Vec<&TrackObservation> = frames.iter().filter_map(|(_, o)| o.as_ref()).collect();
    if seen.is_empty() {
        return None;
    }
    // Every frame from the first to the last, so that the gaps are filled frame by frame.
    let (first, last) = (frames[0].0, frames[frames.len() - 1].0);
    let by_frame: BTreeMap<u32, &TrackObservation> = frames
        .iter()
        .filter_map(|(f, o)| o.as_ref().map(|o| (*f, o)))
        .collect();
    let all: Vec<u32> = (first..=last).collect();
    let t: Vec<f64> = all.iter().map(|&f| f as f64 / fps).collect();
    let (length_m, width_m) = robust_size(&seen);
    // A box shorter or longer than the vehicle is a part of it, a merge with another,
    // or a box cut by the frame's border and completed to its class's typical length:
    // its centre may be off by up to half the difference, and counts as less certain
    // the more it differs.
    let z: Vec<Option<(Vector2<f64>, f64)>> = all
        .iter()
        .map(|f| {
            by_frame.get(f).map(|o| {
                let off = cfg.misfit_sd_per_m * (o.length_m - length_m).abs();
                (Vector2::new(o.x_m, o.y_m), cfg.model.meas_sd_m.hypot(off))
            })
        })
        .collect();
    let states = smooth_stretches(&cfg.model, &t, &z, cfg.max_smoothed_gap_s);

    let n = all.len();
    let half = ((cfg.accel_half_window_s * fps).round() as usize).max(1);
    let vel: Vec<Vector2<f64>> = states
        .iter()
        .map(|g| Vector2::new(g.x[2], g.x[3]))
        .collect();
    let acc: Vec<Vector2<f64>> = (0..n)
        .map(|i| {
            let a = i.saturating_sub(half);
            let b = (i + half).min(n - 1);
            if b == a {
                Vector2::zeros()
            } else {
                (vel[b] - vel[a]) / (t[b] - t[a])
            }
        })
        .collect();
    let pos: Vec<Vector2<f64>> = states
        .iter()
        .map(|g| Vector2::new(g.x[0], g.x[1]))
        .collect();
    // Box axes that say something: whole, clearly longer than wide.
    let axes: Vec<Option<f64>> = all
        .iter()
        .map(|f| {
            by_frame
                .get(f)
                .filter(|o| o.whole && o.length_m > 1.5 * o.width_m)
                .and_then(|o| o.axis_rad)
        })
        .collect();
    let heading = headings(&pos, &vel, &axes, fps, cfg.heading_min_mps, flow);

    let class = vote_class(&seen);
    let track = Track {
        track_id: id,
        class,
        length_m,
        width_m,
        first_frame: first,
        last_frame: last,
        maneuver: None,
        entry_section: None,
        exit_section: None,
    };
    let points = (0..n)
        .map(|i| TrackPoint {
            track_id: id,
            frame: all[i],
            x_m: states[i].x[0],
            y_m: states[i].x[1],
            vx_mps: vel[i].x,
            vy_mps: vel[i].y,
            ax_mps2: acc[i].x,
            ay_mps2: acc[i].y,
            heading_rad: heading[i],
            road: None,
            interpolated: z[i].is_none(),
        })
        .collect();
    Some((track, points))
}

/// The smoothed states of a track's frames (times `t`, s; measurements `z`), its
/// stretches between gaps longer than `max_gap_s` smoothed each on its own, the frames
/// of those gaps on the line from the end of one stretch to the start of the next at
/// the constant velocity that joins them.
fn smooth_stretches(
    model: &CvModel,
    t: &[f64],
    z: &[Option<(Vector2<f64>, f64)>],
    max_gap_s: f64,
) -> Vec<Gaussian> {
    let n = t.len();
    // (first, last) measured frame of each stretch.
    let mut stretches: Vec<(usize, usize)> = Vec::new();
    for i in (0..n).filter(|&i| z[i].is_some()) {
        match stretches.last_mut() {
            Some(s) if t[i] - t[s.1] <= max_gap_s => s.1 = i,
            _ => stretches.push((i, i)),
        }
    }
    if stretches.len() <= 1 {
        return model.filter_smooth_sd(t, z, 15.0);
    }
    let last = stretches.len() - 1;
    let mut out: Vec<Option<Gaussian>> = vec![None; n];
    for (k, &(a, b)) in stretches.iter().enumerate() {
        // The frames before the first sighting and after the last go with their stretch.
        let (a, b) = (
            if k == 0 { 0 } else { a },
            if k == last { n - 1 } else { b },
        );
        for (i, g) in model
            .filter_smooth_sd(&t[a..=b], &z[a..=b], 15.0)
            .into_iter()
            .enumerate()
        {
            out[a + i] = Some(g);
        }
    }
    for w in stretches.windows(2) {
        let (end, start) = (w[0].1, w[1].0);
        let (ga, gb) = (out[end].expect("smoothed"), out[start].expect("smoothed"));
        let dt = t[start] - t[end];
        let v = (gb.x.fixed_rows::<2>(0) - ga.x.fixed_rows::<2>(0)) / dt;
        for i in end + 1..start {
            let p = ga.x.fixed_rows::<2>(0) + v * (t[i] - t[end]);
            out[i] = Some(Gaussian {
                x: nalgebra::Vector4::new(p.x, p.y, v.x, v.y),
                p: ga.p,
            });
        }
    }
    out.into_iter().map(|g| g.expect("every frame")).collect()
}

/// Where the traffic goes: the mean direction of travel of moving vehicles on a grid of
/// the world frame. A vehicle that stands the whole time its track is known tells its
/// axis but not which end is the front; the vehicles that drove over the same spot do.
#[derive(Debug, Clone, Default)]
pub struct FlowField {
    cell_m: f64,
    cells: HashMap<(i64, i64), (Vector2<f64>, u32)>,
}

impl FlowField {
    pub fn new(cell_m: f64) -> Self {
        FlowField {
            cell_m,
            cells: HashMap::new(),
        }
    }

    fn cell(&self, x: f64, y: f64) -> (i64, i64) {
        (
            (x / self.cell_m).floor() as i64,
            (y / self.cell_m).floor() as i64,
        )
    }

    /// Adds a vehicle at (x, y) m driving towards `heading_rad`.
    pub fn add(&mut self, x: f64, y: f64, heading_rad: f64) {
        let c = self.cell(x, y);
        let e = self.cells.entry(c).or_insert((Vector2::zeros(), 0));
        e.0 += Vector2::new(heading_rad.cos(), heading_rad.sin());
        e.1 += 1;
    }

    /// Which way along `axis` (rad, modulo π) the lane through (x, y) drives: the traffic
    /// in the cells up to 20 m ahead and behind on that line, counting only what drives
    /// along it (not the crossing traffic, nor the opposite lane beside it). `None` when
    /// too few vehicles drove there.
    pub fn along(&self, x: f64, y: f64, axis: f64) -> Option<f64> {
        self.along_within(x, y, axis, 20.0)
    }

    /// [`Self::along`] over the cells up to `reach_m` ahead and behind.
    pub fn along_within(&self, x: f64, y: f64, axis: f64, reach_m: f64) -> Option<f64> {
        let u = Vector2::new(axis.cos(), axis.sin());
        let (mut sum, mut n) = (0.0, 0u32);
        let steps = (reach_m / self.cell_m).round() as i64;
        let mut seen = std::collections::HashSet::new();
        for k in -steps..=steps {
            let p = Vector2::new(x, y) + u * (k as f64 * self.cell_m);
            let c = self.cell(p.x, p.y);
            if !seen.insert(c) {
                continue;
            }
            if let Some((v, m)) = self.cells.get(&c) {
                let along = v.dot(&u);
                if along.abs() > 0.9 * v.norm() {
                    sum += along;
                    n += m;
                }
            }
        }
        (n >= 5 && sum.abs() >= 0.5 * n as f64).then(|| {
            if sum >= 0.0 {
                axis
            } else {
                wrap_angle(axis + PI)
            }
        })
    }
}

/// The angle of `a` or `a + π` nearer to `reference`.
fn orient_towards(axis: f64, reference: f64) -> f64 {
    if wrap_angle(axis - reference).abs() <= FRAC_PI_2 {
        wrap_angle(axis)
    } else {
        wrap_angle(axis + PI)
    }
}

/// The mean of axes (angles modulo π), `None` when there are none.
fn mean_axis(axes: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut c, mut s, mut n) = (0.0, 0.0, 0);
    for a in axes {
        c += (2.0 * a).cos();
        s += (2.0 * a).sin();
        n += 1;
    }
    (n > 0).then(|| 0.5 * s.atan2(c))
}

/// Heading per frame. Where the track really goes somewhere it is the direction of
/// travel: the smoothed velocity, where the smoothed centre moved at least `min_mps` on
/// average over the second around the frame and the two agree (detections that flicker
/// between a whole and a partial box make a standing vehicle's velocity wander, never its
/// displacement over a second). Through a stretch without one (standing, creeping) it is
/// the mean axis of the boxes seen there, pointed the way the track drove before (after,
/// at the start) or, for a track that never drives, the way it crept overall or else
/// the way the traffic in its lane drives (`flow`); without boxes, the heading held from
/// before (after).
fn headings(
    pos: &[Vector2<f64>],
    vel: &[Vector2<f64>],
    axes: &[Option<f64>],
    fps: f64,
    min_mps: f64,
    flow: Option<&FlowField>,
) -> Vec<f64> {
    let n = pos.len();
    let half = ((0.5 * fps).round() as usize).max(1);
    let dir: Vec<Option<f64>> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half).min(n - 1));
            if b == a {
                return None;
            }
            let disp = pos[b] - pos[a];
            let mean_speed = disp.norm() * fps / (b - a) as f64;
            if mean_speed < min_mps {
                return None;
            }
            let v = vel[i];
            let agree = v.norm() >= min_mps && v.dot(&disp) > 0.7 * v.norm() * disp.norm();
            let d = if agree { v } else { disp };
            Some(d.y.atan2(d.x))
        })
        .collect();
    let mut out = vec![0.0; n];
    let mut i = 0;
    while i < n {
        if let Some(h) = dir[i] {
            out[i] = h;
            i += 1;
            continue;
        }
        let j = (i..n).find(|&j| dir[j].is_some()).unwrap_or(n);
        let mid = pos[(i + j) / 2];
        let axis = mean_axis(axes[i..j].iter().flatten().copied());
        // The lane's direction, where the traffic there tells it.
        let lane = axis.and_then(|a| flow.and_then(|f| f.along(mid.x, mid.y, a)));
        // Where the track stands from its start, the way it drives off tells its heading
        // only when it drives on for a while: a box cut from a queue that pulls away
        // jumps back and forth.
        let drives_off = j < n && {
            let k = (j + (2.0 * fps).round() as usize).min(n - 1);
            (pos[k] - pos[j]).norm() >= 3.0
        };
        // A vehicle standing with nothing else to tell its heading waits in a queue,
        // facing the junction (the world origin).
        let to_centre = (-mid.y).atan2(-mid.x);
        // A track that drove against the lane's traffic before it stopped was a box
        // jumping about (a queue's merged and cut boxes), not a vehicle that will reverse.
        // It drove against the traffic where it drove, too, for most of the way: a
        // vehicle turning in the junction box may stop on a line that more of the
        // oncoming traffic drives, after its own lane led it there.
        let against = |h: f64| lane.is_some_and(|l| wrap_angle(h - l).abs() > FRAC_PI_2);
        let drove_against = |end: usize| {
            let Some(f) = flow else { return false };
            let (mut with, mut opposite) = (0, 0);
            for at in (0..=end).rev().step_by(half) {
                let Some(h) = dir[at] else { continue };
                match f.along_within(pos[at].x, pos[at].y, h, 3.0) {
                    Some(l) if wrap_angle(l - h).abs() > FRAC_PI_2 => opposite += 1,
                    Some(_) => with += 1,
                    None => {}
                }
            }
            opposite > with
        };
        let held = if i > 0 && against(out[i - 1]) && drove_against(i - 1) {
            lane
        } else if i > 0 {
            Some(out[i - 1])
        } else if drives_off {
            dir[j]
        } else {
            lane.or(Some(to_centre))
        };
        let h = match (axis, held) {
            (Some(a), Some(r)) => orient_towards(a, r),
            (Some(a), None) => a,
            (None, Some(r)) => r,
            (None, None) => {
                let s = pos[n - 1] - pos[0];
                s.y.atan2(s.x)
            }
        };
        out[i..j].fill(h);
        i = j;
    }
    out
}

/// Length and width, m: medians over the whole boxes (all boxes when none is whole).
fn robust_size(seen: &[&TrackObservation]) -> (f64, f64) {
    let whole: Vec<&&TrackObservation> = seen.iter().filter(|o| o.whole).collect();
    let pick: Vec<&TrackObservation> = if whole.is_empty() {
        seen.to_vec()
    } else {
        whole.into_iter().copied().collect()
    };
    let mut l: Vec<f64> = pick.iter().map(|o| o.length_m).collect();
    let mut w: Vec<f64> = pick.iter().map(|o| o.width_m).collect();
    (median(&mut l).unwrap_or(4.5), median(&mut w).unwrap_or(1.8))
}

/// The class the track's detections gave most weight (summed score).
fn vote_class(seen: &[&TrackObservation]) -> VehicleClass {
    let mut votes: BTreeMap<VehicleClass, f64> = BTreeMap::new();
    for o in seen {
        *votes.entry(o.class).or_default() += o.score as f64;
    }
    votes
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(c, _)| c)
        .unwrap_or(VehicleClass::Car)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::rng::SimRng;

    /// A car seen at (x, y) m, its axis along x.
    pub(in crate::tracking) fn ob(x: f64, y: f64, length_m: f64) -> TrackObservation {
        TrackObservation {
            x_m: x,
            y_m: y,
            length_m,
            width_m: 1.8,
            class: VehicleClass::Car,
            score: 0.9,
            whole: true,
            axis_rad: Some(0.0),
        }
    }

    #[test]
    fn a_vehicle_unseen_for_a_minute_stays_between_where_it_was_lost_and_found() {
        let fps = 30.0;
        let mut rng = SimRng::new(8);
        // Creeps at 2 m/s for 3 s, then unseen for 50 s (it stood in the background),
        // seen again 2 m on, standing.
        let frames: Vec<(u32, Option<TrackObservation>)> = (0..1650u32)
            .map(|f| {
                let y = 2.0 * (f.min(90) as f64) / fps;
                let o = match f {
                    0..90 => Some(ob(rng.gauss(0.0, 0.2), y + rng.gauss(0.0, 0.2), 4.5)),
                    1590.. => Some(ob(rng.gauss(0.0, 0.2), 8.0 + rng.gauss(0.0, 0.2), 4.5)),
                    _ => None,
                };
                (f, o)
            })
            .collect();
        let (_, pts) = smooth_track(TrackId(4), &frames, fps, &SmoothConfig::default(), None)
            .expect("a track");
        for p in &pts[90..1590] {
            assert!(p.interpolated);
            assert!(p.x_m.abs() < 0.5 && p.y_m > 5.0 && p.y_m < 8.5, "{p:?}");
        }
    }

    #[test]
    fn a_drive_with_a_gap_is_smooth_filled_and_flagged() {
        let fps = 30.0;
        let mut rng = SimRng::new(5);
        // 10 m/s along +y; no detection in frames 40..55.
        let frames: Vec<(u32, Option<TrackObservation>)> = (0..120u32)
            .map(|f| {
                let y = 10.0 * f as f64 / fps;
                let o = (!(40..55).contains(&f))
                    .then(|| ob(rng.gauss(0.0, 0.2), y + rng.gauss(0.0, 0.2), 4.5));
                (f, o)
            })
            .collect();
        let (track, pts) = smooth_track(TrackId(3), &frames, fps, &SmoothConfig::default(), None)
            .expect("a track");
        assert_eq!(pts.len(), 120);
        assert_eq!(track.first_frame, 0);
        assert_eq!(track.last_frame, 119);
        assert!(pts[45].interpolated && !pts[30].interpolated);
        let err: f64 = pts[15..105]
            .iter()
            .map(|p| p.x_m.powi(2) + (p.y_m - 10.0 * p.frame as f64 / fps).powi(2))
            .sum::<f64>()
            / 90.0;
        assert!(err.sqrt() < 0.12, "rmse {}", err.sqrt());
        for p in &pts[15..105] {
            assert!((p.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 0.05);
            assert!(p.ax_mps2.abs() < 1.0 && p.ay_mps2.abs() < 1.0, "{p:?}");
        }
    }

    #[test]
    fn heading_is_held_through_a_stop_and_size_ignores_partial_boxes() {
        let fps = 10.0;
        // East at 5 m/s for 2 s, standing 5 s, east again.
        let mut x = 0.0;
        let frames: Vec<(u32, Option<TrackObservation>)> = (0..100u32)
            .map(|f| {
                let t = f as f64 / fps;
                let v = if !(2.0..7.0).contains(&t) { 5.0 } else { 0.0 };
                x += v / fps;
                let mut o = ob(x, 0.0, if f % 5 == 0 { 2.0 } else { 4.4 });
                o.whole = f % 5 != 0;
                (f, Some(o))
            })
            .collect();
        let (track, pts) =
            smooth_track(TrackId(1), &frames, fps, &SmoothConfig::default(), None).unwrap();
        assert!((track.length_m - 4.4).abs() < 1e-9);
        for p in &pts {
            assert!(p.heading_rad.abs() < 0.1, "{p:?}");
        }
    }

    /// A vehicle standing from the start, its axis along x, that ends with `tail` (a
    /// drive at 3 m/s: +1 east, -1 west) of `tail_frames` frames.
    fn stands_then(x0: f64, tail: f64, tail_frames: u32) -> Vec<(u32, Option<TrackObservation>)> {
        let mut x = x0;
        (0..300 + tail_frames)
            .map(|f| {
                if f >= 300 {
                    x += tail * 3.0 / 10.0;
                }
                (f, Some(ob(x, 0.0, 4.5)))
            })
            .collect()
    }

    #[test]
    fn a_vehicle_standing_from_the_start_faces_the_way_it_drives_off_or_else_the_centre() {
        let fps = 10.0;
        let cfg = SmoothConfig::default();
        let heading_at_start = |frames: &[(u32, Option<TrackObservation>)]| {
            smooth_track(TrackId(1), frames, fps, &cfg, None).unwrap().1[0].heading_rad
        };
        // 30 m east of the centre: it drives off west for 5 s, then east for 5 s.
        assert!((heading_at_start(&stands_then(30.0, -1.0, 50)).abs() - PI).abs() < 0.1);
        assert!(heading_at_start(&stands_then(30.0, 1.0, 50)).abs() < 0.1);
        // It never drives, or only lurches for half a second (a box cut from the queue
        // pulling away): it waits facing the junction, wherever it stands.
        assert!((heading_at_start(&stands_then(30.0, 1.0, 0)).abs() - PI).abs() < 0.1);
        assert!((heading_at_start(&stands_then(30.0, 1.0, 5)).abs() - PI).abs() < 0.1);
        assert!(heading_at_start(&stands_then(-30.0, -1.0, 5)).abs() < 0.1);
    }

    #[test]
    fn a_stop_after_a_lurch_against_the_lane_faces_the_lane() {
        let fps = 10.0;
        let cfg = SmoothConfig::default();
        // 1 s east at 2 m/s (a box jumping in a queue), 3 s standing, 3 s west.
        let mut frames = Vec::new();
        let mut x = 20.0;
        for f in 0..70u32 {
            if f < 10 {
                x += 0.2;
            } else if f >= 40 {
                x -= 0.2;
            }
            frames.push((f, Some(ob(x, 0.0, 4.5))));
        }
        let mut west = FlowField::new(1.0);
        for k in 0..60 {
            west.add(k as f64, 0.0, PI);
        }
        let heading_at = |flow: Option<&FlowField>, f: usize| {
            smooth_track(TrackId(1), &frames, fps, &cfg, flow)
                .unwrap()
                .1[f]
                .heading_rad
        };
        assert!((heading_at(Some(&west), 25).abs() - PI).abs() < 0.1);
        // With no lane known, the heading before the stop holds.
        assert!(heading_at(None, 25).abs() < 0.1);
    }

    #[test]
    fn a_vehicle_that_drove_with_its_lane_keeps_its_heading_where_oncoming_traffic_drives() {
        let fps = 10.0;
        let cfg = SmoothConfig::default();
        // 7 s east at 4 m/s down its lane, then 3 s standing in the junction box.
        let mut frames = Vec::new();
        for f in 0..100u32 {
            let x = -26.0 + 0.4 * f.min(70) as f64;
            frames.push((f, Some(ob(x, 0.0, 4.5))));
        }
        // Its lane drives east up to the box; more traffic drives west through the box.
        let mut flow = FlowField::new(1.0);
        for k in -40..40 {
            for _ in 0..if k < 0 { 1 } else { 3 } {
                flow.add(k as f64 + 0.5, 0.5, if k < 0 { 0.0 } else { PI });
            }
        }
        let track = smooth_track(TrackId(1), &frames, fps, &cfg, Some(&flow)).unwrap();
        assert!(
            track.1[90].heading_rad.abs() < 0.1,
            "{}",
            track.1[90].heading_rad
        );
    }

    /// `n` frames of a vehicle driving east at `mps`, seen every frame: `box_at(frame,
    /// x)` with x its true position plus 0.1 m of noise (seeded).
    fn noisy_drive(
        n: u32,
        mps: f64,
        fps: f64,
        seed: u64,
        box_at: impl Fn(u32, f64) -> TrackObservation,
    ) -> Vec<(u32, Option<TrackObservation>)> {
        let mut rng = SimRng::new(seed);
        (0..n)
            .map(|f| {
                let x = mps * f as f64 / fps + rng.gauss(0.0, 0.1);
                (f, Some(box_at(f, x)))
            })
            .collect()
    }

    #[test]
    fn boxes_completed_at_the_border_count_by_their_misfit() {
        let fps = 30.0;
        // A 6 m van drives east at 8 m/s out of the frame: in its last 40 frames the
        // border cuts it, and the boxes completed to a car's 4.6 m sit 0.7 m behind.
        let frames = noisy_drive(120, 8.0, fps, 9, |f, x| {
            if f >= 80 {
                TrackObservation {
                    whole: false,
                    ..ob(x - 0.7, 0.0, 4.6)
                }
            } else {
                ob(x, 0.0, 6.0)
            }
        });
        let (_, pts) =
            smooth_track(TrackId(1), &frames, fps, &SmoothConfig::default(), None).unwrap();
        let tail: Vec<f64> = pts[80..]
            .iter()
            .map(|p| p.x_m - 8.0 * p.frame as f64 / fps)
            .collect();
        let mean = tail.iter().sum::<f64>() / tail.len() as f64;
        assert!(
            mean > -0.35,
            "the cut boxes pull the track back by {mean} m"
        );
    }

    #[test]
    fn boxes_of_a_part_of_the_vehicle_barely_pull_the_track() {
        let fps = 30.0;
        // 10 m/s east; every third box shows only the front half of the car (its centre
        // 1.1 m ahead), every seventh one the car merged with the one ahead.
        let frames = noisy_drive(150, 10.0, fps, 8, |f, x| match (f % 3, f % 7) {
            (0, _) => ob(x + 1.1, 0.0, 2.3),
            (_, 0) => ob(x + 3.0, 0.0, 10.6),
            _ => ob(x, 0.0, 4.5),
        });
        let rmse = |cfg: &SmoothConfig| {
            let (_, pts) = smooth_track(TrackId(1), &frames, fps, cfg, None).unwrap();
            let e: f64 = pts
                .iter()
                .map(|p| (p.x_m - 10.0 * p.frame as f64 / fps).powi(2))
                .sum::<f64>()
                / pts.len() as f64;
            e.sqrt()
        };
        let weighted = rmse(&SmoothConfig::default());
        let plain = rmse(&SmoothConfig {
            misfit_sd_per_m: 0.0,
            ..SmoothConfig::default()
        });
        assert!(weighted < 0.1 && plain > 0.5, "{weighted} vs {plain}");
    }
}
