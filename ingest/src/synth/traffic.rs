//! The traffic microsimulation: vehicles arrive on each approach, follow their route
//! with the Intelligent Driver Model, stop at red, and turn left permissively — yielding
//! to opposing through and right-turning traffic unless the gap is long enough.

use super::layout::{Layout, conflict_point, opposite_arms};
use super::scenario::Scenario;
use super::signal::{Aspect, SignalPlan};
use urbanflow::geometry::{Vec2, left_normal, unit, wrap_angle};
use urbanflow::rng::SimRng;
use urbanflow::types::{Maneuver, VehicleClass};

/// How far ahead drivers look for leaders, m.
const LOOKAHEAD_M: f64 = 70.0;
/// IDM acceleration exponent.
const IDM_DELTA: i32 = 4;
/// Minimum standstill gap to a stop line, m.
const STOP_LINE_GAP_M: f64 = 1.0;
/// The acceleration a left-turner assumes opposing vehicles may use, m/s².
const ASSUMED_ACC_MPS2: f64 = 1.0;
/// How long a left-turner expects a standing opposing driver to take to start, s.
const STARTUP_REACTION_S: f64 = 1.5;
/// Comfortable deceleration used to decide whether to stop at yellow, m/s².
const YELLOW_DECEL_MPS2: f64 = 3.0;

/// A driver's character.
#[derive(Debug, Clone)]
pub struct Driver {
    /// Multiplier on the road's free speed.
    pub speed_factor: f64,
    /// Desired time headway, s.
    pub headway_s: f64,
    pub max_acc_mps2: f64,
    pub comfort_dec_mps2: f64,
    pub min_gap_m: f64,
    /// Shortest gap in opposing traffic this driver accepts for a left turn, s.
    pub critical_gap_s: f64,
    /// Constant offset from the lane centre, m (positive to the left).
    pub lane_bias_m: f64,
    /// Amplitude and period of a slow weave inside the lane.
    pub weave_m: f64,
    pub weave_period_s: f64,
    pub weave_phase: f64,
}

/// What a vehicle looks like and how big it is.
#[derive(Debug, Clone)]
pub struct Body {
    pub class: VehicleClass,
    pub length_m: f64,
    pub width_m: f64,
    /// BGR body colour.
    pub color: [u8; 3],
    /// Index of a colour/roof style, for variety in rendering.
    pub style: u32,
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    pub id: i64,
    pub route: usize,
    pub s: f64,
    pub v: f64,
    pub acc: f64,
    pub body: Body,
    pub driver: Driver,
    /// A left-turner that has decided to go (it no longer yields).
    pub committed: bool,
    /// When the front crossed the stop line: the order of priority inside the box.
    pub entered_t: Option<f64>,
    pub spawn_t: f64,
}

/// The state of one vehicle at one instant, in world coordinates.
#[derive(Debug, Clone)]
pub struct VehicleState {
    pub id: i64,
    pub pos: Vec2,
    pub heading_rad: f64,
    pub speed_mps: f64,
    pub s: f64,
    pub route: usize,
}

/// How vehicles share the intersection box: where every pair of routes from different
/// arms meets, which of those are a left turn against opposing traffic (decided by gap
/// acceptance), and where each left-turner waits for its gap.
#[derive(Debug, Clone, Default)]
struct YieldRules {
    /// (route x, route y) -> (arc length of the meeting point on x, on y), both orders.
    conflicts: std::collections::HashMap<(usize, usize), (f64, f64)>,
    /// (left-turn route, opposing through or right-turn route).
    permissive: std::collections::HashSet<(usize, usize)>,
    /// Per left-turn route: the arc length its front waits at.
    wait_s: Vec<f64>,
}

impl YieldRules {
    fn conflict(&self, x: usize, y: usize) -> Option<(f64, f64)> {
        self.conflicts.get(&(x, y)).copied()
    }
    fn is_permissive(&self, left: usize, other: usize) -> bool {
        self.permissive.contains(&(left, other))
    }
}

