//! Detections of a whole video (reference-frame pixels) to smoothed tracks (world metres):
//! the online tracker frame by frame, then the offline smoother over each finished track.

use super::smooth::{FlowField, SmoothConfig, TrackObservation, smooth_track};
use super::tracker::{FinishedTrack, Observation, Tracker, TrackerConfig};
use crate::dataset::{Track, TrackPoint};
use crate::detection::{Detection, MAX_VEHICLE_WIDTH_M};
use crate::geometry::{Vec2, WorldFromRef};
use crate::stats::upper_median;
use crate::types::TrackId;

/// A run of a track: (frame, the observation it took there; `None` where it coasted).
type Piece = Vec<(u32, Option<TrackObservation>)>;

/// Tuning of tracking and smoothing.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingConfig {
    pub tracker: TrackerConfig,
    pub smoother: SmoothConfig,
    /// A gap of a standing track is impossible (the vehicle must have left) when another
    /// track's detection came this close to where it stood, m.
    pub gap_clearance_m: f64,
    /// Tracks with fewer detections than this are dropped.
    pub min_observations: usize,
    /// Tracks that never travel `min_travel_m` and were detected in fewer than this
    /// share of the frames they span are dropped.
    pub min_seen_share: f64,
    pub min_travel_m: f64,
    /// A gap shorter than this is never a vehicle leaving and another taking its place, s.
    pub min_replaced_gap_s: f64,
    /// A gap is impossible when the sighting after it lies more than this far behind the
    /// one before, against the direction the vehicle was moving, m (vehicles do not back
    /// up through an intersection; the track took the next vehicle of a queue).
    pub max_backward_m: f64,
    /// A track within this distance of one seen more often, on `duplicate_share` of its
    /// frames or more, is that vehicle again and is dropped, m.
    pub duplicate_m: f64,
    pub duplicate_share: f64,
    /// A piece takes over from another that it ran beside within this much across the
    /// vehicle (and along it within `duplicate_m`, or half the sum of the two lengths
    /// and 0.5 m), m.
    pub takeover_across_m: f64,
    /// Tracks that learn which way each lane drives travel at least this far, m.
    pub flow_min_travel_m: f64,
    /// A piece that starts at most this long after another ends, where that one would
    /// have got to, continues it, s.
    pub link_max_gap_s: f64,
    /// How far from there it may start, m (plus half how far the boxes at either end
    /// are from their vehicle's length)...
    pub link_m: f64,
    /// ...and how much faster or slower, m/s, plus this per second of the gap, m/s².
    pub link_dv_mps: f64,
    pub link_accel_mps2: f64,
}

impl Default for TrackingConfig {
    fn default() -> Self {
        TrackingConfig {
            tracker: TrackerConfig::default(),
            smoother: SmoothConfig::default(),
            gap_clearance_m: 2.0,
            min_observations: 10,
            min_seen_share: 0.4,
            min_travel_m: 5.0,
            min_replaced_gap_s: 1.0,
            max_backward_m: 4.0,
            duplicate_m: 2.5,
            duplicate_share: 0.6,
            takeover_across_m: 1.5,
            flow_min_travel_m: 20.0,
            link_max_gap_s: 1.0,
            link_m: 1.0,
            link_dv_mps: 1.5,
            link_accel_mps2: 4.0,
        }
    }
}

/// The tracks of a video, by id, and their points, by (track, frame).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tracked {
    pub tracks: Vec<Track>,
    pub points: Vec<TrackPoint>,
    /// Per point, the measured centre it was smoothed from (world m); `None` where the
    /// point is interpolated.
    pub raw: Vec<Option<[f64; 2]>>,
}

/// A detection in the world frame.
pub fn world_observation(world: &WorldFromRef, d: &Detection) -> TrackObservation {
    let c = world.world_from_ref(Vec2::new(d.x_ref_px, d.y_ref_px));
    TrackObservation {
        x_m: c.x,
        y_m: c.y,
        length_m: d.length_px * world.m_per_px,
        width_m: d.width_px * world.m_per_px,
        class: d.class,
        score: d.score,
        whole: !d.truncated && !d.axis_aligned,
        // The reference image's y points down, the world's up.
        axis_rad: (!d.axis_aligned).then_some(-d.axis_ref_rad),
    }
}

