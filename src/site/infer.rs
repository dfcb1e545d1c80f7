//! Map construction when no site file is given: the site inferred from the tracks.
//!
//! - **centre**: the median of the points where the paths of vehicles crossing each
//!   other at 50–130° meet (the middle of the box), else the mean of the moving points;
//! - **arms**: peaks of the directions (seen from the centre) of the moving points
//!   15–80 m out, each arm's direction refined to the mean direction of travel there;
//! - **lanes**: peaks of the lateral offsets of the vehicles driving in (entry lanes)
//!   and out (exit lanes; an exit peak among the entry lanes is wrong-way tracks and
//!   dropped); the centre line half a lane inside the innermost exit lane (always
//!   driven, where an entry left-turn bay may not be); the lane width the median
//!   spacing of neighbouring lanes (an arm with one lane each way
//!   gets the spacing of its two lanes, and failing that 3.5 m, said in the notes);
//! - **stop line**: half a metre before the front of the first vehicle of each queue
//!   (the nearest over the lanes; vehicles waiting inside the crossing roads to turn
//!   are no queue), else clear of the crossing roads plus a crosswalk;
//! - arms are numbered 1, 2, … counter-clockwise from the +x direction of the world.
//!
//! The scale is not inferred here: it comes with the world frame the tracks are in
//! ([`scale_from_lanes`] estimates it from the lane widths, for the notes).

use super::{SiteArm, SiteModel};
use crate::dataset::{Track, TrackPoint};
use crate::geometry::{Vec2, WorldFromRef, unit, wrap_angle};
use crate::stats::upper_median;
use crate::types::TrackId;
use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

/// A lane width assumed where the tracks do not show one, m (a common urban lane).
pub const ASSUMED_LANE_WIDTH_M: f64 = 3.5;

fn moving(p: &TrackPoint) -> bool {
    !p.interpolated && p.vx_mps.hypot(p.vy_mps) >= 2.0
}

fn pos(p: &TrackPoint) -> Vec2 {
    Vec2::new(p.x_m, p.y_m)
}

/// Where tracks cross each other at a wide angle (world m).
fn crossing_points(by_track: &[&[TrackPoint]]) -> Vec<Vec2> {
    // Paths thinned to about every 2 m of travel.
    let thin: Vec<Vec<(Vec2, Vec2)>> = by_track
        .iter()
        .map(|pts| {
            let mut out: Vec<(Vec2, Vec2)> = Vec::new();
            let mut last: Option<Vec2> = None;
            for p in pts.iter().filter(|p| moving(p)) {
                let q = pos(p);
                if last.is_none_or(|l| (q - l).norm() >= 2.0) {
                    if let Some(l) = last {
                        out.push((l, q));
                    }
                    last = Some(q);
                }
            }
            out
        })
        .collect();
    let mut out = Vec::new();
    for i in 0..thin.len() {
        for j in i + 1..thin.len() {
            'segs: for &(a0, a1) in &thin[i] {
                for &(b0, b1) in &thin[j] {
                    let r = a1 - a0;
                    let s = b1 - b0;
                    let den = r.x * s.y - r.y * s.x;
                    let sin = den / (r.norm() * s.norm());
                    if sin.abs() < 50f64.to_radians().sin() {
                        continue;
                    }
                    let qp = b0 - a0;
                    let t = (qp.x * s.y - qp.y * s.x) / den;
                    let u = (qp.x * r.y - qp.y * r.x) / den;
                    if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) {
                        out.push(a0 + r * t);
                        break 'segs;
                    }
                }
            }
        }
    }
    out
}