pub struct Simulation<'a> {
    pub layout: &'a Layout,
    pub sc: &'a Scenario,
    signal: SignalPlan,
    rng: SimRng,
    pub vehicles: Vec<Vehicle>,
    next_id: i64,
    /// Next arrival time per (arm, entry) stream.
    next_arrival: Vec<f64>,
    /// Vehicles that arrived but could not enter yet, per arm: (route, arrival time).
    pending: Vec<Vec<(usize, f64)>>,
    yields: YieldRules,
    pub t: f64,
    pub dt: f64,
}

const CLASS_WEIGHTS: [(VehicleClass, f64); 4] = [
    (VehicleClass::Car, 0.74),
    (VehicleClass::Van, 0.14),
    (VehicleClass::Truck, 0.07),
    (VehicleClass::Bus, 0.05),
];

/// Body colours (BGR) with their shares: white, black, greys and silver dominate real
/// traffic, which is what makes dark cars hard to see on asphalt.
const COLORS: [([u8; 3], f64); 12] = [
    ([236, 238, 240], 0.22),
    ([28, 28, 32], 0.17),
    ([58, 60, 64], 0.08),
    ([118, 120, 124], 0.10),
    ([176, 178, 182], 0.11),
    ([120, 62, 28], 0.07),
    ([40, 40, 168], 0.07),
    ([30, 30, 96], 0.04),
    ([60, 110, 60], 0.03),
    ([150, 190, 205], 0.04),
    ([40, 190, 230], 0.03),
    ([80, 50, 40], 0.04),
];

fn draw_body(rng: &mut SimRng) -> Body {
    let class = CLASS_WEIGHTS[rng.weighted(&CLASS_WEIGHTS.map(|c| c.1))].0;
    let (length_m, width_m) = match class {
        VehicleClass::Car => (
            rng.gauss(4.6, 0.3).clamp(3.7, 5.3),
            rng.gauss(1.84, 0.07).clamp(1.65, 2.0),
        ),
        VehicleClass::Van => (rng.uniform(5.0, 6.0), rng.uniform(1.95, 2.1)),
        VehicleClass::Truck => (rng.uniform(7.5, 10.5), rng.uniform(2.4, 2.55)),
        VehicleClass::Bus => (rng.uniform(11.5, 12.5), 2.55),
        VehicleClass::Motorcycle => (2.1, 0.8),
    };
    let mut color = COLORS[rng.weighted(&COLORS.map(|c| c.1))].0;
    if matches!(class, VehicleClass::Truck | VehicleClass::Bus) && rng.chance(0.6) {
        color = [228, 230, 232];
    }
    // Small per-vehicle variation so no two cars share an exact shade.
    for c in &mut color {
        *c = (*c as f64 + rng.gauss(0.0, 5.0)).clamp(5.0, 250.0) as u8;
    }
    Body {
        class,
        length_m,
        width_m,
        color,
        style: rng.below(4) as u32,
    }
}

fn draw_driver(rng: &mut SimRng, class: VehicleClass) -> Driver {
    let heavy = matches!(class, VehicleClass::Truck | VehicleClass::Bus);
    Driver {
        speed_factor: rng.gauss(1.0, 0.08).clamp(0.8, 1.2) * if heavy { 0.9 } else { 1.0 },
        headway_s: rng.uniform(1.1, 1.7),
        max_acc_mps2: if heavy {
            rng.uniform(0.8, 1.2)
        } else {
            rng.uniform(1.4, 2.2)
        },
        comfort_dec_mps2: rng.uniform(1.8, 2.6),
        min_gap_m: rng.uniform(1.8, 2.8),
        critical_gap_s: rng.uniform(2.8, 4.5),
        lane_bias_m: rng.gauss(0.0, 0.12).clamp(-0.35, 0.35),
        weave_m: rng.uniform(0.0, 0.12),
        weave_period_s: rng.uniform(6.0, 14.0),
        weave_phase: rng.uniform(0.0, std::f64::consts::TAU),
    }
}