/// Tracks `detections` (any order) over frames `0..n_frames` at `fps`.
pub fn track_detections(
    detections: &[Detection],
    world: &WorldFromRef,
    fps: f64,
    n_frames: u32,
    cfg: &TrackingConfig,
) -> Tracked {
    let mut per_frame: Vec<Vec<TrackObservation>> = vec![Vec::new(); n_frames as usize];
    for d in detections {
        if let Some(v) = per_frame.get_mut(d.frame as usize) {
            v.push(world_observation(world, d));
        }
    }
    let mut tracker = Tracker::new(cfg.tracker.clone());
    for (f, obs) in per_frame.iter().enumerate() {
        let o: Vec<Observation> = obs
            .iter()
            .map(|o| Observation {
                x_m: o.x_m,
                y_m: o.y_m,
                score: o.score,
                length_m: o.whole.then_some(o.length_m),
            })
            .collect();
        tracker.step(f as u32, f as f64 / fps, &o);
    }
    let pieces: Vec<Piece> = take_over(
        link_fragments(
            split_impossible_gaps(&tracker.finish_all(), &per_frame, fps, cfg),
            fps,
            cfg,
        ),
        fps,
        cfg,
    )
    .into_iter()
    .filter(|p| {
        let seen: Vec<&TrackObservation> = p.iter().filter_map(|(_, o)| o.as_ref()).collect();
        let span = (p[p.len() - 1].0 - p[0].0 + 1) as f64;
        // What stands, mostly unseen, is no vehicle (a ghost, a fragment of a
        // queue); a vehicle seen arriving and leaving has travelled.
        let travelled = seen
            .iter()
            .any(|o| (o.x_m - seen[0].x_m).hypot(o.y_m - seen[0].y_m) >= cfg.min_travel_m);
        seen.len() >= cfg.min_observations
            && (travelled || seen.len() as f64 >= cfg.min_seen_share * span)
    })
    .collect();
    // Smoothed once to learn where the traffic drives, then again with that known (the
    // heading of vehicles that only stand).
    let mut flow = FlowField::new(1.0);
    for (n, frames) in pieces.iter().enumerate() {
        if let Some((_, points)) = smooth_track(TrackId(n as i64), frames, fps, &cfg.smoother, None)
        {
            // Only vehicles that drove a good way teach it (not a box cut from a queue
            // that pulls away, whose centre jumps back and forth).
            let (a, b) = (&points[0], &points[points.len() - 1]);
            if (b.x_m - a.x_m).hypot(b.y_m - a.y_m) < cfg.flow_min_travel_m {
                continue;
            }
            for p in points
                .iter()
                .filter(|p| !p.interpolated && p.vx_mps.hypot(p.vy_mps) >= 3.0)
            {
                flow.add(p.x_m, p.y_m, p.heading_rad);
            }
        }
    }
    let mut smoothed: Vec<SmoothedTrack> = Vec::new();
    for (n, frames) in pieces.into_iter().enumerate() {
        if let Some((track, points)) =
            smooth_track(TrackId(n as i64), &frames, fps, &cfg.smoother, Some(&flow))
        {
            let measured: std::collections::HashMap<u32, [f64; 2]> = frames
                .iter()
                .filter_map(|(f, o)| o.map(|o| (*f, [o.x_m, o.y_m])))
                .collect();
            let raw = points
                .iter()
                .map(|p| measured.get(&p.frame).copied())
                .collect();
            smoothed.push(SmoothedTrack { track, points, raw });
        }
    }
    let mut out = Tracked::default();
    for (n, mut t) in drop_duplicates(smoothed, cfg).into_iter().enumerate() {
        // Ids are renumbered from 1 in the order the tracks were born.
        let id = TrackId(n as i64 + 1);
        t.track.track_id = id;
        for p in &mut t.points {
            p.track_id = id;
        }
        out.tracks.push(t.track);
        out.points.extend(t.points);
        out.raw.extend(t.raw);
    }
    out
}

/// A smoothed track with its points and, per point, the measured centre (world m).
struct SmoothedTrack {
    track: Track,
    points: Vec<TrackPoint>,
    raw: Vec<Option<[f64; 2]>>,
}

impl SmoothedTrack {
    fn seen(&self) -> usize {
        self.raw.iter().filter(|r| r.is_some()).count()
    }
    /// Its point in `frame`, if it spans that frame.
    fn at(&self, frame: u32) -> Option<&TrackPoint> {
        let first = self.points.first()?.frame;
        let p = self.points.get(frame.checked_sub(first)? as usize)?;
        (p.frame == frame).then_some(p)
    }
}

/// The tracks without those that follow another one: a track within `duplicate_m` of a
/// track seen more often on `duplicate_share` of its frames or more is the same vehicle
/// seen twice (a part of it boxed on its own, a box cut from a merged one); two vehicles
/// cannot drive that close for that long. The order of the tracks is kept.
fn drop_duplicates(tracks: Vec<SmoothedTrack>, cfg: &TrackingConfig) -> Vec<SmoothedTrack> {
    let seen: Vec<usize> = tracks.iter().map(SmoothedTrack::seen).collect();
    // The most seen first: each track is checked against those kept before it.
    let mut order: Vec<usize> = (0..tracks.len()).collect();
    order.sort_by_key(|&k| (std::cmp::Reverse(seen[k]), k));
    let r2 = cfg.duplicate_m.powi(2);
    let mut kept: Vec<usize> = Vec::new();
    for &g in &order {
        let pts = &tracks[g].points;
        let follows = kept.iter().any(|&t| {
            let close = pts
                .iter()
                .filter(|p| {
                    tracks[t]
                        .at(p.frame)
                        .is_some_and(|q| (p.x_m - q.x_m).powi(2) + (p.y_m - q.y_m).powi(2) <= r2)
                })
                .count();
            close as f64 >= cfg.duplicate_share * pts.len() as f64
        });
        if !follows {
            kept.push(g);
        }
    }
    kept.sort_unstable();
    let mut keep = vec![false; tracks.len()];
    for k in kept {
        keep[k] = true;
    }
    tracks
        .into_iter()
        .zip(keep)
        .filter_map(|(t, k)| k.then_some(t))
        .collect()
}