/// Peaks of a circular histogram of `angles` (rad): at least `min_share` of the mass
/// and `min_gap` apart.
fn angle_peaks(angles: &[f64], min_share: f64, min_gap: f64) -> Vec<f64> {
    const BINS: usize = 72;
    let mut h = [0.0f64; BINS];
    for a in angles {
        let k = ((a.rem_euclid(TAU) / TAU) * BINS as f64) as usize % BINS;
        h[k] += 1.0;
    }
    // Smooth over ±2 bins (±10°).
    let sm: Vec<f64> = (0..BINS)
        .map(|k| (0..5).map(|d| h[(k + BINS + d - 2) % BINS]).sum())
        .collect();
    let total: f64 = h.iter().sum();
    let mut peaks: Vec<(f64, f64)> = (0..BINS)
        .filter(|&k| sm[k] >= sm[(k + 1) % BINS] && sm[k] > sm[(k + BINS - 1) % BINS])
        .filter(|&k| sm[k] >= min_share * total)
        .map(|k| (sm[k], (k as f64 + 0.5) / BINS as f64 * TAU))
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<f64> = Vec::new();
    for (_, a) in peaks {
        if out.iter().all(|b| wrap_angle(a - b).abs() >= min_gap) {
            out.push(a);
        }
    }
    out
}

/// Peaks of lateral offsets (m), 0.25 m bins smoothed by a 0.5 m kernel, at least 10% of
/// the highest and 2.2 m apart; sorted by distance from the centre line (abs value).
fn offset_peaks(d: &[f64]) -> Vec<f64> {
    if d.is_empty() {
        return Vec::new();
    }
    let lo = d.iter().copied().fold(f64::MAX, f64::min) - 1.0;
    let hi = d.iter().copied().fold(f64::MIN, f64::max) + 1.0;
    let n = (((hi - lo) / 0.25).ceil() as usize).max(1);
    let mut h = vec![0.0f64; n];
    for v in d {
        let k = (((v - lo) / 0.25) as usize).min(n - 1);
        h[k] += 1.0;
    }
    let sm: Vec<f64> = (0..n)
        .map(|k| {
            (k.saturating_sub(2)..(k + 3).min(n))
                .map(|j| h[j] * (1.0 - (j as f64 - k as f64).abs() / 3.0))
                .sum()
        })
        .collect();
    let top = sm.iter().copied().fold(0.0, f64::max);
    let mut cand: Vec<(f64, f64)> = (0..n)
        .filter(|&k| (k == 0 || sm[k] > sm[k - 1]) && (k + 1 == n || sm[k] >= sm[k + 1]))
        .filter(|&k| sm[k] >= 0.1 * top)
        .map(|k| (sm[k], lo + (k as f64 + 0.5) * 0.25))
        .collect();
    cand.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<f64> = Vec::new();
    for (_, v) in cand {
        if out.iter().all(|u| (u - v).abs() >= 2.2) {
            out.push(v);
        }
    }
    out.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    out
}

/// The exit-lane peaks `out` that lie beyond the entry lanes `entry` (driving on the
/// right, exit offsets are smaller): an exit peak among the entry lanes is a few
/// tracks driving the wrong way there (a ghost, a swapped identity), and taken as the
/// innermost exit lane it would move the centre line by a lane.
fn exit_lanes_beside(entry: &[f64], out: Vec<f64>) -> Vec<f64> {
    const HALF_NARROWEST_LANE_M: f64 = 1.25;
    match entry.iter().copied().reduce(f64::min) {
        Some(inner_in) => out
            .into_iter()
            .filter(|&d| d < inner_in - HALF_NARROWEST_LANE_M)
            .collect(),
        None => out,
    }
}

/// The median spacing of neighbouring offsets, if there are two or more.
fn spacing(peaks: &[f64]) -> Vec<f64> {
    let mut s = peaks.to_vec();
    s.sort_by(f64::total_cmp);
    s.windows(2).map(|w| w[1] - w[0]).collect()
}