impl<'a> Simulation<'a> {
    /// A simulation starting at `t0` (negative: warm-up before frame 0) with empty roads.
    pub fn new(layout: &'a Layout, sc: &'a Scenario, seed: u64, t0: f64) -> Self {
        let rng = SimRng::new(seed).fork(0x7261_6666);
        let mut sim = Simulation {
            layout,
            sc,
            signal: SignalPlan::new(sc),
            rng,
            vehicles: Vec::new(),
            next_id: 1,
            next_arrival: vec![t0; layout.arms.len()],
            pending: vec![Vec::new(); layout.arms.len()],
            yields: YieldRules::default(),
            t: t0,
            dt: 1.0 / sc.fps,
        };
        for arm in 0..layout.arms.len() {
            let gap = sim.arrival_gap(arm);
            sim.next_arrival[arm] = t0 + sim.rng.uniform(0.0, gap);
        }
        sim.yields = sim.build_yield_rules();
        sim
    }

    pub fn signal(&self) -> &SignalPlan {
        &self.signal
    }

    fn arrival_gap(&mut self, arm: usize) -> f64 {
        let spec = &self.layout.arms[arm].spec;
        let rate = spec.flow_vph / 3600.0;
        // Shifted exponential: a minimum headway of 1.2 s between arrivals.
        1.2 + self.rng.exponential((1.0 / rate - 1.2).max(0.3))
    }

    fn build_yield_rules(&self) -> YieldRules {
        let routes = &self.layout.routes;
        let mut rules = YieldRules {
            wait_s: vec![0.0; routes.len()],
            ..Default::default()
        };
        for (i, r) in routes.iter().enumerate() {
            let mut first_permissive = f64::INFINITY;
            for (j, o) in routes.iter().enumerate() {
                if o.entry_arm == r.entry_arm {
                    continue;
                }
                let Some((s_r, s_o, _)) = conflict_point(r, o) else {
                    continue;
                };
                rules.conflicts.insert((i, j), (s_r, s_o));
                let opp = opposite_arms(
                    &self.layout.arms[r.entry_arm],
                    &self.layout.arms[o.entry_arm],
                );
                if r.maneuver == Maneuver::TurningLeft
                    && opp
                    && matches!(o.maneuver, Maneuver::GoingStraight | Maneuver::TurningRight)
                {
                    rules.permissive.insert((i, j));
                    first_permissive = first_permissive.min(s_r);
                }
            }
            // Wait with the front short of the first conflict, inside the box.
            rules.wait_s[i] = if first_permissive.is_finite() {
                (first_permissive - 4.5).max(r.s_stop + 1.0)
            } else {
                r.s_stop
            };
        }
        rules
    }

    fn choose_route(&mut self, arm: usize) -> usize {
        let options: Vec<(usize, Maneuver, u32)> = self
            .layout
            .routes_from(arm)
            .map(|(i, r)| (i, r.maneuver, r.entry_lane))
            .collect();
        let shares = self.sc.turn_shares;
        let weights: Vec<f64> = options
            .iter()
            .map(|(_, m, _)| {
                let share = match m {
                    Maneuver::GoingStraight => shares[0],
                    Maneuver::TurningLeft => shares[1],
                    Maneuver::TurningRight => shares[2],
                    Maneuver::UTurn => 0.0,
                };
                let n_same = options.iter().filter(|o| o.1 == *m).count() as f64;
                share / n_same
            })
            .collect();
        options[self.rng.weighted(&weights)].0
    }

