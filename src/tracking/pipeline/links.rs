//! Pieces of one vehicle's track joined again: a piece lost for a moment linked to the
//! one that starts where it would have got to, and a track that another took over on
//! the same vehicle continued by it.

use super::{Piece, TrackingConfig};
use crate::detection::MAX_VEHICLE_WIDTH_M;
use crate::geometry::Vec2;
use crate::stats::upper_median;
use crate::tracking::smooth::{SmoothConfig, TrackObservation, smooth_track};
use crate::types::TrackId;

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
pub(super) fn link_fragments(
    pieces: Vec<(usize, Piece)>,
    fps: f64,
    cfg: &TrackingConfig,
) -> Vec<Piece> {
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
pub(super) fn take_over(mut pieces: Vec<Piece>, fps: f64, cfg: &TrackingConfig) -> Vec<Piece> {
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
