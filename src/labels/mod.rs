//! Labels of a recording's tracks: road coordinates per point, each track's entry and
//! exit section and maneuver, and the interacting pairs — vehicles from opposite arms
//! whose paths cross with passages of the crossing point within 10 s — with their kind,
//! conflict point, who went through first (the paper's yield label) and the
//! post-encroachment time.

use crate::dataset::{InteractionPair, Track, TrackPoint};
use crate::geometry::{Vec2, wrap_angle};
use crate::site::SiteModel;
use crate::types::{Maneuver, PairKind, SectionId, TrackId};

pub mod chain;
pub mod eval;
use std::collections::HashMap;

/// Passages of the crossing point further apart than this do not make a pair, s.
pub const PAIR_MAX_GAP_S: f64 = 10.0;
/// Arms whose directions differ by more than this face each other, degrees.
pub const OPPOSITE_DEG: f64 = 150.0;

/// The maneuver from the entry arm's direction (centre outwards) to the exit arm's: the
/// turn from the direction of travel on entry to the exit arm's direction.
pub fn maneuver_between(entry_heading_rad: f64, exit_heading_rad: f64) -> Maneuver {
    let travel = entry_heading_rad + std::f64::consts::PI;
    let turn = wrap_angle(exit_heading_rad - travel).to_degrees();
    if turn.abs() < 45.0 {
        Maneuver::GoingStraight
    } else if turn.abs() > 150.0 {
        Maneuver::UTurn
    } else if turn > 0.0 {
        Maneuver::TurningLeft
    } else {
        Maneuver::TurningRight
    }
}

/// Sets every point's road coordinates.
pub fn locate_points(site: &SiteModel, points: &mut [TrackPoint]) {
    for p in points {
        p.road = site.road_position(Vec2::new(p.x_m, p.y_m));
    }
}

/// Entry section, exit section and maneuver of one track from its located points (in
/// frame order): the arm it was on last before it first entered the box, the arm it was
/// on first after it last left it. A track already inside the box at its start came from
/// the arm its heading then points away from (within 45°); one still inside at its end
/// leaves by the arm its heading then points to. A track that never reaches the box has
/// an entry (if it drives in on entry lanes) or an exit (out on exit lanes), not both.
/// The maneuver needs both.
pub fn label_track(
    site: &SiteModel,
    points: &[TrackPoint],
) -> (Option<SectionId>, Option<SectionId>, Option<Maneuver>) {
    let located: Vec<(&TrackPoint, crate::dataset::RoadPosition)> = points
        .iter()
        .filter_map(|p| p.road.map(|r| (p, r)))
        .collect();
    let (Some(first), Some(last)) = (located.first(), located.last()) else {
        return (None, None, None);
    };
    let is_box = |r: &crate::dataset::RoadPosition| r.section_id == SectionId::INTERSECTION;
    let first_box = located.iter().position(|(_, r)| is_box(r));
    let last_box = located.iter().rposition(|(_, r)| is_box(r));
    let (entry, exit) = match (first_box, last_box) {
        (Some(a), Some(b)) => {
            let entry = located[..a]
                .last()
                .map(|(_, r)| r.section_id)
                .or_else(|| arm_by_heading(site, first.0.heading_rad, true));
            let exit = located[b + 1..]
                .first()
                .map(|(_, r)| r.section_id)
                .or_else(|| arm_by_heading(site, last.0.heading_rad, false));
            (entry, exit)
        }
        _ => (
            (first.1.d_m > 0.0).then_some(first.1.section_id),
            (last.1.d_m < 0.0).then_some(last.1.section_id),
        ),
    };
    let maneuver = match (
        entry.and_then(|e| site.arm(e)),
        exit.and_then(|x| site.arm(x)),
    ) {
        (Some(e), Some(x)) if e.id == x.id => Some(Maneuver::UTurn),
        (Some(e), Some(x)) => Some(maneuver_between(e.heading_rad(), x.heading_rad())),
        _ => None,
    };
    (entry, exit, maneuver)
}

/// The arm a vehicle heading `heading_rad` comes from (`inbound`: it drives along the
/// arm towards the centre) or drives out along, within 45°.
fn arm_by_heading(site: &SiteModel, heading_rad: f64, inbound: bool) -> Option<SectionId> {
    site.arms
        .iter()
        .map(|a| {
            let along = if inbound {
                a.heading_rad() + std::f64::consts::PI
            } else {
                a.heading_rad()
            };
            (wrap_angle(heading_rad - along).abs(), a.id)
        })
        .filter(|(d, _)| *d < 45f64.to_radians())
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, id)| SectionId(id))
}