    /// Room at the start of `route` for a vehicle of `length`: the free speed it may enter at.
    fn entry_speed(&self, route: usize, length: f64) -> Option<f64> {
        let r = &self.layout.routes[route];
        let start = r.path.pos(0.0);
        let mut nearest = f64::INFINITY;
        let mut v_lead = 0.0;
        for v in &self.vehicles {
            let o = &self.layout.routes[v.route];
            if o.entry_arm != r.entry_arm || o.entry_lane != r.entry_lane {
                continue;
            }
            let d = (o.path.pos(v.s) - start).norm() - (v.body.length_m + length) / 2.0;
            if d < nearest {
                nearest = d;
                v_lead = v.v;
            }
        }
        let v_free = r.v_road_at(0.0);
        if nearest < 6.0 {
            None
        } else if nearest > 60.0 {
            Some(v_free)
        } else {
            Some(v_lead.min(v_free))
        }
    }

    fn spawn(&mut self) {
        for arm in 0..self.layout.arms.len() {
            while self.next_arrival[arm] <= self.t {
                let route = self.choose_route(arm);
                let at = self.next_arrival[arm];
                self.pending[arm].push((route, at));
                self.next_arrival[arm] += self.arrival_gap(arm);
            }
            let mut keep = Vec::new();
            let pending = std::mem::take(&mut self.pending[arm]);
            for (route, at) in pending {
                let mut body_rng =
                    SimRng::new(self.next_id as u64 ^ 0xB0D7).fork(self.rng.next_u64());
                let body = draw_body(&mut body_rng);
                match self.entry_speed(route, body.length_m) {
                    Some(v) => {
                        let driver = draw_driver(&mut body_rng, body.class);
                        let v = v * driver.speed_factor.min(1.0);
                        self.vehicles.push(Vehicle {
                            id: self.next_id,
                            route,
                            s: 0.0,
                            v,
                            acc: 0.0,
                            body,
                            driver,
                            committed: false,
                            entered_t: None,
                            spawn_t: at,
                        });
                        self.next_id += 1;
                    }
                    None => keep.push((route, at)),
                }
            }
            self.pending[arm] = keep;
        }
    }

    /// Whether a left-turner may go now: no opposing vehicle in the conflict area, and
    /// every approaching one further away than the driver's critical gap.
    fn gap_acceptable(&self, me: &Vehicle) -> bool {
        self.gap_blocker(me).is_none()
    }

    /// The opposing vehicle that makes the gap too short for `me`, if any.
    fn gap_blocker(&self, me: &Vehicle) -> Option<&Vehicle> {
        for other in &self.vehicles {
            if !self.yields.is_permissive(me.route, other.route) {
                continue;
            }
            let Some((_, s_o)) = self.yields.conflict(me.route, other.route) else {
                continue;
            };
            let o_route = &self.layout.routes[other.route];
            let rear = other.s - other.body.length_m / 2.0;
            if rear > s_o + 1.0 {
                continue; // already through the conflict
            }
            let front = other.s + other.body.length_m / 2.0;
            let aspect = self
                .signal
                .aspect(self.layout.arms[o_route.entry_arm].spec.phase, self.t);
            if front < o_route.s_stop && aspect != Aspect::Green && other.v < 4.0 {
                continue; // held by its yellow or red light
            }
            if other.v < 1.0 && self.queued_behind_standing(other) {
                continue; // stuck behind a standing vehicle (often a left-turner)
            }
            if front >= s_o - 1.0 {
                return Some(other); // in the conflict area now
            }
            // How soon it could be there if it sped up to its road's speed as drivers
            // expect others to; a standing driver also needs a moment to start.
            let d = s_o - 1.0 - front;
            let v_max = o_route.v_road_at(other.s).max(other.v);
            let t_acc = (v_max - other.v) / ASSUMED_ACC_MPS2;
            let d_acc = other.v * t_acc + 0.5 * ASSUMED_ACC_MPS2 * t_acc * t_acc;
            let mut time_to_conflict = if d <= d_acc {
                (-other.v + (other.v * other.v + 2.0 * ASSUMED_ACC_MPS2 * d).sqrt())
                    / ASSUMED_ACC_MPS2
            } else {
                t_acc + (d - d_acc) / v_max.max(0.1)
            };
            if other.v < 0.5 {
                time_to_conflict += STARTUP_REACTION_S;
            }
            if time_to_conflict < me.driver.critical_gap_s {
                return Some(other);
            }
        }
        None
    }

