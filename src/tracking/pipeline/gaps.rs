//! Tracks cut where they went through a gap that cannot have happened: the vehicle
//! would have backed up, or another vehicle stood where it waited unseen.

use super::{Piece, TrackingConfig};
use crate::geometry::Vec2;
use crate::tracking::smooth::TrackObservation;
use crate::tracking::tracker::FinishedTrack;

/// The finished tracks as runs of (frame, observation), each cut where it went through a
/// gap that cannot have happened: one after which the vehicle would have backed up
/// (`went_backward`), or a track unseen between two sightings near one place
/// (a vehicle standing, which the detector lost) while another track's detection came
/// within `gap_clearance_m` of that place — two vehicles cannot stand on one spot, so
/// the first had left and the sighting after the gap is another vehicle (the next one in
/// the queue, say).
pub(super) fn split_impossible_gaps(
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
