//! Detections of a whole video (reference-frame pixels) to smoothed tracks (world metres):
//! the online tracker frame by frame, then the offline smoother over each finished track.
//! Between them, the repairs of the tracker's mistakes: `gaps` cuts a track where it went
//! through a gap that cannot have happened, `links` joins pieces of one vehicle again.

use super::smooth::{FlowField, SmoothConfig, TrackObservation, smooth_track};
use super::tracker::{Observation, Tracker, TrackerConfig};
use crate::dataset::{Track, TrackPoint};
use crate::detection::Detection;
use crate::geometry::{Vec2, WorldFromRef};
use crate::types::TrackId;

mod gaps;
mod links;
#[cfg(test)]
mod tests;

use gaps::split_impossible_gaps;
use links::{link_fragments, take_over};

/// A run of a track: (frame, the observation it took there; `None` where it coasted).
pub(super) type Piece = Vec<(u32, Option<TrackObservation>)>;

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