    /// Whether `me` must let `other` through the point where their routes meet. In order:
    /// nobody drives into a vehicle that is on the point now; nobody waits for a vehicle
    /// that stands well short of it (so waiting never forms a cycle); opposing traffic
    /// lets a left-turner that accepted its gap go, and a waiting left-turner claims
    /// nothing beyond its wait point; otherwise vehicles in the box go in the order they
    /// entered it, and anyone in the box before anyone still outside.
    fn must_yield(&self, me: &Vehicle, other: &Vehicle) -> bool {
        let Some((s_mine, s_theirs)) = self.yields.conflict(me.route, other.route) else {
            return false;
        };
        let (half_me, half_other) = (me.body.length_m / 2.0, other.body.length_m / 2.0);
        let occupies =
            |v: &Vehicle, half: f64, s_c: f64| v.s + half + 1.0 > s_c && v.s - half - 1.0 < s_c;
        let other_on_it = occupies(other, half_other, s_theirs);
        let me_on_it = occupies(me, half_me, s_mine);
        if me_on_it {
            return false; // whoever is on the point clears it
        }
        if other_on_it {
            return true;
        }
        if !other_on_it && other.v < 0.5 && s_theirs - (other.s + half_other) > 2.0 {
            return false;
        }
        if other.committed
            && self.yields.is_permissive(other.route, me.route)
            && me.entered_t.is_none()
        {
            return true;
        }
        if self.yields.is_permissive(me.route, other.route) && !me.committed {
            return false; // my wait point and gap decision hold me already
        }
        let other_waiting_left =
            self.layout.routes[other.route].maneuver == Maneuver::TurningLeft && !other.committed;
        if other_waiting_left && s_theirs > self.yields.wait_s[other.route] + 1.0 {
            return false;
        }
        match (me.entered_t, other.entered_t) {
            (_, None) => false,
            (None, Some(_)) => true,
            (Some(a), Some(b)) => (b, other.id) < (a, me.id),
        }
    }

    /// Whether a standing vehicle of the same entry lane is just ahead of `v`.
    fn queued_behind_standing(&self, v: &Vehicle) -> bool {
        let r = &self.layout.routes[v.route];
        self.vehicles.iter().any(|k| {
            let rk = &self.layout.routes[k.route];
            k.id != v.id
                && rk.entry_arm == r.entry_arm
                && rk.entry_lane == r.entry_lane
                && k.s > v.s
                && k.s - v.s < (k.body.length_m + v.body.length_m) / 2.0 + 8.0
                && k.v < 0.5
        })
    }