/// The site of a recording from its smoothed tracks (points sorted by track, frame) in
/// the world frame `world` (whose scale is taken as it is). The result's centre is the
/// inferred one: move the points there with [`reframe`] before locating them.
pub fn infer_site(
    tracks: &[Track],
    points: &[TrackPoint],
    world: &WorldFromRef,
    name: &str,
) -> SiteModel {
    let mut notes = vec!["inferred from the tracks (no site file)".to_string()];
    let by_track = crate::dataset::runs_by_track(points);
    let length_of: HashMap<TrackId, f64> =
        tracks.iter().map(|t| (t.track_id, t.length_m)).collect();

    // Centre.
    let crossings = crossing_points(&by_track);
    let mut center = if crossings.len() >= 3 {
        let mut xs: Vec<f64> = crossings.iter().map(|p| p.x).collect();
        let mut ys: Vec<f64> = crossings.iter().map(|p| p.y).collect();
        Vec2::new(
            upper_median(&mut xs).unwrap(),
            upper_median(&mut ys).unwrap(),
        )
    } else {
        notes.push("too few crossing paths: centre is the mean of the moving points".into());
        let m: Vec<Vec2> = points.iter().filter(|p| moving(p)).map(pos).collect();
        if m.is_empty() {
            Vec2::zeros()
        } else {
            m.iter().sum::<Vec2>() / m.len() as f64
        }
    };

    // Arms around that centre; then the centre moved to where the arms' centre lines
    // meet best (a tee's crossings all lie on one side of its centre), and the arms
    // found again around it.
    let mut arms = arms_around(center, points, &mut Vec::new());
    if let Some(c) = lines_meet(&arms, center) {
        center = c;
    }
    arms = arms_around(center, points, &mut notes);
    stop_lines(&mut arms, center, points, &length_of, &mut notes);
    let c_ref = world.ref_from_world(center);
    SiteModel {
        name: name.to_string(),
        m_per_px: world.m_per_px,
        center_ref_px: [c_ref.x, c_ref.y],
        arms,
        road_polygon_ref_px: None,
        notes,
    }
}

/// The arms seen from `center`: directions, lanes, centre lines (stop lines left 0).
fn arms_around(center: Vec2, points: &[TrackPoint], notes: &mut Vec<String>) -> Vec<SiteArm> {
    let far: Vec<&TrackPoint> = points
        .iter()
        .filter(|p| moving(p) && (15.0..80.0).contains(&(pos(p) - center).norm()))
        .collect();
    let dirs: Vec<f64> = far
        .iter()
        .map(|p| {
            let q = pos(p) - center;
            q.y.atan2(q.x)
        })
        .collect();
    let mut headings = angle_peaks(&dirs, 0.04, 40f64.to_radians());
    // Each arm's direction: the mean axis of travel of the points around its peak,
    // pointed outwards.
    for h in headings.iter_mut() {
        let (mut c, mut s) = (0.0, 0.0);
        for p in &far {
            let q = pos(p) - center;
            if wrap_angle(q.y.atan2(q.x) - *h).abs() < 20f64.to_radians() {
                let a = p.vy_mps.atan2(p.vx_mps);
                c += (2.0 * a).cos();
                s += (2.0 * a).sin();
            }
        }
        if c != 0.0 || s != 0.0 {
            let axis = 0.5 * s.atan2(c);
            let out = if wrap_angle(axis - *h).abs() <= PI / 2.0 {
                axis
            } else {
                axis + PI
            };
            *h = wrap_angle(out);
        }
    }
    headings.sort_by(|a, b| a.rem_euclid(TAU).total_cmp(&b.rem_euclid(TAU)));

    let mut arms: Vec<SiteArm> = Vec::new();
    for (k, h) in headings.iter().enumerate() {
        let u = unit(*h);
        let n = crate::geometry::left_normal(u);
        let (mut d_in, mut d_out) = (Vec::new(), Vec::new());
        for p in &far {
            let q = pos(p) - center;
            if wrap_angle(q.y.atan2(q.x) - h).abs() >= 25f64.to_radians() {
                continue;
            }
            let v = Vec2::new(p.vx_mps, p.vy_mps);
            // Only vehicles driving along the arm.
            if v.dot(&u).abs() < 0.9 * v.norm() {
                continue;
            }
            if v.dot(&u) < 0.0 {
                d_in.push(q.dot(&n));
            } else {
                d_out.push(q.dot(&n));
            }
        }
        let pin = offset_peaks(&d_in);
        let pout = exit_lanes_beside(&pin, offset_peaks(&d_out));
        let inner_in = pin.iter().copied().fold(f64::MAX, f64::min);
        let inner_out = pout.iter().copied().fold(f64::MIN, f64::max);
        let mut gaps: Vec<f64> = spacing(&pin);
        gaps.extend(spacing(&pout));
        let width = match upper_median(&mut gaps) {
            Some(w) if (2.5..=5.0).contains(&w) => w,
            _ if !pin.is_empty()
                && !pout.is_empty()
                && (2.5..=5.0).contains(&(inner_in - inner_out)) =>
            {
                inner_in - inner_out
            }
            _ => {
                notes.push(format!(
                    "arm {}: lane width not seen, {ASSUMED_LANE_WIDTH_M} m assumed",
                    k + 1
                ));
                ASSUMED_LANE_WIDTH_M
            }
        };
        // The centre line half a lane beside the innermost exit lane: exit lane 1 is
        // always driven (straight on and turning in from the side), while the innermost
        // entry lane may be a left-turn bay nobody used.
        let offset = match (pin.is_empty(), pout.is_empty()) {
            (_, false) => inner_out + 0.5 * width,
            (false, true) => inner_in - 0.5 * width,
            (true, true) => 0.0,
        };
        // Lanes: as many as the peaks, or as wide as the spread of the offsets.
        let count = |peaks: &[f64], side: f64| -> u32 {
            peaks
                .iter()
                .map(|d| (((d - offset) * side) / width + 0.5).round().max(1.0) as u32)
                .max()
                .unwrap_or(0)
        };
        let lanes_in = count(&pin, 1.0);
        let lanes_out = count(&pout, -1.0);
        arms.push(SiteArm {
            id: k as u32 + 1,
            heading_deg: h.to_degrees().rem_euclid(360.0),
            stop_line_m: 0.0,
            lanes_in,
            lanes_out,
            lane_width_m: width,
            center_line_offset_m: offset,
        });
    }

    arms
}