/// Labels every track (entry, exit, maneuver) from its points (sorted by track, frame).
pub fn label_tracks(site: &SiteModel, tracks: &mut [Track], points: &[TrackPoint]) {
    let by_track = group(points);
    for t in tracks {
        if let Some(pts) = by_track.get(&t.track_id) {
            let (entry, exit, m) = label_track(site, pts);
            t.entry_section = entry;
            t.exit_section = exit;
            t.maneuver = m;
        }
    }
}

fn group(points: &[TrackPoint]) -> HashMap<TrackId, &[TrackPoint]> {
    crate::dataset::runs_by_track(points)
        .into_iter()
        .map(|run| (run[0].track_id, run))
        .collect()
}

/// A vehicle's path: positions, cumulative arc length and times.
struct PathOf<'a> {
    pts: &'a [TrackPoint],
    arc: Vec<f64>,
    length: f64,
}

impl<'a> PathOf<'a> {
    fn new(pts: &'a [TrackPoint]) -> Self {
        let mut arc = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                s += (pos(p) - pos(&pts[i - 1])).norm();
            }
            arc.push(s);
        }
        PathOf {
            pts,
            arc,
            length: 0.0,
        }
        .with_length()
    }
    fn with_length(mut self) -> Self {
        self.length = self.arc.last().copied().unwrap_or(0.0);
        self
    }
    /// The frame (fractional) at which the path reaches arc length `s`, clamped.
    fn frame_at(&self, s: f64) -> f64 {
        let k = self.arc.partition_point(|&a| a < s);
        if k == 0 {
            return self.pts[0].frame as f64;
        }
        if k >= self.arc.len() {
            return self.pts[self.pts.len() - 1].frame as f64;
        }
        let (a0, a1) = (self.arc[k - 1], self.arc[k]);
        let t = if a1 > a0 { (s - a0) / (a1 - a0) } else { 0.0 };
        self.pts[k - 1].frame as f64 + t * (self.pts[k].frame as f64 - self.pts[k - 1].frame as f64)
    }
}

fn pos(p: &TrackPoint) -> Vec2 {
    Vec2::new(p.x_m, p.y_m)
}

/// Where segments p0-p1 and q0-q1 cross: (fraction along p, fraction along q).
fn cross(p0: Vec2, p1: Vec2, q0: Vec2, q1: Vec2) -> Option<(f64, f64)> {
    let r = p1 - p0;
    let s = q1 - q0;
    let den = r.x * s.y - r.y * s.x;
    if den.abs() < 1e-12 {
        return None;
    }
    let qp = q0 - p0;
    let t = (qp.x * s.y - qp.y * s.x) / den;
    let u = (qp.x * r.y - qp.y * r.x) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
}

/// The first crossing of two paths along the first: (arc length on a, arc length on b,
/// the point). Paths are scanned at every `step`-th point.
fn first_crossing(a: &PathOf, b: &PathOf, step: usize) -> Option<(f64, f64, Vec2)> {
    let idx = |n: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (0..n).step_by(step).collect();
        if v.last() != Some(&(n - 1)) {
            v.push(n - 1);
        }
        v
    };
    let (ia, ib) = (idx(a.pts.len()), idx(b.pts.len()));
    for wa in ia.windows(2) {
        let (p0, p1) = (pos(&a.pts[wa[0]]), pos(&a.pts[wa[1]]));
        let (lo, hi) = (
            Vec2::new(p0.x.min(p1.x), p0.y.min(p1.y)),
            Vec2::new(p0.x.max(p1.x), p0.y.max(p1.y)),
        );
        for wb in ib.windows(2) {
            let (q0, q1) = (pos(&b.pts[wb[0]]), pos(&b.pts[wb[1]]));
            if q0.x.max(q1.x) < lo.x
                || q0.x.min(q1.x) > hi.x
                || q0.y.max(q1.y) < lo.y
                || q0.y.min(q1.y) > hi.y
            {
                continue;
            }
            if let Some((t, u)) = cross(p0, p1, q0, q1) {
                let sa = a.arc[wa[0]] + t * (a.arc[wa[1]] - a.arc[wa[0]]);
                let sb = b.arc[wb[0]] + u * (b.arc[wb[1]] - b.arc[wb[0]]);
                return Some((sa, sb, p0 + (p1 - p0) * t));
            }
        }
    }
    None
}