    /// Obstacles ahead of vehicle `i` as (gap m, obstacle speed along my path m/s, min gap
    /// m, the other vehicle's index when the obstacle is a vehicle).
    fn obstacles(&self, i: usize) -> Vec<(f64, f64, f64, Option<usize>)> {
        let me = &self.vehicles[i];
        let route = &self.layout.routes[me.route];
        let my_pos = route.path.pos(me.s);
        let my_heading = route.path.heading_at(me.s);
        let half_len = me.body.length_m / 2.0;
        let mut out = Vec::new();

        for (j, other) in self.vehicles.iter().enumerate() {
            if j == i {
                continue;
            }
            if let Some((s_mine, s_theirs)) = self.yields.conflict(me.route, other.route) {
                // Vehicles whose routes meet in the box share the meeting point by priority,
                // not by car-following (which would deadlock two vehicles nosing into each
                // other's way). Once both are through it (a merge), they follow as usual.
                let i_cleared = me.s - half_len > s_mine;
                let j_cleared = other.s - other.body.length_m / 2.0 > s_theirs;
                if !(i_cleared || j_cleared) {
                    if self.must_yield(me, other) {
                        let gap = s_mine - other.body.width_m / 2.0 - 1.2 - (me.s + half_len);
                        out.push((gap.max(0.1), 0.0, 0.5, None));
                    }
                    continue;
                }
            }
            let o_route = &self.layout.routes[other.route];
            let o_pos = o_route.path.pos(other.s);
            let rel = o_pos - my_pos;
            if rel.norm() > LOOKAHEAD_M + 15.0 || rel.dot(&unit(my_heading)) < -2.0 {
                continue;
            }
            let (s_proj, lateral) = route.path.project(o_pos, me.s, me.s + LOOKAHEAD_M);
            if s_proj <= me.s + 0.05 {
                continue;
            }
            let dtheta =
                wrap_angle(o_route.path.heading_at(other.s) - route.path.heading_at(s_proj));
            let (sin, cos) = (dtheta.sin().abs(), dtheta.cos().abs());
            let across = other.body.length_m / 2.0 * sin + other.body.width_m / 2.0 * cos;
            if lateral > me.body.width_m / 2.0 + across + 0.25 {
                continue;
            }
            let along = other.body.length_m / 2.0 * cos + other.body.width_m / 2.0 * sin;
            let gap = s_proj - me.s - half_len - along;
            let v_along = other.v * dtheta.cos();
            out.push((gap, v_along.max(0.0), me.driver.min_gap_m, Some(j)));
        }

        let front = me.s + half_len;
        if front < route.s_stop + 0.5 {
            let aspect = self
                .signal
                .aspect(self.layout.arms[route.entry_arm].spec.phase, self.t);
            let gap = route.s_stop - front;
            let must_stop = match aspect {
                Aspect::Green => false,
                Aspect::Red => true,
                Aspect::Yellow => gap > me.v * me.v / (2.0 * YELLOW_DECEL_MPS2),
            };
            if must_stop && gap > -0.5 {
                out.push((gap, 0.0, STOP_LINE_GAP_M, None));
            }
        }
        if route.maneuver == Maneuver::TurningLeft && !me.committed {
            out.push((self.yields.wait_s[me.route] - front, 0.0, 0.3, None));
        }
        out
    }

    fn idm(&self, me: &Vehicle, v_des: f64, obstacles: &[(f64, f64, f64, Option<usize>)]) -> f64 {
        let d = &me.driver;
        let free = d.max_acc_mps2 * (1.0 - (me.v / v_des.max(0.1)).powi(IDM_DELTA));
        let mut acc = free;
        for &(gap, v_obs, s0, _) in obstacles {
            let dv = me.v - v_obs;
            let s_star = s0
                + (me.v * d.headway_s
                    + me.v * dv / (2.0 * (d.max_acc_mps2 * d.comfort_dec_mps2).sqrt()))
                .max(0.0);
            let a = d.max_acc_mps2
                * (1.0 - (me.v / v_des.max(0.1)).powi(IDM_DELTA) - (s_star / gap.max(0.1)).powi(2));
            acc = acc.min(a);
        }
        acc.clamp(-9.0, d.max_acc_mps2)
    }

