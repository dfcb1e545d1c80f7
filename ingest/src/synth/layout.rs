//! The synthetic intersection's geometry in the world frame (metres): arms, lanes, stop
//! lines, and the routes vehicles drive (lane centre lines joined by smooth turns),
//! each an arc-length-sampled path with its curve speed limits.

use super::scenario::{ArmSpec, Scenario};
use urbanflow::geometry::{Vec2, left_normal, unit, wrap_angle};
use urbanflow::types::Maneuver;

/// Spacing of path samples, m.
pub const PATH_DS_M: f64 = 0.25;
/// Lateral acceleration drivers accept in curves, m/s².
const LAT_ACC_MPS2: f64 = 2.2;
/// Deceleration drivers use to reach a curve's speed, m/s².
const CURVE_DECEL_MPS2: f64 = 1.4;
/// Width of the crosswalk in front of each stop line, m.
pub const CROSSWALK_M: f64 = 3.0;

/// One arm, resolved into vectors.
#[derive(Debug, Clone)]
pub struct Arm {
    pub id: u32,
    pub spec: ArmSpec,
    /// Unit vector from the centre out along the arm.
    pub u: Vec2,
    /// Unit normal on the side of the entry lanes (the arm direction rotated +90°).
    pub n_in: Vec2,
    /// Distance from the centre to the stop line, m.
    pub r_stop: f64,
}

impl Arm {
    /// Point at distance `r` along the arm and `offset` towards the entry side.
    pub fn point(&self, r: f64, offset: f64) -> Vec2 {
        self.u * r + self.n_in * offset
    }
    /// Lateral offset of entry lane `lane` (1 = next to the centre line).
    pub fn in_lane_offset(&self, lane: u32) -> f64 {
        (lane as f64 - 0.5) * self.spec.lane_width_m
    }
    /// Lateral offset of exit lane `lane` (1 = next to the centre line).
    pub fn out_lane_offset(&self, lane: u32) -> f64 {
        -(lane as f64 - 0.5) * self.spec.lane_width_m
    }
    /// Width of the entry side, m.
    pub fn in_width(&self) -> f64 {
        self.spec.lanes_in as f64 * self.spec.lane_width_m
    }
    /// Width of the exit side, m.
    pub fn out_width(&self) -> f64 {
        self.spec.lanes_out as f64 * self.spec.lane_width_m
    }
    pub fn heading_rad(&self) -> f64 {
        self.u.y.atan2(self.u.x)
    }
}

/// A path sampled every [`PATH_DS_M`] metres of arc length.
#[derive(Debug, Clone)]
pub struct Path {
    pub pts: Vec<Vec2>,
    pub heading: Vec<f64>,
    pub curvature: Vec<f64>,
}

impl Path {
    /// Resamples a dense polyline to uniform arc length.
    pub fn from_polyline(poly: &[Vec2]) -> Path {
        let mut cum = vec![0.0];
        for w in poly.windows(2) {
            cum.push(cum.last().unwrap() + (w[1] - w[0]).norm());
        }
        let total = *cum.last().unwrap();
        let n = (total / PATH_DS_M).floor() as usize + 1;
        let mut pts = Vec::with_capacity(n);
        let mut k = 0;
        for i in 0..n {
            let s = i as f64 * PATH_DS_M;
            while k + 2 < cum.len() && cum[k + 1] < s {
                k += 1;
            }
            let seg = (cum[k + 1] - cum[k]).max(1e-12);
            let t = ((s - cum[k]) / seg).clamp(0.0, 1.0);
            pts.push(poly[k] + (poly[k + 1] - poly[k]) * t);
        }
        let heading: Vec<f64> = (0..pts.len())
            .map(|i| {
                let a = pts[i.saturating_sub(1)];
                let b = pts[(i + 1).min(pts.len() - 1)];
                (b.y - a.y).atan2(b.x - a.x)
            })
            .collect();
        let raw: Vec<f64> = (0..pts.len())
            .map(|i| {
                let a = heading[i.saturating_sub(2)];
                let b = heading[(i + 2).min(pts.len() - 1)];
                let span = ((i + 2).min(pts.len() - 1) - i.saturating_sub(2)) as f64 * PATH_DS_M;
                wrap_angle(b - a).abs() / span.max(PATH_DS_M)
            })
            .collect();
        Path {
            pts,
            heading,
            curvature: raw,
        }
    }

    pub fn length(&self) -> f64 {
        (self.pts.len() - 1) as f64 * PATH_DS_M
    }