/// The finished tracks as runs of (frame, observation), each cut where it went through a
/// gap that cannot have happened: one after which the vehicle would have backed up
/// (`went_backward`), or a track unseen between two sightings near one place
/// (a vehicle standing, which the detector lost) while another track's detection came
/// within `gap_clearance_m` of that place — two vehicles cannot stand on one spot, so
/// the first had left and the sighting after the gap is another vehicle (the next one in
/// the queue, say).
fn split_impossible_gaps(
    finished: &[FinishedTrack],
    per_frame: &[Vec<TrackObservation>],
    fps: f64,
    cfg: &TrackingConfig,
) -> Vec<(usize, Piece)> {
    // Which track took each observation.
    let mut owner: Vec<Vec<Option<usize>>> =
        per_frame.iter().map(|v| vec![None; v.len()]).collect();
    for (k, ft) in finished.iter().enumerate() {
        for &(f, i) in &ft.frames {
            if let Some(i) = i {
                owner[f as usize][i] = Some(k);
            }
        }
    }
    let r2 = cfg.gap_clearance_m.powi(2);
    let mut out = Vec::new();
    for (k, ft) in finished.iter().enumerate() {
        let frames: Piece = ft
            .frames
            .iter()
            .map(|&(f, i)| (f, i.map(|i| per_frame[f as usize][i])))
            .collect();
        let mut piece: Piece = Vec::new();
        let mut last_seen: Option<TrackObservation> = None;
        let mut i = 0;
        while i < frames.len() {
            let (f, o) = frames[i];
            if o.is_some() {
                piece.push((f, o));
                last_seen = o;
                i += 1;
                continue;
            }
            // A gap: frames[i..j] unseen, frames[j] the next sighting.
            let j = (i..frames.len())
                .find(|&j| frames[j].1.is_some())
                .unwrap_or(frames.len());
            let (Some(before), Some((_, Some(after)))) = (last_seen, frames.get(j).copied()) else {
                piece.extend_from_slice(&frames[i..j]);
                i = j;
                continue;
            };
            let near = |o: &TrackObservation, p: &TrackObservation| {
                (o.x_m - p.x_m).powi(2) + (o.y_m - p.y_m).powi(2) <= r2
            };
            let standing = near(&before, &after);
            // Leaving and being replaced takes seconds; a short gap is the detector's.
            let long = (j - i) as f64 >= cfg.min_replaced_gap_s * fps;
            let taken_by_another = standing
                && long
                && frames[i..j].iter().any(|&(g, _)| {
                    per_frame[g as usize].iter().enumerate().any(|(m, o)| {
                        owner[g as usize][m].is_some_and(|w| w != k) && near(o, &before)
                    })
                });
            // The motion after the gap: its first 3 s, read backwards.
            let f_after = frames[j].0;
            let ahead_end = frames[j..]
                .iter()
                .position(|&(f, _)| (f - f_after) as f64 > 3.0 * fps)
                .map_or(frames.len(), |k| j + k);
            let backward = went_backward(&piece, &before, &after, fps, cfg)
                || went_backward(&reversed(&frames[j..ahead_end]), &after, &before, fps, cfg);
            if taken_by_another || backward {
                out.push((k, std::mem::take(&mut piece)));
            } else {
                piece.extend_from_slice(&frames[i..j]);
            }
            i = j;
        }
        out.push((k, piece));
    }
    out.retain(|(_, p)| !p.is_empty());
    out
}

/// A box this many times wider than a piece's typical box is the vehicle merged with one
/// beside it.
const MERGED_WIDTH_RATIO: f64 = 1.4;

/// A piece's state at one of its ends, from the sightings within a second of it.
struct PieceEnd {
    frame: u32,
    /// Centre at `frame` and velocity, from a least-squares line through the sightings.
    pos: Vec2,
    vel: Vec2,
    /// How far the boxes there are from the piece's typical length, m (their centres
    /// may be off by half that).
    misfit_m: f64,
    /// The same line through the centres that the boxes longer than the typical length
    /// would have if the vehicle filled their front, and their back (see `Aligned`).
    aligned: [(Vec2, Vec2); 2],
}

/// Which end of a box longer than its vehicle the vehicle fills: a box merged with the
/// ghost the vehicle left behind, or with a vehicle queued behind it, holds it at its
/// front, and its centre lags by half the excess length and moves slower than the
/// vehicle; merged with one ahead, at its back.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Aligned {
    Front,
    Back,
}

impl PieceEnd {
    /// The centre and velocity of the vehicle with the boxes taken as they are (`None`),
    /// or as aligned to one end.
    fn state(&self, aligned: Option<Aligned>) -> (Vec2, Vec2) {
        match aligned {
            None => (self.pos, self.vel),
            Some(Aligned::Front) => self.aligned[0],
            Some(Aligned::Back) => self.aligned[1],
        }
    }

    /// The allowance for where the centre is, m: half the misfit for the boxes as they
    /// are, none for the aligned ones.
    fn slack(&self, aligned: Option<Aligned>) -> f64 {
        if aligned.is_none() {
            0.5 * self.misfit_m
        } else {
            0.0
        }
    }
}

/// The state at the end (`last`) or the start of `piece`, `None` with fewer than 5
/// sightings within a second of it. Boxes much wider than the piece's typical box at
/// that end are not the vehicle's (it merged with a neighbour beside it, and the box's
/// centre lies between the two): the end is the last (first) sighting of a box of the
/// typical width, where there is one.
fn piece_end(piece: &[(u32, Option<TrackObservation>)], fps: f64, last: bool) -> Option<PieceEnd> {
    let seen: Vec<(u32, TrackObservation)> = piece
        .iter()
        .filter_map(|&(f, o)| o.map(|o| (f, o)))
        .collect();
    // The median of a size over the whole boxes.
    let typical_of = |size: fn(&TrackObservation) -> f64| {
        upper_median(
            &mut seen
                .iter()
                .filter(|(_, o)| o.whole)
                .map(|(_, o)| size(o))
                .collect::<Vec<f64>>(),
        )
    };
    let typical_width = typical_of(|o| o.width_m);
    let single =
        |o: &TrackObservation| typical_width.is_none_or(|w| o.width_m <= MERGED_WIDTH_RATIO * w);
    let end = if last {
        seen.iter().rev().find(|(_, o)| single(o)).or(seen.last())
    } else {
        seen.iter().find(|(_, o)| single(o)).or(seen.first())
    };
    let &(f_end, _) = end?;
    let near: Vec<&(u32, TrackObservation)> = seen
        .iter()
        .filter(|(f, _)| {
            let this_side = if last { *f <= f_end } else { *f >= f_end };
            this_side && (f.abs_diff(f_end) as f64) < fps
        })
        .collect();
    if near.len() < 5 {
        return None;
    }
    let t = |f: u32| (f as f64 - f_end as f64) / fps;
    let line = |points: &[(f64, Vec2)]| -> (Vec2, Vec2) {
        let n = points.len() as f64;
        let tm = points.iter().map(|(t, _)| t).sum::<f64>() / n;
        let pm = points.iter().fold(Vec2::zeros(), |a, (_, p)| a + p) / n;
        let (mut stt, mut stp) = (0.0, Vec2::zeros());
        for (t, p) in points {
            let dt = t - tm;
            stt += dt * dt;
            stp += (p - pm) * dt;
        }
        let vel = if stt > 0.0 { stp / stt } else { Vec2::zeros() };
        (pm - vel * tm, vel)
    };
    let centres: Vec<(f64, Vec2)> = near
        .iter()
        .map(|(f, o)| (t(*f), Vec2::new(o.x_m, o.y_m)))
        .collect();
    let (pos, vel) = line(&centres);
    let typical = typical_of(|o| o.length_m);
    let misfit_m = match typical {
        Some(typ) => {
            let mut d: Vec<f64> = near
                .iter()
                .filter(|(_, o)| o.whole)
                .map(|(_, o)| (o.length_m - typ).abs())
                .collect();
            d.sort_by(f64::total_cmp);
            d.get(d.len() / 2).copied().unwrap_or(0.0)
        }
        None => 0.0,
    };
    // The boxes' axes point the way the piece moves there.
    let aligned = [1.0, -1.0].map(|sign: f64| {
        let shifted: Vec<(f64, Vec2)> = near
            .iter()
            .map(|(f, o)| {
                let c = Vec2::new(o.x_m, o.y_m);
                let excess = typical.map_or(0.0, |typ| o.length_m - typ);
                let shift = match o.axis_rad {
                    Some(a) if o.whole && excess > 0.0 => {
                        let u = Vec2::new(a.cos(), a.sin());
                        let u = if u.dot(&vel) < 0.0 { -u } else { u };
                        u * (sign * excess / 2.0)
                    }
                    _ => Vec2::zeros(),
                };
                (t(*f), c + shift)
            })
            .collect();
        line(&shifted)
    });
    Some(PieceEnd {
        frame: f_end,
        pos,
        vel,
        misfit_m,
        aligned,
    })
}

