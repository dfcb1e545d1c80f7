//! Reference paths through a site's geometry: for a vehicle on an entry lane and a
//! direction (GS / TL / TR), the lane-centre path it would drive — the entry lane's centre
//! line to the stop line, a smooth turn (a cubic Bézier tangent to both lanes) across the
//! box, then the exit lane's centre line — and the points of that path ahead of where the
//! vehicle is. The trajectory network's third variant reads these.

use urbanflow::geometry::Vec2;
use urbanflow::labels::maneuver_between;
use urbanflow::site::{SiteArm, SiteModel};
use urbanflow::types::Maneuver;

/// How far out along the entry and exit arms a path reaches, m from the centre.
const REACH_M: f64 = 120.0;
/// Spacing of a path's vertices, m.
const STEP_M: f64 = 1.0;

/// The exit arm a `direction` from `entry` leads to, when the site has one.
pub fn exit_arm<'a>(
    site: &'a SiteModel,
    entry: &SiteArm,
    direction: Maneuver,
) -> Option<&'a SiteArm> {
    site.arms
        .iter()
        .filter(|a| a.id != entry.id)
        .find(|a| maneuver_between(entry.heading_rad(), a.heading_rad()) == direction)
}

/// The exit lane a vehicle in entry lane `lane` takes for `direction`: left turns the
/// innermost, right turns the outermost, through traffic the lane opposite (the extra
/// entry lanes of a wider approach being left-turn bays).
fn exit_lane(entry: &SiteArm, exit: &SiteArm, lane: u32, direction: Maneuver) -> u32 {
    let out = exit.lanes_out.max(1);
    match direction {
        Maneuver::TurningLeft => 1,
        Maneuver::TurningRight => out,
        _ => {
            let bays = entry.lanes_in.saturating_sub(out);
            lane.saturating_sub(bays).clamp(1, out)
        }
    }
}

/// The lane-centre path from entry lane `lane` of `entry` for `direction`, world metres,
/// vertices about 1 m apart in driving order; `None` when the site has no arm that way.
pub fn path(
    site: &SiteModel,
    entry: &SiteArm,
    lane: u32,
    direction: Maneuver,
) -> Option<Vec<Vec2>> {
    let exit = exit_arm(site, entry, direction)?;
    let lane = lane.clamp(1, entry.lanes_in.max(1));
    let d_in = entry.entry_lane_center(lane);
    let d_out = exit.exit_lane_center(exit_lane(entry, exit, lane, direction));
    let mut out = Vec::new();
    let mut r = REACH_M;
    while r > entry.stop_line_m {
        out.push(entry.point(r, d_in));
        r -= STEP_M;
    }
    let p0 = entry.point(entry.stop_line_m, d_in);
    let p3 = exit.point(exit.stop_line_m, d_out);
    let chord = (p3 - p0).norm();
    // Control points along both lanes' directions: a quarter circle's tangent length
    // for a right angle, and a third of the chord for a straight crossing.
    let k = chord * 0.4;
    let p1 = p0 - entry.u() * k;
    let p2 = p3 - exit.u() * k;
    let n = ((chord / STEP_M).ceil() as usize).max(2);
    for i in 0..n {
        let t = i as f64 / n as f64;
        let u = 1.0 - t;
        out.push(
            p0 * (u * u * u) + p1 * (3.0 * u * u * t) + p2 * (3.0 * u * t * t) + p3 * (t * t * t),
        );
    }
    let mut r = exit.stop_line_m;
    while r <= REACH_M {
        out.push(exit.point(r, d_out));
        r += STEP_M;
    }
    Some(out)
}

/// `n` points of `path` every `spacing_m` of arc length ahead of the point of the path
/// nearest to `p` (the last vertex repeats past the path's end).
pub fn ahead(path: &[Vec2], p: Vec2, n: usize, spacing_m: f64) -> Vec<Vec2> {
    let Some(nearest) = (0..path.len()).min_by(|&a, &b| {
        (path[a] - p)
            .norm_squared()
            .total_cmp(&(path[b] - p).norm_squared())
    }) else {
        return vec![p; n];
    };
    let mut out = Vec::with_capacity(n);
    let (mut i, mut walked) = (nearest, 0.0);
    for k in 1..=n {
        let want = k as f64 * spacing_m;
        while i + 1 < path.len() && walked + (path[i + 1] - path[i]).norm() < want {
            walked += (path[i + 1] - path[i]).norm();
            i += 1;
        }
        if i + 1 < path.len() {
            let seg = path[i + 1] - path[i];
            let f = ((want - walked) / seg.norm().max(1e-9)).clamp(0.0, 1.0);
            out.push(path[i] + seg * f);
        } else {
            out.push(path[path.len() - 1]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::tests::cross;

    #[test]
    fn paths_lead_to_the_arm_of_their_direction_along_lane_centres() {
        let site = cross();
        // Entering from the west arm (heading 180°): travel is eastwards.
        let west = site.arms.iter().find(|a| a.heading_deg == 180.0).unwrap();
        for (dir, out_heading) in [
            (Maneuver::GoingStraight, 0.0),
            (Maneuver::TurningLeft, 90.0),
            (Maneuver::TurningRight, 270.0),
        ] {
            let p = path(&site, west, 1, dir).unwrap();
            let first = p[0];
            let last = p[p.len() - 1];
            // Starts 120 m out on the west arm in entry lane 1 (1.75 m to the right of
            // the centre line, driving east: y = -1.75).
            assert!(
                (first.x + 120.0).abs() < 1e-9 && (first.y + 1.75).abs() < 1e-9,
                "{first:?}"
            );
            let exit = site
                .arms
                .iter()
                .find(|a| a.heading_deg == out_heading)
                .unwrap();
            let (r, d) = exit.local(last);
            assert!(r > 119.0, "{dir:?} ends at {last:?}");
            assert!((d + 1.75).abs() < 1e-6, "{dir:?}: exit lane offset {d}");
            // No jumps: vertices at most a little over a metre apart.
            for w in p.windows(2) {
                assert!((w[1] - w[0]).norm() < 1.6, "{dir:?}: {w:?}");
            }
        }
    }

    #[test]
    fn points_ahead_follow_the_path_from_the_nearest_vertex() {
        let line: Vec<Vec2> = (0..50).map(|i| Vec2::new(i as f64, 0.0)).collect();
        let a = ahead(&line, Vec2::new(10.2, 3.0), 3, 4.0);
        assert_eq!(
            a,
            [
                Vec2::new(14.0, 0.0),
                Vec2::new(18.0, 0.0),
                Vec2::new(22.0, 0.0)
            ]
        );
        // Past the end the last vertex repeats.
        let b = ahead(&line, Vec2::new(47.0, 0.0), 2, 4.0);
        assert_eq!(b, [Vec2::new(49.0, 0.0), Vec2::new(49.0, 0.0)]);
    }
}