    fn index(&self, s: f64) -> (usize, f64) {
        let x = (s / PATH_DS_M).clamp(0.0, (self.pts.len() - 1) as f64);
        let i = (x.floor() as usize).min(self.pts.len() - 2);
        (i, x - i as f64)
    }

    /// Position at arc length `s` (clamped to the path).
    pub fn pos(&self, s: f64) -> Vec2 {
        let (i, t) = self.index(s);
        self.pts[i] + (self.pts[i + 1] - self.pts[i]) * t
    }

    /// Tangent direction at `s`, radians CCW from +x.
    pub fn heading_at(&self, s: f64) -> f64 {
        let (i, t) = self.index(s);
        let a = self.heading[i];
        a + wrap_angle(self.heading[i + 1] - a) * t
    }

    /// The nearest sample to `p` within `[s_from, s_to]`, scanning every `step` samples
    /// and refining around the best: `(s, distance)`.
    pub fn project(&self, p: Vec2, s_from: f64, s_to: f64) -> (f64, f64) {
        let lo = (s_from.max(0.0) / PATH_DS_M) as usize;
        let hi = ((s_to / PATH_DS_M) as usize).min(self.pts.len() - 1);
        if lo > hi {
            return (s_from, f64::INFINITY);
        }
        let step = 4;
        let mut best = (lo, f64::INFINITY);
        let mut i = lo;
        while i <= hi {
            let d = (self.pts[i] - p).norm_squared();
            if d < best.1 {
                best = (i, d);
            }
            i += step;
        }
        let (a, b) = (best.0.saturating_sub(step).max(lo), (best.0 + step).min(hi));
        for j in a..=b {
            let d = (self.pts[j] - p).norm_squared();
            if d < best.1 {
                best = (j, d);
            }
        }
        (best.0 as f64 * PATH_DS_M, best.1.sqrt())
    }
}

/// Where a route runs from and to, and what it does.
#[derive(Debug, Clone)]
pub struct Route {
    pub entry_arm: usize,
    pub entry_lane: u32,
    pub exit_arm: usize,
    pub exit_lane: u32,
    pub maneuver: Maneuver,
    pub path: Path,
    /// Arc length of the stop line.
    pub s_stop: f64,
    /// Arc length where the route leaves the intersection box.
    pub s_exit: f64,
    /// Speed limit from curvature (with braking ahead of curves), per sample, m/s.
    pub v_curve: Vec<f64>,
    /// Free speed of the road at each sample, m/s.
    pub v_road: Vec<f64>,
}

impl Route {
    pub fn v_curve_at(&self, s: f64) -> f64 {
        let i = ((s / PATH_DS_M).round() as usize).min(self.v_curve.len() - 1);
        self.v_curve[i]
    }
    pub fn v_road_at(&self, s: f64) -> f64 {
        let i = ((s / PATH_DS_M).round() as usize).min(self.v_road.len() - 1);
        self.v_road[i]
    }
}

/// The whole intersection.
#[derive(Debug, Clone)]
pub struct Layout {
    pub arms: Vec<Arm>,
    pub routes: Vec<Route>,
    /// Distance from the centre at which vehicles appear and vanish, m.
    pub r_far: f64,
}

pub use urbanflow::labels::maneuver_between;

/// Whether two arms face each other across the intersection.
pub fn opposite_arms(a: &Arm, b: &Arm) -> bool {
    wrap_angle(a.heading_rad() - b.heading_rad()).abs() > 150f64.to_radians()
}

fn bezier(p0: Vec2, p1: Vec2, p2: Vec2, p3: Vec2, n: usize) -> Vec<Vec2> {
    (0..=n)
        .map(|i| {
            let t = i as f64 / n as f64;
            let m = 1.0 - t;
            p0 * (m * m * m) + p1 * (3.0 * m * m * t) + p2 * (3.0 * m * t * t) + p3 * (t * t * t)
        })
        .collect()
}

impl Layout {
    /// The site file of this layout (what a surveyor would write down): arms as
    /// sections 1, 2, … in the order of the scenario's arms.
    pub fn site(&self, sc: &Scenario, center_ref_px: Vec2) -> urbanflow::site::SiteModel {
        urbanflow::site::SiteModel {
            name: sc.name.to_string(),
            m_per_px: sc.m_per_px,
            center_ref_px: [center_ref_px.x, center_ref_px.y],
            arms: self
                .arms
                .iter()
                .map(|a| urbanflow::site::SiteArm {
                    id: a.id + 1,
                    heading_deg: a.spec.heading_deg,
                    stop_line_m: a.r_stop,
                    lanes_in: a.spec.lanes_in,
                    lanes_out: a.spec.lanes_out,
                    lane_width_m: a.spec.lane_width_m,
                    center_line_offset_m: 0.0,
                })
                .collect(),
            road_polygon_ref_px: None,
            notes: vec!["written by the synthetic generator: the true layout".into()],
        }
    }