/// Pieces joined where one ends and another starts soon after, where the first would
/// have got to with the speeds at both ends (a vehicle the online tracker lost when its
/// box jumped: merged with a neighbour's, then whole again). A piece that ends in merged
/// boxes ends where its last single box was, and the merged ones are dropped when it is
/// joined (likewise at a start). Pieces cut from one track are not joined again, and each
/// end joins at most one start, the nearest first.
fn link_fragments(pieces: Vec<(usize, Piece)>, fps: f64, cfg: &TrackingConfig) -> Vec<Piece> {
    let ends: Vec<Option<PieceEnd>> = pieces
        .iter()
        .map(|(_, p)| piece_end(p, fps, true))
        .collect();
    let starts: Vec<Option<PieceEnd>> = pieces
        .iter()
        .map(|(_, p)| piece_end(p, fps, false))
        .collect();
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (a, ea) in ends.iter().enumerate() {
        let Some(ea) = ea else { continue };
        for (b, sb) in starts.iter().enumerate() {
            let Some(sb) = sb else { continue };
            if pieces[a].0 == pieces[b].0 || sb.frame <= ea.frame {
                continue;
            }
            let dt = (sb.frame - ea.frame) as f64 / fps;
            if dt > cfg.link_max_gap_s {
                continue;
            }
            // The boxes at either end as they are, or as holding the vehicle at one end.
            let ways = [None, Some(Aligned::Front), Some(Aligned::Back)];
            let best = ways
                .iter()
                .flat_map(|&wa| ways.iter().map(move |&wb| (wa, wb)))
                .filter_map(|(wa, wb)| {
                    let ((pa, va), (pb, vb)) = (ea.state(wa), sb.state(wb));
                    let expected = pa + (va + vb) * (dt / 2.0);
                    let miss = (pb - expected).norm();
                    let allowed = cfg.link_m + ea.slack(wa) + sb.slack(wb);
                    let dv = (vb - va).norm();
                    (miss <= allowed && dv <= cfg.link_dv_mps + cfg.link_accel_mps2 * dt)
                        .then_some(miss)
                })
                .min_by(f64::total_cmp);
            if let Some(miss) = best {
                candidates.push((miss, a, b));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut next: Vec<Option<usize>> = vec![None; pieces.len()];
    let mut has_prev = vec![false; pieces.len()];
    for (_, a, b) in candidates {
        if next[a].is_none() && !has_prev[b] {
            next[a] = Some(b);
            has_prev[b] = true;
        }
    }
    let mut pieces: Vec<Option<Piece>> = pieces.into_iter().map(|(_, p)| Some(p)).collect();
    let mut out = Vec::new();
    for head in 0..pieces.len() {
        if has_prev[head] {
            continue;
        }
        let mut chain = pieces[head].take().unwrap_or_default();
        let mut k = head;
        while let Some(b) = next[k] {
            let mut piece = pieces[b].take().unwrap_or_default();
            // Merged boxes beyond the ends that were joined are not this vehicle's.
            if let (Some(ea), Some(sb)) = (&ends[k], &starts[b]) {
                chain.retain(|(f, _)| *f <= ea.frame);
                piece.retain(|(f, _)| *f >= sb.frame);
            }
            if let (Some(&(fa, _)), Some(&(fb, _))) = (chain.last(), piece.first()) {
                chain.extend((fa + 1..fb).map(|f| (f, None)));
            }
            chain.extend(piece);
            k = b;
        }
        out.push(chain);
    }
    out
}

/// Pieces joined where one takes over from another: piece B starts while A runs, keeps
/// beside it on `duplicate_share` of the frames both span (as the smoother places them;
/// 3 frames at least) — within `takeover_across_m` across A's heading, and along it
/// within `duplicate_m` or half the sum of the two lengths and 0.5 m (boxes of two
/// parts of one vehicle touch or overlap; queued vehicles keep gaps of 1.8 m or more) —
/// and runs on
/// after A ends. That is one vehicle the online tracker followed twice for a while
/// (each box going to one or the other, or a part of it and the whole) before it kept
/// only the later track; two vehicles cannot drive that close for that long. The joined
/// piece is A up to B's start, then B. Earliest takeovers first, so chains join up.
fn take_over(mut pieces: Vec<Piece>, fps: f64, cfg: &TrackingConfig) -> Vec<Piece> {
    let span = |p: &Piece| (p[0].0, p[p.len() - 1].0);
    let known_of = |p: &Piece| known_positions(p, fps, &cfg.smoother, MAX_VEHICLE_WIDTH_M);
    let mut known: Vec<Placed> = pieces.iter().map(known_of).collect();
    loop {
        let mut first: Option<(u32, usize, usize)> = None;
        for (a, pa) in pieces.iter().enumerate() {
            if pa.is_empty() {
                continue;
            }
            let (a0, a1) = span(pa);
            for (b, pb) in pieces.iter().enumerate() {
                if pb.is_empty() || a == b {
                    continue;
                }
                let (b0, b1) = span(pb);
                if !(a0 < b0 && b0 <= a1 && a1 < b1) {
                    continue;
                }
                // Boxes of one vehicle differ along it by up to half its length (a part
                // and the whole), barely across it (vehicles in the next lane do).
                let along_max = match (known[a].length_m, known[b].length_m) {
                    (Some(la), Some(lb)) => cfg.duplicate_m.max(0.5 * (la + lb) + 0.5),
                    _ => cfg.duplicate_m,
                };
                let (mut both, mut close) = (0usize, 0usize);
                for f in b0..=a1 {
                    let at = |k: usize, f0: u32| known[k].at.get((f - f0) as usize).copied();
                    let (Some((qa, ha)), Some((qb, _))) = (at(a, a0), at(b, b0)) else {
                        continue;
                    };
                    both += 1;
                    let d = qb - qa;
                    let (along, across) = (
                        d.x * ha.cos() + d.y * ha.sin(),
                        -d.x * ha.sin() + d.y * ha.cos(),
                    );
                    if along.abs() <= along_max && across.abs() <= cfg.takeover_across_m {
                        close += 1;
                    }
                }
                if both >= 3
                    && close as f64 >= cfg.duplicate_share * both as f64
                    && first.is_none_or(|(f, _, _)| b0 < f)
                {
                    first = Some((b0, a, b));
                }
            }
        }
        let Some((b0, a, b)) = first else {
            return pieces.into_iter().filter(|p| !p.is_empty()).collect();
        };
        let tail = std::mem::take(&mut pieces[b]);
        let head = &mut pieces[a];
        head.retain(|(f, _)| *f < b0);
        if let Some(&(last, _)) = head.last() {
            head.extend((last + 1..b0).map(|f| (f, None)));
        }
        head.extend(tail);
        known[a] = known_of(&pieces[a]);
        known[b] = Placed::default();
    }
}

/// Where the smoother puts a piece.
#[derive(Default)]
struct Placed {
    /// Per frame of the piece's span, from its first frame: position and heading.
    at: Vec<(Vec2, f64)>,
    /// The vehicle's length, unless its boxes are wider than any vehicle (it is two
    /// merged, and so is the length).
    length_m: Option<f64>,
}

/// Where the smoother puts piece `p` (nothing for a piece never seen).
fn known_positions(p: &Piece, fps: f64, cfg: &SmoothConfig, max_width_m: f64) -> Placed {
    smooth_track(TrackId(0), p, fps, cfg, None).map_or_else(Placed::default, |(track, points)| {
        Placed {
            at: points
                .iter()
                .map(|q| (Vec2::new(q.x_m, q.y_m), q.heading_rad))
                .collect(),
            length_m: (track.width_m <= max_width_m).then_some(track.length_m),
        }
    })
}

/// `run` backwards in time (frames counted down from its last one), so that the motion
/// after a gap reads as the motion before it of a vehicle driving the other way.
fn reversed(run: &[(u32, Option<TrackObservation>)]) -> Piece {
    let last = run.last().map_or(0, |r| r.0);
    run.iter().rev().map(|&(f, o)| (last - f, o)).collect()
}

/// Whether `after` (the sighting after a gap) lies more than `max_backward_m` behind
/// `before` (the last one of `piece`) against the direction the vehicle was moving: its
/// displacement over the last 3 s before the gap (1 s at least), when that was 1 m or
/// more.
fn went_backward(
    piece: &[(u32, Option<TrackObservation>)],
    before: &TrackObservation,
    after: &TrackObservation,
    fps: f64,
    cfg: &TrackingConfig,
) -> bool {
    let Some(&(last_f, _)) = piece.iter().rev().find(|(_, o)| o.is_some()) else {
        return false;
    };
    // The earliest sighting of the last 3 s, at least 1 s before the gap.
    let earlier = piece
        .iter()
        .filter_map(|&(f, o)| o.map(|o| (f, o)))
        .find(|&(f, _)| (last_f - f) as f64 <= 3.0 * fps);
    let Some((f_e, e)) = earlier else {
        return false;
    };
    if ((last_f - f_e) as f64) < fps {
        return false;
    }
    let dir = Vec2::new(before.x_m - e.x_m, before.y_m - e.y_m);
    let moved = dir.norm();
    if moved < 1.0 {
        return false;
    }
    let jump = Vec2::new(after.x_m - before.x_m, after.y_m - before.y_m);
    jump.dot(&dir) / moved < -cfg.max_backward_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::mot::evaluate;
    use crate::tracking::simulate::{DetectorNoise, detections_from_truth};
    use crate::tracking::smooth::tests::ob;
    use crate::truth::TrackRow;
    use crate::types::VehicleClass;

    const FPS: f64 = 30.0;

    /// A confident box along x, 1.8 m wide, in frame `f` at (x, y) m.
    fn det_at(world: &WorldFromRef, f: u32, x_m: f64, y_m: f64, length_m: f64) -> Detection {
        let p = world.ref_from_world(Vec2::new(x_m, y_m));
        Detection {
            frame: f,
            x_ref_px: p.x,
            y_ref_px: p.y,
            axis_ref_rad: 0.0,
            length_px: length_m / world.m_per_px,
            width_px: 1.8 / world.m_per_px,
            score: 0.9,
            class: VehicleClass::Car,
            truncated: false,
            axis_aligned: false,
        }
    }

    /// A drives east, waits 20 s before the stop line and drives on; B drives north
    /// through the junction while A waits; C waits the whole time (parked in its lane),
    /// D drives up behind it and waits too (its motion tells which way C faces).
    fn truth(world: &WorldFromRef) -> Vec<TrackRow> {
        let mut rows = Vec::new();
        let mut xa = -60.0;
        for f in 0..(40.0 * FPS) as u32 {
            let t = f as f64 / FPS;
            let va = if t < 4.0 {
                10.0
            } else if t < 5.0 {
                10.0 * (5.0 - t)
            } else if t < 25.0 {
                0.0
            } else {
                ((t - 25.0) * 2.0).min(10.0)
            };
            xa += va / FPS;
            let mut push = |id: i64, x: f64, y: f64, h: f64, v: f64| {
                let p = world.ref_from_world(Vec2::new(x, y));
                rows.push(TrackRow {
                    frame: f,
                    track_id: id,
                    x_ref_px: p.x,
                    y_ref_px: p.y,
                    x_m: x,
                    y_m: y,
                    heading_rad: h,
                    speed_mps: v,
                    length_m: 4.6,
                    width_m: 1.9,
                    class: VehicleClass::Car,
                    visible: 1,
                });
            };
            if xa < 60.0 {
                push(1, xa, -1.75, 0.0, va);
            }
            let yb = -60.0 + 9.0 * (t - 8.0);
            if (-60.0..60.0).contains(&yb) {
                push(2, 1.75, yb, std::f64::consts::FRAC_PI_2, 9.0);
            }
            push(3, -30.0, 1.75, std::f64::consts::PI, 0.0);
            // D comes up C's lane from the east and queues behind it.
            let xd = (60.0 - 8.0 * t).max(-23.5);
            let vd = if xd > -23.5 { 8.0 } else { 0.0 };
            push(4, xd, 1.75, std::f64::consts::PI, vd);
        }
        rows
    }

    #[test]
    fn a_track_that_would_back_up_across_a_gap_is_cut() {
        let obs = |x: f64| TrackObservation {
            x_m: x,
            y_m: 0.0,
            length_m: 4.6,
            width_m: 1.8,
            class: VehicleClass::Car,
            score: 0.8,
            whole: true,
            axis_rad: Some(0.0),
        };
        let fps = 25.0;
        let cfg = TrackingConfig::default();
        // East at 1 m/s for 4 s, unseen for 2 s, then seen again at `x_after` and on
        // east from there.
        let run = |x_after: f64, end: u32| -> usize {
            let mut per_frame = vec![Vec::new(); 250];
            let mut frames = Vec::new();
            for f in 0..end {
                let x = match f {
                    0..100 => Some(f as f64 / fps),
                    100..150 => None,
                    _ => Some(x_after + (f - 150) as f64 / fps),
                };
                frames.push((f, x.map(|_| 0)));
                if let Some(x) = x {
                    per_frame[f as usize].push(obs(x));
                }
            }
            let ft = FinishedTrack { id: 1, frames };
            split_impossible_gaps(std::slice::from_ref(&ft), &per_frame, fps, &cfg).len()
        };
        assert_eq!(run(6.0, 250), 1, "on ahead: one vehicle");
        assert_eq!(
            run(-6.0, 250),
            2,
            "10 m behind where it was: the next vehicle"
        );
        // Seen once after the gap: the motion before it tells the direction.
        assert_eq!(run(-6.0, 151), 2);
        assert_eq!(run(6.0, 151), 1);
        // Seen only once before the gap: the motion after it tells the direction.
        let mut per_frame = vec![Vec::new(); 200];
        let mut frames = vec![(0u32, Some(0))];
        per_frame[0].push(obs(-10.0));
        for f in 1..200u32 {
            let seen = f >= 50;
            frames.push((f, seen.then_some(0)));
            if seen {
                per_frame[f as usize].push(obs(5.0 - (f - 50) as f64 / fps));
            }
        }
        let ft = FinishedTrack { id: 2, frames };
        assert_eq!(split_impossible_gaps(&[ft], &per_frame, fps, &cfg).len(), 2);
    }

    #[test]
    fn the_tracker_alone_keeps_every_identity_through_noise_dropouts_and_a_wait() {
        let world = WorldFromRef {
            m_per_px: 0.1,
            center_ref_px: Vec2::new(960.0, 540.0),
        };
        let rows = truth(&world);
        let noise = DetectorNoise {
            seed: 4,
            ..Default::default()
        };
        let dets = detections_from_truth(&rows, &world, &noise);
        let tracked = track_detections(&dets, &world, FPS, 1200, &TrackingConfig::default());
        let r = evaluate(&rows, &tracked, FPS, 0.5);
        assert_eq!(r.id_switches, 0, "{r:?}");
        assert_eq!(tracked.tracks.len(), 4, "{r:?}");
        assert!(r.mota >= 0.95 && r.idf1 >= 0.95, "{r:?}");
        assert!(r.pos_rmse_m < 0.1 && r.speed_rmse_mps < 0.3, "{r:?}");
        assert!(r.heading_rmse_deg < 3.0, "{r:?}");
        assert!(r.jerk_smoothed_mps3 < 0.01 * r.jerk_raw_mps3, "{r:?}");
        // Sizes come from the boxes.
        for t in &tracked.tracks {
            assert!((t.length_m - 4.6).abs() < 0.1 && (t.width_m - 1.9).abs() < 0.1);
        }
    }

    #[test]
    fn a_vehicle_unseen_while_it_waits_stays_one_track_and_a_flickering_ghost_goes() {
        let world = WorldFromRef {
            m_per_px: 0.1,
            center_ref_px: Vec2::new(960.0, 540.0),
        };
        let det = |f: u32, x_m: f64, y_m: f64| det_at(&world, f, x_m, y_m, 4.5);
        let mut dets = Vec::new();
        for f in 0..(35.0 * FPS) as u32 {
            let t = f as f64 / FPS;
            // Arrives (seen), waits 25 s where the detector no longer sees it, leaves.
            let x = if t < 3.0 {
                -30.0 + 10.0 * t - 10.0 / 6.0 * t * t
            } else if t < 28.0 {
                -15.0
            } else {
                -15.0 + 5.0 * (t - 28.0).powi(2) / 2.0
            };
            if !(3.5..28.0).contains(&t) {
                dets.push(det(f, x, -1.75));
            }
            // A ghost on the other side, seen one frame in five for 20 s.
            if f % 5 == 0 && t < 20.0 {
                dets.push(det(f, 20.0, 1.75));
            }
        }
        let tracked = track_detections(
            &dets,
            &world,
            FPS,
            (35.0 * FPS) as u32,
            &TrackingConfig::default(),
        );
        assert_eq!(tracked.tracks.len(), 1, "{:?}", tracked.tracks);
        let pts: Vec<_> = tracked.points.iter().collect();
        assert!(
            pts.iter()
                .any(|p| p.interpolated && (p.x_m + 15.0).abs() < 0.5)
        );
        assert!(pts.iter().all(|p| (p.y_m + 1.75).abs() < 0.5));
    }

    #[test]
    fn a_part_of_a_vehicle_boxed_on_its_own_is_no_second_vehicle() {
        let world = WorldFromRef {
            m_per_px: 0.1,
            center_ref_px: Vec2::new(960.0, 540.0),
        };
        let det = |f: u32, x_m: f64, y_m: f64, length_m: f64| det_at(&world, f, x_m, y_m, length_m);
        // A and B drive east side by side in two lanes 3.5 m apart; from 2 s to 8 s the
        // front of A is boxed on its own as well, 1.6 m ahead of its centre.
        let mut dets = Vec::new();
        for f in 0..300u32 {
            let x = -40.0 + 8.0 * f as f64 / FPS;
            dets.push(det(f, x, -1.75, 4.6));
            dets.push(det(f, x + 0.5, 1.75, 4.6));
            if (60..240).contains(&f) {
                dets.push(det(f, x + 1.6, -1.75, 1.4));
            }
        }
        let tracked = track_detections(&dets, &world, FPS, 300, &TrackingConfig::default());
        assert_eq!(tracked.tracks.len(), 2, "{:?}", tracked.tracks);
        let ids: Vec<i64> = tracked.tracks.iter().map(|t| t.track_id.0).collect();
        assert_eq!(ids, vec![1, 2], "renumbered");
        let no_dedup = TrackingConfig {
            duplicate_share: 2.0,
            ..TrackingConfig::default()
        };
        let tracked = track_detections(&dets, &world, FPS, 300, &no_dedup);
        assert_eq!(tracked.tracks.len(), 3, "the part has a track of its own");
    }

    #[test]
    fn a_vehicle_lost_for_a_moment_is_one_track_but_the_next_one_is_not() {
        let obs = |x: f64, length_m: f64| ob(x, 0.0, length_m);
        let fps = 30.0;
        // East at 8 m/s: seen in frames 0..60, lost for 10 frames, seen from 70 on.
        let run = |frames: std::ops::Range<u32>, x0: f64, length_m: f64| -> Piece {
            frames
                .map(|f| (f, Some(obs(x0 + 8.0 * f as f64 / fps, length_m))))
                .collect()
        };
        let cfg = TrackingConfig::default();
        let linked = link_fragments(
            vec![(0, run(0..60, 0.0, 4.5)), (1, run(70..150, 0.0, 4.5))],
            fps,
            &cfg,
        );
        assert_eq!(linked.len(), 1);
        assert_eq!(linked[0].len(), 150, "the gap filled frame by frame");
        assert!(linked[0][65].1.is_none());
        // The one found 6 m behind is the next vehicle of the queue; one starting at
        // 3 m/s is no vehicle that drove 8 m/s a third of a second before.
        let behind = link_fragments(
            vec![(0, run(0..60, 0.0, 4.5)), (1, run(70..150, -6.0, 4.5))],
            fps,
            &cfg,
        );
        assert_eq!(behind.len(), 2);
        let slow: Piece = (70..150u32)
            .map(|f| (f, Some(obs(18.7 + 3.0 * (f - 70) as f64 / fps, 4.5))))
            .collect();
        let slower = link_fragments(vec![(0, run(0..60, 0.0, 4.5)), (1, slow)], fps, &cfg);
        assert_eq!(slower.len(), 2);
        // Pieces cut from one track stay apart.
        let same = link_fragments(
            vec![(0, run(0..60, 0.0, 4.5)), (0, run(70..150, 0.0, 4.5))],
            fps,
            &cfg,
        );
        assert_eq!(same.len(), 2);
    }

    #[test]
    fn a_vehicle_whose_boxes_held_its_ghost_as_it_drove_off_is_one_track() {
        let fps = 30.0;
        // A car 4.5 m long waits at x = 0 for 2 s, then drives east at 4 m/s. For its
        // first second on the move its boxes also hold the ghost it left (their back
        // stays at -2.25 m, their front is the car's): their centres lag by half the
        // distance driven and move at half its speed. Then its own boxes are a new track.
        let x = |f: u32| 4.0 * (f.saturating_sub(60)) as f64 / fps;
        let mut waited: Piece = (0..60u32).map(|f| (f, Some(ob(0.0, 0.0, 4.5)))).collect();
        waited.extend((60..90u32).map(|f| (f, Some(ob(x(f) / 2.0, 0.0, 4.5 + x(f))))));
        let drove: Piece = (90..150u32)
            .map(|f| (f, Some(ob(x(f), 0.0, 4.5))))
            .collect();
        let cfg = TrackingConfig::default();
        let linked = link_fragments(vec![(0, waited.clone()), (1, drove)], fps, &cfg);
        assert_eq!(linked.len(), 1, "the boxes' fronts continue the car");
        assert_eq!(linked[0].len(), 150);
        // A car that starts 6 m beyond where the fronts went is another one.
        let beyond: Piece = (90..150u32)
            .map(|f| (f, Some(ob(x(f) + 6.0, 0.0, 4.5))))
            .collect();
        assert_eq!(
            link_fragments(vec![(0, waited), (1, beyond)], fps, &cfg).len(),
            2
        );
    }

    #[test]
    fn a_vehicle_whose_last_boxes_merged_with_a_neighbour_beside_it_is_one_track() {
        let fps = 30.0;
        // A van creeping east at 0.3 m/s. For its last 25 frames the online track took
        // boxes merged with a car turning past beside it: 4.5 m wide, their centres 1.5 m
        // ahead and 1 m to the side and running away at 2.4 m/s; then the van's own box
        // is a new track.
        let at = |f: u32| 0.3 * f as f64 / fps;
        let mut first: Piece = (0..60u32).map(|f| (f, Some(ob(at(f), 0.0, 5.0)))).collect();
        first.extend((60..85u32).map(|f| {
            let mut o = ob(at(f) + 1.5 + 2.4 * (f - 60) as f64 / fps, 1.0, 8.0);
            o.width_m = 4.5;
            (f, Some(o))
        }));
        let second: Piece = (85..160u32)
            .map(|f| (f, Some(ob(at(f), 0.0, 5.0))))
            .collect();
        let cfg = TrackingConfig::default();
        let linked = link_fragments(vec![(0, first.clone()), (1, second.clone())], fps, &cfg);
        assert_eq!(linked.len(), 1);
        assert_eq!(linked[0].len(), 160);
        // The merged boxes are not the van's: dropped, the frames left to fill.
        assert!(linked[0][60..85].iter().all(|(_, o)| o.is_none()));
        // Boxes as wide throughout are the vehicle's own (a truck with its shadow): its
        // end is its last box, and a start far from where that went is not it.
        let wide = |p: &Piece| -> Piece {
            p.iter()
                .map(|&(f, o)| {
                    (
                        f,
                        o.map(|mut o| {
                            o.width_m = 4.5;
                            o
                        }),
                    )
                })
                .collect()
        };
        let apart = link_fragments(vec![(0, wide(&first)), (1, wide(&second))], fps, &cfg);
        assert_eq!(apart.len(), 2);
    }

    #[test]
    fn a_track_that_takes_over_from_another_on_one_vehicle_continues_it() {
        let obs = |x: f64, y: f64| ob(x, y, 4.5);
        let fps = 30.0;
        let cfg = TrackingConfig::default();
        // East at 8 m/s. Track A follows it over frames 0..100; B is born on it at 70
        // (0.8 m ahead: the front part's box) and goes on to 150. In the overlap each
        // frame's box went to one of them.
        let x = |f: u32| 8.0 * f as f64 / fps;
        let piece = |frames: std::ops::Range<u32>, keep: &dyn Fn(u32) -> bool, dx: f64, y: f64| {
            frames
                .map(|f| (f, keep(f).then(|| obs(x(f) + dx, y))))
                .collect::<Piece>()
        };
        let a = piece(0..100, &|f| f < 70 || f % 2 == 0, 0.0, 0.0);
        let b = piece(70..150, &|f| f >= 100 || f % 2 == 1, 0.8, 0.0);
        let joined = take_over(vec![a.clone(), b.clone()], fps, &cfg);
        assert_eq!(joined.len(), 1);
        let j = &joined[0];
        assert_eq!((j[0].0, j[j.len() - 1].0, j.len()), (0, 149, 150));
        assert!(
            j[..70].iter().zip(&a).all(|(p, q)| p == q),
            "A up to B's start"
        );
        assert!(
            j[70..].iter().zip(&b).all(|(p, q)| p == q),
            "B from its start"
        );
        // A vehicle in the next lane (3.5 m over) is another one.
        let beside = piece(70..150, &|f| f >= 100 || f % 2 == 1, 0.8, 3.5);
        assert_eq!(take_over(vec![a.clone(), beside], fps, &cfg).len(), 2);
        // Along it, boxes of one vehicle touch or overlap: the 6 m and 4 m parts of a bus
        // 4.5 m apart are one vehicle; 6.3 m apart, two cars of a queue (1.8 m between them) are
        // two, and so is a box of two vehicles merged side by side (3.2 m wide) 4 m
        // ahead, however long.
        let sized = |frames: std::ops::Range<u32>, first: bool, dx: f64, l: f64, w: f64| {
            frames
                .map(|f| {
                    let seen = if first {
                        f < 70 || f % 2 == 0
                    } else {
                        f >= 100 || f % 2 == 1
                    };
                    let o = TrackObservation {
                        width_m: w,
                        ..ob(x(f) + dx, 0.0, l)
                    };
                    (f, seen.then_some(o))
                })
                .collect::<Piece>()
        };
        let parts = vec![
            sized(0..100, true, 0.0, 6.0, 2.5),
            sized(70..150, false, 4.5, 4.0, 2.5),
        ];
        assert_eq!(take_over(parts, fps, &cfg).len(), 1);
        let queue = vec![
            sized(0..100, true, 0.0, 4.5, 1.8),
            sized(70..150, false, 6.3, 4.5, 1.8),
        ];
        assert_eq!(take_over(queue, fps, &cfg).len(), 2);
        let merged = vec![
            sized(0..100, true, 0.0, 4.5, 1.8),
            sized(70..150, false, 4.0, 9.0, 3.2),
        ];
        assert_eq!(take_over(merged, fps, &cfg).len(), 2);
        // A track born on A that ends before it is a duplicate, not a takeover.
        let inside = piece(70..90, &|f| f % 2 == 1, 0.8, 0.0);
        assert_eq!(take_over(vec![a, inside], fps, &cfg).len(), 2);
    }
}