    /// Advances the world by one time step.
    pub fn step(&mut self) {
        self.spawn();
        // Left-turners decide before anyone moves, on the same snapshot.
        let decisions: Vec<bool> = (0..self.vehicles.len())
            .map(|i| {
                let me = &self.vehicles[i];
                let r = &self.layout.routes[me.route];
                if r.maneuver != Maneuver::TurningLeft || me.committed {
                    return me.committed;
                }
                let wait = self.yields.wait_s[me.route];
                let front = me.s + me.body.length_m / 2.0;
                let passed_stop_or_green = front >= r.s_stop
                    || self
                        .signal
                        .aspect(self.layout.arms[r.entry_arm].spec.phase, self.t)
                        == Aspect::Green;
                front > wait - 8.0 && passed_stop_or_green && self.gap_acceptable(me)
            })
            .collect();
        for (v, d) in self.vehicles.iter_mut().zip(&decisions) {
            v.committed = *d;
        }
        let mut obstacles: Vec<_> = (0..self.vehicles.len())
            .map(|i| self.obstacles(i))
            .collect();
        // Two vehicles in each other's way (crossing paths in the box) would wait for each
        // other forever: the one that arrived first goes.
        let sees = |obs: &Vec<(f64, f64, f64, Option<usize>)>, j: usize| {
            obs.iter().any(|o| o.3 == Some(j))
        };
        let mutual: Vec<(usize, usize)> = (0..obstacles.len())
            .flat_map(|i| obstacles[i].iter().filter_map(move |o| o.3.map(|j| (i, j))))
            .filter(|&(i, j)| self.vehicles[i].id < self.vehicles[j].id && sees(&obstacles[j], i))
            .collect();
        for (i, j) in mutual {
            obstacles[i].retain(|o| o.3 != Some(j));
        }
        let accs: Vec<f64> = (0..self.vehicles.len())
            .map(|i| {
                let me = &self.vehicles[i];
                let r = &self.layout.routes[me.route];
                let v_des = (r.v_road_at(me.s) * me.driver.speed_factor)
                    .min(r.v_curve_at(me.s + me.body.length_m / 2.0));
                self.idm(me, v_des, &obstacles[i])
            })
            .collect();
        let dt = self.dt;
        for (v, a) in self.vehicles.iter_mut().zip(accs) {
            let v_new = v.v + a * dt;
            if v_new < 0.0 {
                v.s += if a < 0.0 { -v.v * v.v / (2.0 * a) } else { 0.0 };
                v.v = 0.0;
            } else {
                v.s += v.v * dt + 0.5 * a * dt * dt;
                v.v = v_new;
            }
            v.acc = a;
            let r = &self.layout.routes[v.route];
            if v.entered_t.is_none() && v.s + v.body.length_m / 2.0 >= r.s_stop {
                v.entered_t = Some(self.t);
            }
        }
        let layout = self.layout;
        self.vehicles
            .retain(|v| v.s < layout.routes[v.route].path.length() - 0.5);
        self.t += dt;
    }

    /// Where vehicle `v` is at arc length `s` of its route: the lane centre plus its
    /// driver's offset. The weave is a function of distance travelled, so a standing
    /// vehicle stands still.
    fn pos_at(&self, v: &Vehicle, s: f64) -> Vec2 {
        let r = &self.layout.routes[v.route];
        let d = &v.driver;
        let phase = std::f64::consts::TAU * s / (13.9 * d.weave_period_s) + d.weave_phase;
        let offset = d.lane_bias_m + d.weave_m * phase.sin();
        r.path.pos(s) + left_normal(unit(r.path.heading_at(s))) * offset
    }