    pub fn new(sc: &Scenario) -> Layout {
        let half_diag_m = 0.5 * (sc.width as f64).hypot(sc.height as f64) * sc.m_per_px;
        let r_far = half_diag_m + 35.0;
        let mut arms: Vec<Arm> = sc
            .arms
            .iter()
            .enumerate()
            .map(|(i, spec)| {
                let u = unit(spec.heading_deg.to_radians());
                Arm {
                    id: i as u32,
                    spec: spec.clone(),
                    u,
                    n_in: left_normal(u),
                    r_stop: 0.0,
                }
            })
            .collect();
        // The stop line sits clear of every crossing road plus its crosswalk.
        let half_widths: Vec<f64> = arms
            .iter()
            .map(|a| a.in_width().max(a.out_width()) + 0.5)
            .collect();
        for i in 0..arms.len() {
            let mut r: f64 = 6.0;
            for (j, hw) in half_widths.iter().enumerate() {
                if i == j {
                    continue;
                }
                let sin = wrap_angle(arms[i].heading_rad() - arms[j].heading_rad())
                    .sin()
                    .abs();
                if sin > 0.3 {
                    let cos = wrap_angle(arms[i].heading_rad() - arms[j].heading_rad())
                        .cos()
                        .abs();
                    r = r.max(hw / sin + half_widths[i] * cos / sin);
                }
            }
            arms[i].r_stop = r + CROSSWALK_M + 1.5;
        }
        let mut routes = Vec::new();
        for (a, entry) in arms.iter().enumerate() {
            for (b, exit) in arms.iter().enumerate() {
                if a == b {
                    continue;
                }
                let m = maneuver_between(entry.heading_rad(), exit.heading_rad());
                let lanes: Vec<(u32, u32)> = match m {
                    Maneuver::TurningLeft => vec![(1, 1)],
                    Maneuver::TurningRight => vec![(entry.spec.lanes_in, exit.spec.lanes_out)],
                    Maneuver::GoingStraight => {
                        let bay = entry.spec.left_bay as u32;
                        (1 + bay..=entry.spec.lanes_in)
                            .map(|l| (l, (l - bay).min(exit.spec.lanes_out)))
                            .collect()
                    }
                    Maneuver::UTurn => vec![],
                };
                for (lin, lout) in lanes {
                    routes.push(Self::route(sc, &arms, a, lin, b, lout, m, r_far));
                }
            }
        }
        Layout {
            arms,
            routes,
            r_far,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn route(
        sc: &Scenario,
        arms: &[Arm],
        a: usize,
        lin: u32,
        b: usize,
        lout: u32,
        m: Maneuver,
        r_far: f64,
    ) -> Route {
        let (ea, xa) = (&arms[a], &arms[b]);
        let off_in = ea.in_lane_offset(lin);
        let off_out = xa.out_lane_offset(lout);
        let start = ea.point(r_far, off_in);
        let stop = ea.point(ea.r_stop, off_in);
        let exit = xa.point(xa.r_stop, off_out);
        let end = xa.point(r_far, off_out);
        let chord = (exit - stop).norm();
        let k = if m == Maneuver::GoingStraight {
            0.35
        } else {
            0.5
        };
        let c1 = stop - ea.u * (chord * k);
        let c2 = exit - xa.u * (chord * k);
        let mut poly = vec![start];
        poly.extend(bezier(stop, c1, c2, exit, 200));
        poly.push(end);
        let path = Path::from_polyline(&poly);
        let s_stop = r_far - ea.r_stop;
        let s_exit = path.length() - (r_far - xa.r_stop);
        let n = path.pts.len();
        let v_road: Vec<f64> = (0..n)
            .map(|i| {
                if (i as f64 * PATH_DS_M) < s_stop {
                    ea.spec.speed_mps
                } else {
                    xa.spec.speed_mps
                }
            })
            .collect();
        let mut v_curve: Vec<f64> = path
            .curvature
            .iter()
            .map(|k| {
                if *k > 1e-4 {
                    (LAT_ACC_MPS2 / k).sqrt()
                } else {
                    40.0
                }
            })
            .collect();
        for i in (0..n - 1).rev() {
            let reach = (v_curve[i + 1].powi(2) + 2.0 * CURVE_DECEL_MPS2 * PATH_DS_M).sqrt();
            v_curve[i] = v_curve[i].min(reach);
        }
        let _ = sc;
        Route {
            entry_arm: a,
            entry_lane: lin,
            exit_arm: b,
            exit_lane: lout,
            maneuver: m,
            path,
            s_stop,
            s_exit,
            v_curve,
            v_road,
        }
    }

    /// Routes entering from `arm`.
    pub fn routes_from(&self, arm: usize) -> impl Iterator<Item = (usize, &Route)> {
        self.routes
            .iter()
            .enumerate()
            .filter(move |(_, r)| r.entry_arm == arm)
    }
}

/// Where two routes first meet: the crossing of their paths, or for merging paths the
/// first point where they come within a few decimetres. Returns (s on a, s on b, point).
pub fn conflict_point(a: &Route, b: &Route) -> Option<(f64, f64, Vec2)> {
    let (pa, pb) = (&a.path, &b.path);
    let lo_a = ((a.s_stop - 2.0) / PATH_DS_M) as usize;
    let hi_a = (((a.s_exit + 25.0) / PATH_DS_M) as usize).min(pa.pts.len() - 1);
    let lo_b = ((b.s_stop - 2.0) / PATH_DS_M) as usize;
    let hi_b = (((b.s_exit + 25.0) / PATH_DS_M) as usize).min(pb.pts.len() - 1);
    for i in lo_a..hi_a {
        let (p, q) = (pa.pts[i], pa.pts[i + 1]);
        for j in lo_b..hi_b {
            let (r, t) = (pb.pts[j], pb.pts[j + 1]);
            let d1 = q - p;
            let d2 = t - r;
            let den = d1.perp(&d2);
            if den.abs() < 1e-12 {
                continue;
            }
            let w = r - p;
            let u = w.perp(&d2) / den;
            let v = w.perp(&d1) / den;
            if (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v) {
                let s_a = (i as f64 + u) * PATH_DS_M;
                let s_b = (j as f64 + v) * PATH_DS_M;
                return Some((s_a, s_b, p + d1 * u));
            }
            if (p - r).norm() < 0.3 {
                return Some((i as f64 * PATH_DS_M, j as f64 * PATH_DS_M, p));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_way_has_all_movements() {
        let l = Layout::new(&Scenario::four_way());
        for arm in 0..4 {
            let ms: Vec<Maneuver> = l.routes_from(arm).map(|(_, r)| r.maneuver).collect();
            assert!(ms.contains(&Maneuver::GoingStraight));
            assert!(ms.contains(&Maneuver::TurningLeft));
            assert!(ms.contains(&Maneuver::TurningRight));
        }
    }

    #[test]
    fn routes_are_smooth_and_start_in_their_lane() {
        let l = Layout::new(&Scenario::four_way());
        for r in &l.routes {
            let p = &r.path;
            for w in p.pts.windows(2) {
                assert!(((w[1] - w[0]).norm() - PATH_DS_M).abs() < 0.02);
            }
            for i in 1..p.heading.len() {
                let d = wrap_angle(p.heading[i] - p.heading[i - 1]).abs();
                assert!(
                    d < 0.08,
                    "kink of {d:.3} rad in {:?} route from arm {} at s={:.1} (stop {:.1}, exit {:.1})",
                    r.maneuver,
                    r.entry_arm,
                    i as f64 * PATH_DS_M,
                    r.s_stop,
                    r.s_exit
                );
            }
            let arm = &l.arms[r.entry_arm];
            let start = p.pos(0.0);
            let lateral = (start - arm.u * start.dot(&arm.u)).dot(&arm.n_in);
            assert!((lateral - arm.in_lane_offset(r.entry_lane)).abs() < 1e-6);
            assert!(
                r.v_curve.iter().all(|v| *v > 2.0),
                "curves must be drivable"
            );
        }
    }

    #[test]
    fn left_turn_crosses_opposing_through_traffic() {
        let l = Layout::new(&Scenario::four_way());
        let tl = l
            .routes
            .iter()
            .find(|r| r.entry_arm == 0 && r.maneuver == Maneuver::TurningLeft)
            .unwrap();
        let gs = l
            .routes
            .iter()
            .find(|r| r.entry_arm == 2 && r.maneuver == Maneuver::GoingStraight)
            .unwrap();
        let (sa, sb, p) = conflict_point(tl, gs).expect("paths cross");
        assert!(sa > tl.s_stop && sb > gs.s_stop);
        assert!(p.norm() < 20.0, "inside the intersection: {p:?}");
        assert!((tl.path.pos(sa) - p).norm() < 0.3 && (gs.path.pos(sb) - p).norm() < 0.3);
    }
}