/// Where the arms' centre lines meet (least squares), if they are not all parallel.
fn lines_meet(arms: &[SiteArm], center: Vec2) -> Option<Vec2> {
    if arms.len() < 2 {
        return None;
    }
    // Line k: n_k · (q - center) = offset_k.
    let (mut a11, mut a12, mut a22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for a in arms {
        let n = a.n();
        let o = a.center_line_offset_m + n.dot(&center);
        a11 += n.x * n.x;
        a12 += n.x * n.y;
        a22 += n.y * n.y;
        b1 += n.x * o;
        b2 += n.y * o;
    }
    let det = a11 * a22 - a12 * a12;
    if det.abs() < 0.05 * (a11 + a22).powi(2) {
        return None;
    }
    Some(Vec2::new(
        (a22 * b1 - a12 * b2) / det,
        (a11 * b2 - a12 * b1) / det,
    ))
}

/// Each arm's stop line: half a metre before where the first vehicles of its queues
/// stand (the front nearest the centre in any entry lane, not inside the crossing
/// roads: a lane whose first vehicle was not seen only stands farther back); else clear
/// of the crossing roads plus a crosswalk.
fn stop_lines(
    arms: &mut [SiteArm],
    center: Vec2,
    points: &[TrackPoint],
    length_of: &HashMap<TrackId, f64>,
    notes: &mut Vec<String>,
) {
    for k in 0..arms.len() {
        let a = arms[k].clone();
        // Per entry lane, per track, the front of the vehicle where it stood nearest the
        // centre.
        let mut fronts: HashMap<(u32, TrackId), f64> = HashMap::new();
        for p in points
            .iter()
            .filter(|p| !p.interpolated && p.vx_mps.hypot(p.vy_mps) < 0.3)
        {
            let q = pos(p) - center;
            let (r, d) = a.local(q);
            let facing_in =
                wrap_angle(p.heading_rad - (a.heading_rad() + PI)).abs() < 20f64.to_radians();
            if r < 3.0 || d <= 0.0 || d > a.lanes_in as f64 * a.lane_width_m + 1.0 || !facing_in {
                continue;
            }
            let front = r - 0.5 * length_of.get(&p.track_id).copied().unwrap_or(4.5);
            let e = fronts
                .entry((a.lane_at(d).0, p.track_id))
                .or_insert(f64::MAX);
            *e = e.min(front);
        }
        let mut by_lane: HashMap<u32, Vec<f64>> = HashMap::new();
        for ((lane, _), f) in fronts {
            by_lane.entry(lane).or_default().push(f);
        }
        // Vehicles waiting inside the box (to turn left) are not queues.
        let clear = clear_of_crossing(arms, k);
        let lines: Vec<f64> = by_lane
            .into_values()
            .filter_map(|v| {
                v.into_iter()
                    .filter(|&f| f >= clear - 2.0)
                    .min_by(f64::total_cmp)
            })
            .collect();
        arms[k].stop_line_m = match lines.into_iter().min_by(f64::total_cmp) {
            Some(f) => f - 0.5,
            None => {
                notes.push(format!(
                    "arm {}: no queue seen, stop line put clear of the crossing roads",
                    k + 1
                ));
                clear
            }
        };
    }
}

/// The distance from the centre at which arm `k` is clear of every crossing road, plus a
/// 3 m crosswalk and 1.5 m.
fn clear_of_crossing(arms: &[SiteArm], k: usize) -> f64 {
    let a = &arms[k];
    let hw = |b: &SiteArm| b.lanes_in.max(b.lanes_out) as f64 * b.lane_width_m + 0.5;
    let mut r: f64 = 6.0;
    for (j, b) in arms.iter().enumerate() {
        if j == k {
            continue;
        }
        let ang = wrap_angle(a.heading_rad() - b.heading_rad());
        let (sin, cos) = (ang.sin().abs(), ang.cos().abs());
        if sin > 0.3 {
            r = r.max(hw(b) / sin + hw(a) * cos / sin);
        }
    }
    r + 4.5
}

/// Moves points from world frame `from` into world frame `to` (through the reference
/// frame; the scale is the same or the points are rescaled with it).
pub fn reframe(points: &mut [TrackPoint], from: &WorldFromRef, to: &WorldFromRef) {
    let k = from.m_per_px / to.m_per_px;
    for p in points {
        let q = to.world_from_ref(from.ref_from_world(Vec2::new(p.x_m, p.y_m)));
        p.x_m = q.x;
        p.y_m = q.y;
        p.vx_mps /= k;
        p.vy_mps /= k;
        p.ax_mps2 /= k;
        p.ay_mps2 /= k;
    }
}

/// The scale the lane widths imply if lanes are [`ASSUMED_LANE_WIDTH_M`] wide: the
/// site's m/px times the assumed over the seen median width.
pub fn scale_from_lanes(site: &SiteModel) -> Option<f64> {
    let mut w: Vec<f64> = site.arms.iter().map(|a| a.lane_width_m).collect();
    upper_median(&mut w).map(|w| site.m_per_px * ASSUMED_LANE_WIDTH_M / w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exit_peak_among_the_entry_lanes_is_dropped() {
        // Entry lanes at 1.9 and 5.4 m; exit lanes at -1.3 and -4.8 m, and a wrong-way
        // peak at 2.2 m (inside entry lane 1).
        let kept = exit_lanes_beside(&[1.9, 5.4], vec![-1.3, 2.2, -4.8]);
        assert_eq!(kept, vec![-1.3, -4.8]);
        // No entry lanes seen: nothing to judge by.
        assert_eq!(exit_lanes_beside(&[], vec![2.2]), vec![2.2]);
    }

    #[test]
    fn no_traffic_gives_a_site_that_validation_refuses_and_nothing_panics() {
        let world = WorldFromRef {
            m_per_px: 0.1,
            center_ref_px: Vec2::new(960.0, 540.0),
        };
        let site = infer_site(&[], &[], &world, "empty");
        assert!(site.arms.is_empty());
        let e = site.validate("inferred").unwrap_err().to_string();
        assert!(e.contains("arms"), "{e}");
        assert!(site.road_position(Vec2::new(1.0, 2.0)).is_none());
    }
}