    /// The world-frame state of vehicle `v` now; heading and speed follow the motion of
    /// its centre point exactly (a symmetric difference along the route).
    pub fn state_of(&self, v: &Vehicle) -> VehicleState {
        const H: f64 = 0.1;
        let pos = self.pos_at(v, v.s);
        let len = self.layout.routes[v.route].path.length();
        let (lo, hi) = ((v.s - H).max(0.0), (v.s + H).min(len));
        let ahead = self.pos_at(v, hi) - self.pos_at(v, lo);
        VehicleState {
            id: v.id,
            pos,
            heading_rad: ahead.y.atan2(ahead.x),
            speed_mps: v.v * ahead.norm() / (hi - lo).max(1e-9),
            s: v.s,
            route: v.route,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `seconds` after a warm-up; calls `each` after every step.
    fn run(sc: &Scenario, seed: u64, seconds: f64, mut each: impl FnMut(&Simulation<'_>)) {
        let layout = Layout::new(sc);
        let mut sim = Simulation::new(&layout, sc, seed, -WARMUP_FOR_TESTS_S);
        let steps = ((WARMUP_FOR_TESTS_S + seconds) * sc.fps) as usize;
        for _ in 0..steps {
            sim.step();
            each(&sim);
        }
    }

    const WARMUP_FOR_TESTS_S: f64 = 90.0;

    #[test]
    fn traffic_flows_through_every_movement() {
        let sc = Scenario::four_way();
        let mut done: std::collections::BTreeMap<(usize, Maneuver), usize> = Default::default();
        let mut alive: std::collections::BTreeMap<i64, usize> = Default::default();
        run(&sc, 11, 300.0, |sim| {
            let now: std::collections::BTreeMap<i64, usize> =
                sim.vehicles.iter().map(|v| (v.id, v.route)).collect();
            for (id, route) in &alive {
                if !now.contains_key(id) {
                    let r = &sim.layout.routes[*route];
                    *done.entry((r.entry_arm, r.maneuver)).or_default() += 1;
                }
            }
            alive = now;
        });
        // Over seven cycles every approach discharges through, left and right.
        for arm in 0..4 {
            for m in [
                Maneuver::GoingStraight,
                Maneuver::TurningLeft,
                Maneuver::TurningRight,
            ] {
                assert!(
                    done.get(&(arm, m)).copied().unwrap_or(0) >= 1,
                    "no {m:?} from arm {arm}: {done:?}"
                );
            }
        }
        // Gridlock would let a few dozen through; a working junction passes most of the
        // demand that had time to arrive (the first ~30 s fill the empty roads).
        let total: usize = done.values().sum();
        let demand_vph: f64 = sc.arms.iter().map(|a| a.flow_vph).sum();
        let expected = demand_vph * (WARMUP_FOR_TESTS_S + 300.0 - 30.0) / 3600.0;
        assert!(
            total as f64 > 0.8 * expected,
            "only {total} of about {expected:.0} vehicles got through: {done:?}"
        );
    }

    #[test]
    fn nobody_runs_a_red_light() {
        let sc = Scenario::four_way();
        let mut was_before: std::collections::BTreeMap<i64, bool> = Default::default();
        run(&sc, 5, 60.0, |sim| {
            for v in &sim.vehicles {
                let r = &sim.layout.routes[v.route];
                let before = v.s + v.body.length_m / 2.0 < r.s_stop;
                let crossed = was_before.insert(v.id, before) == Some(true) && !before;
                if crossed {
                    let aspect = sim
                        .signal()
                        .aspect(sim.layout.arms[r.entry_arm].spec.phase, sim.t - sim.dt);
                    assert_ne!(
                        aspect,
                        Aspect::Red,
                        "vehicle {} crossed its stop line at red",
                        v.id
                    );
                }
            }
        });
    }

    #[test]
    fn vehicles_never_overlap() {
        let sc = Scenario::four_way();
        run(&sc, 3, 40.0, |sim| {
            let boxes: Vec<(i64, [Vec2; 4])> = sim
                .vehicles
                .iter()
                .map(|v| {
                    let st = sim.state_of(v);
                    // Shrunk a little: bumpers may touch in a standing queue.
                    (
                        v.id,
                        urbanflow::geometry::box_corners(
                            st.pos,
                            st.heading_rad,
                            v.body.length_m - 0.4,
                            v.body.width_m - 0.2,
                        ),
                    )
                })
                .collect();
            for (i, (a, pa)) in boxes.iter().enumerate() {
                for (b, pb) in &boxes[i + 1..] {
                    if (pa[0] - pb[0]).norm() < 20.0 {
                        let desc = |id: i64| {
                            let v = sim.vehicles.iter().find(|v| v.id == id).unwrap();
                            let r = &sim.layout.routes[v.route];
                            format!(
                                "{id}: arm {} lane {} {:?} s-stop {:.1} v {:.1} entered {:?} committed {}",
                                r.entry_arm,
                                r.entry_lane,
                                r.maneuver,
                                v.s - r.s_stop,
                                v.v,
                                v.entered_t,
                                v.committed
                            )
                        };
                        assert!(
                            !urbanflow::geometry::convex_overlap(pa, pb),
                            "vehicles overlap at t={:.2}: {} / {}",
                            sim.t,
                            desc(*a),
                            desc(*b)
                        );
                    }
                }
            }
        });
    }
}