/// The interacting pairs of a recording from its labelled tracks and their points
/// (sorted by track, frame) at `fps`.
pub fn find_pairs(
    site: &SiteModel,
    tracks: &[Track],
    points: &[TrackPoint],
    fps: f64,
) -> Vec<InteractionPair> {
    let by_track = group(points);
    let paths: HashMap<TrackId, PathOf> = by_track
        .iter()
        .filter(|(_, p)| p.len() >= 2)
        .map(|(id, p)| (*id, PathOf::new(p)))
        .collect();
    let info: HashMap<TrackId, &Track> = tracks.iter().map(|t| (t.track_id, t)).collect();
    let mut out = Vec::new();
    for (i, ta) in tracks.iter().enumerate() {
        for tb in &tracks[i + 1..] {
            let (Some(ea), Some(eb)) = (
                ta.entry_section.and_then(|s| site.arm(s)),
                tb.entry_section.and_then(|s| site.arm(s)),
            ) else {
                continue;
            };
            if wrap_angle(ea.heading_rad() - eb.heading_rad())
                .abs()
                .to_degrees()
                <= OPPOSITE_DEG
            {
                continue;
            }
            let (Some(pa), Some(pb)) = (paths.get(&ta.track_id), paths.get(&tb.track_id)) else {
                continue;
            };
            let Some((sa, sb, c)) = first_crossing(pa, pb, 3) else {
                continue;
            };
            let (fa, fb) = (pa.frame_at(sa), pb.frame_at(sb));
            if (fa - fb).abs() / fps > PAIR_MAX_GAP_S {
                continue;
            }
            // The first through leaves the point when its rear passes it; the second
            // reaches it with its front.
            let ((p1, s1, t1), (p2, s2, t2)) = if fa <= fb {
                ((pa, sa, ta), (pb, sb, tb))
            } else {
                ((pb, sb, tb), (pa, sa, ta))
            };
            let leave = p1.frame_at((s1 + 0.5 * t1.length_m).min(p1.length));
            let reach = p2.frame_at((s2 - 0.5 * t2.length_m).max(0.0));
            let ma = info[&ta.track_id].maneuver;
            let mb = info[&tb.track_id].maneuver;
            let (kind, swap) = match (ma, mb) {
                (Some(a), Some(b)) => PairKind::of(a, b),
                _ => (PairKind::Other, false),
            };
            let (a, b) = if swap {
                (tb.track_id, ta.track_id)
            } else {
                (ta.track_id, tb.track_id)
            };
            out.push(InteractionPair {
                kind,
                track_a: a,
                track_b: b,
                conflict_x_m: c.x,
                conflict_y_m: c.y,
                first_through: t1.track_id,
                pet_s: (reach - leave) / fps,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::site::{SiteArm, SiteModel};
    use crate::types::VehicleClass;

    fn site() -> SiteModel {
        let arm = |id: u32, heading_deg: f64| SiteArm {
            id,
            heading_deg,
            stop_line_m: 10.0,
            lanes_in: 1,
            lanes_out: 1,
            lane_width_m: 3.5,
            center_line_offset_m: 0.0,
        };
        SiteModel {
            name: "x".into(),
            m_per_px: 0.1,
            center_ref_px: [0.0, 0.0],
            arms: vec![arm(1, 0.0), arm(2, 90.0), arm(3, 180.0), arm(4, 270.0)],
            road_polygon_ref_px: None,
            notes: vec![],
        }
    }

    fn track(
        id: i64,
        path: impl Fn(f64) -> Vec2,
        frames: std::ops::Range<u32>,
        fps: f64,
    ) -> (Track, Vec<TrackPoint>) {
        let pts: Vec<TrackPoint> = frames
            .clone()
            .map(|f| {
                let p = path(f as f64 / fps);
                TrackPoint {
                    track_id: TrackId(id),
                    frame: f,
                    x_m: p.x,
                    y_m: p.y,
                    vx_mps: 0.0,
                    vy_mps: 0.0,
                    ax_mps2: 0.0,
                    ay_mps2: 0.0,
                    heading_rad: 0.0,
                    road: None,
                    interpolated: false,
                }
            })
            .collect();
        let t = Track {
            track_id: TrackId(id),
            class: VehicleClass::Car,
            length_m: 4.0,
            width_m: 1.8,
            first_frame: frames.start,
            last_frame: frames.end - 1,
            maneuver: None,
            entry_section: None,
            exit_section: None,
        };
        (t, pts)
    }

    #[test]
    fn maneuvers_and_a_left_turn_yielding_to_oncoming_traffic() {
        let s = site();
        let fps = 10.0;
        // A comes from the east (arm 1, westbound on its entry lane y = +1.75) and goes
        // straight on, at 10 m/s, reaching x = 0 at t = 4 s.
        let (ta, mut pa) = track(1, |t| Vec2::new(40.0 - 10.0 * t, 1.75), 0..80, fps);
        // B comes from the west (arm 3, eastbound at y = -1.75) and turns left to the
        // north (arm 2, exit lane x = +1.75... its exit side): a quarter circle of radius
        // 3.5 m about (-1.75, 1.75), after A has passed.
        let b_path = |t: f64| {
            let t = t - 2.0; // 2 s behind
            if t < 3.0 {
                Vec2::new(-1.75 - 8.0 * (3.0 - t), -1.75)
            } else {
                let ang = ((t - 3.0) * 8.0 / 3.5).min(std::f64::consts::FRAC_PI_2);
                let rest = ((t - 3.0) * 8.0 - 3.5 * std::f64::consts::FRAC_PI_2).max(0.0);
                Vec2::new(-1.75 + 3.5 * ang.sin(), 1.75 - 3.5 * ang.cos() + rest)
            }
        };
        let (tb, mut pb) = track(2, b_path, 0..90, fps);
        locate_points(&s, &mut pa);
        locate_points(&s, &mut pb);
        let mut tracks = vec![ta, tb];
        let mut points = pa;
        points.extend(pb);
        label_tracks(&s, &mut tracks, &points);
        assert_eq!(tracks[0].maneuver, Some(Maneuver::GoingStraight));
        assert_eq!(
            (tracks[0].entry_section, tracks[0].exit_section),
            (Some(SectionId(1)), Some(SectionId(3)))
        );
        assert_eq!(tracks[1].maneuver, Some(Maneuver::TurningLeft));
        assert_eq!(tracks[1].exit_section, Some(SectionId(2)));
        let pairs = find_pairs(&s, &tracks, &points, fps);
        assert_eq!(pairs.len(), 1, "{pairs:?}");
        let p = &pairs[0];
        assert_eq!(p.kind, PairKind::GsTl);
        assert_eq!(
            (p.track_a, p.track_b, p.first_through),
            (TrackId(1), TrackId(2), TrackId(1))
        );
        // A crosses y = 1.75 where B's arc does: x = -1.75 + 3.5 sin(ang), with
        // 1.75 - 3.5 cos(ang) = 1.75, i.e. ang = 90°: x = 1.75.
        assert!(
            (p.conflict_x_m - 1.75).abs() < 0.2 && (p.conflict_y_m - 1.75).abs() < 0.05,
            "{p:?}"
        );
        // A's rear leaves x = 1.75 at t = (40 - 1.75 + 2) / 10 = 4.025 s; B's front
        // reaches it 2 m (half its length) of arc before the point.
        let b_at = 2.0 + 3.0 + (3.5 * std::f64::consts::FRAC_PI_2 - 2.0) / 8.0;
        assert!(
            (p.pet_s - (b_at - 4.025)).abs() < 0.15,
            "{p:?} vs {}",
            b_at - 4.025
        );
    }

    #[test]
    fn parallel_or_far_apart_passages_make_no_pair() {
        let s = site();
        let fps = 10.0;
        let (ta, pa) = track(1, |t| Vec2::new(40.0 - 10.0 * t, 1.75), 0..80, fps);
        let (tb, pb) = track(2, |t| Vec2::new(-40.0 + 10.0 * t, -1.75), 0..80, fps);
        let mut tracks = vec![ta, tb];
        let mut points = pa;
        points.extend(pb);
        locate_points(&s, &mut points);
        label_tracks(&s, &mut tracks, &points);
        assert!(find_pairs(&s, &tracks, &points, fps).is_empty());
    }

    #[test]
    fn the_turn_decides_the_maneuver() {
        use std::f64::consts::PI;
        // Entering from the east arm (heading 0): straight on exits west.
        assert_eq!(maneuver_between(0.0, PI), Maneuver::GoingStraight);
        assert_eq!(maneuver_between(0.0, -PI / 2.0), Maneuver::TurningLeft);
        assert_eq!(maneuver_between(0.0, PI / 2.0), Maneuver::TurningRight);
        assert_eq!(maneuver_between(0.0, 0.1), Maneuver::UTurn);
    }
}
