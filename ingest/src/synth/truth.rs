//! Recording what really happened: per-frame vehicle states with visibility, per-track
//! maneuvers, and the interacting pairs with their conflict point, who passed it first
//! and the post-encroachment time.

use super::layout::{Layout, conflict_point, opposite_arms};
use super::scenario::Scenario;
use super::scene::Scene;
use super::traffic::{Body, Vehicle, VehicleState};
use opencv::prelude::*;
use std::collections::BTreeMap;
use urbanflow::geometry::{Homography, Vec2, WorldFromRef, left_normal, unit};
use urbanflow::truth::{ArmMeta, HomographyRow, Meta, PairRow, TrackMetaRow, TrackRow, Truth};
use urbanflow::types::PairKind;

/// Where two routes meet: (arc length on the first, on the second, the point).
type Conflict = (f64, f64, Vec2);

/// Paths cross "within 10 s" when the two vehicles pass the crossing point that close.
const PAIR_WINDOW_S: f64 = 10.0;

struct Life {
    route: usize,
    body: Body,
    rows: Vec<TrackRow>,
    /// (frame, arc length) for every recorded frame the vehicle existed.
    s_hist: Vec<(u32, f64)>,
}

pub struct Recorder<'a> {
    layout: &'a Layout,
    scene: &'a Scene,
    world: WorldFromRef,
    sc: &'a Scenario,
    n_frames: u32,
    homographies: Vec<HomographyRow>,
    lives: BTreeMap<i64, Life>,
}

impl<'a> Recorder<'a> {
    pub fn new(
        layout: &'a Layout,
        scene: &'a Scene,
        world: WorldFromRef,
        sc: &'a Scenario,
        n_frames: u32,
    ) -> Self {
        Recorder {
            layout,
            scene,
            world,
            sc,
            n_frames,
            homographies: Vec::new(),
            lives: BTreeMap::new(),
        }
    }

    fn under_tree(&self, p_ref: Vec2) -> bool {
        let m = self.scene.frame.margin_px as f64;
        let (x, y) = ((p_ref.x + m).floor() as i32, (p_ref.y + m).floor() as i32);
        let s = self.scene.frame.size;
        if x < 0 || y < 0 || x >= s.width || y >= s.height {
            return false;
        }
        self.scene
            .tree_mask
            .at_2d::<u8>(y, x)
            .map(|v| *v > 0)
            .unwrap_or(false)
    }

    pub fn record(
        &mut self,
        frame: u32,
        frame_from_ref: &Homography,
        states: &[(VehicleState, &Vehicle)],
    ) {
        self.homographies
            .push(HomographyRow::new(frame, frame_from_ref));
        let (w, h) = (self.sc.width as f64, self.sc.height as f64);
        for (st, v) in states {
            let life = self.lives.entry(st.id).or_insert_with(|| Life {
                route: v.route,
                body: v.body.clone(),
                rows: Vec::new(),
                s_hist: Vec::new(),
            });
            life.s_hist.push((frame, st.s));
            let (f, l) = (unit(st.heading_rad), left_normal(unit(st.heading_rad)));
            let (mut inside, mut hidden, mut total) = (0, 0, 0);
            for a in [-0.4, -0.2, 0.0, 0.2, 0.4] {
                for b in [-0.33, 0.0, 0.33] {
                    total += 1;
                    let p = st.pos + f * (a * v.body.length_m) + l * (b * v.body.width_m);
                    let p_ref = self.world.ref_from_world(p);
                    let Some(q) = frame_from_ref.apply(p_ref) else {
                        continue;
                    };
                    if q.x >= 0.0 && q.y >= 0.0 && q.x < w && q.y < h {
                        inside += 1;
                        if self.under_tree(p_ref) {
                            hidden += 1;
                        }
                    }
                }
            }
            if inside == 0 {
                continue;
            }
            let visible = 2 * inside >= total && 2 * hidden <= total;
            let c_ref = self.world.ref_from_world(st.pos);
            let life = self.lives.get_mut(&st.id).expect("registered above");
            life.rows.push(TrackRow {
                frame,
                track_id: st.id,
                x_ref_px: c_ref.x,
                y_ref_px: c_ref.y,
                x_m: st.pos.x,
                y_m: st.pos.y,
                heading_rad: st.heading_rad,
                speed_mps: st.speed_mps,
                length_m: v.body.length_m,
                width_m: v.body.width_m,
                class: v.body.class,
                visible: visible as u8,
            });
        }
    }

    /// Time (s) at which arc length `target` is first reached, interpolated between frames.
    fn passage(&self, life: &Life, target: f64) -> Option<f64> {
        let dt = 1.0 / self.sc.fps;
        let first = life.s_hist.first()?;
        if first.1 >= target {
            return None; // already past it when the recording began
        }
        life.s_hist.windows(2).find(|w| w[1].1 >= target).map(|w| {
            let (f0, s0) = w[0];
            let (_, s1) = w[1];
            let k = if s1 > s0 {
                (target - s0) / (s1 - s0)
            } else {
                0.0
            };
            (f0 as f64 + k) * dt
        })
    }

    pub fn finish(self, seed: u64, signal: serde_json::Value) -> Truth {
        // Ids in order of first appearance in the video.
        let mut seen: Vec<(u32, i64)> = self
            .lives
            .iter()
            .filter_map(|(id, l)| l.rows.first().map(|r| (r.frame, *id)))
            .collect();
        seen.sort();
        let renumber: BTreeMap<i64, i64> = seen
            .iter()
            .enumerate()
            .map(|(k, (_, id))| (*id, k as i64 + 1))
            .collect();

        let mut tracks = Vec::new();
        let mut tracks_meta = Vec::new();
        for (sim_id, new_id) in &renumber {
            let life = &self.lives[sim_id];
            let route = &self.layout.routes[life.route];
            for r in &life.rows {
                tracks.push(TrackRow {
                    track_id: *new_id,
                    ..r.clone()
                });
            }
            tracks_meta.push(TrackMetaRow {
                track_id: *new_id,
                class: life.body.class,
                entry_arm: route.entry_arm as u32,
                exit_arm: route.exit_arm as u32,
                maneuver: route.maneuver,
                first_frame: life.rows.first().map(|r| r.frame).unwrap_or(0),
                last_frame: life.rows.last().map(|r| r.frame).unwrap_or(0),
                stopped_frames: life.rows.iter().filter(|r| r.speed_mps < 0.1).count() as u32,
            });
        }
        tracks.sort_by_key(|r| (r.frame, r.track_id));
        tracks_meta.sort_by_key(|m| m.track_id);

        let pairs = self.pairs(&renumber);
        let meta = Meta {
            scenario: self.sc.name.to_string(),
            seed,
            fps: self.sc.fps,
            width: self.sc.width,
            height: self.sc.height,
            n_frames: self.n_frames,
            m_per_px: self.sc.m_per_px,
            center_ref_px: [self.world.center_ref_px.x, self.world.center_ref_px.y],
            arms: self
                .layout
                .arms
                .iter()
                .map(|a| ArmMeta {
                    id: a.id,
                    heading_deg: a.spec.heading_deg.rem_euclid(360.0),
                    lanes_in: a.spec.lanes_in,
                    lanes_out: a.spec.lanes_out,
                })
                .collect(),
            signal,
        };
        Truth {
            meta,
            homographies: self.homographies,
            tracks,
            tracks_meta,
            pairs,
        }
    }

    fn pairs(&self, renumber: &BTreeMap<i64, i64>) -> Vec<PairRow> {
        let ids: Vec<i64> = renumber.keys().copied().collect();
        let mut conflicts: BTreeMap<(usize, usize), Option<Conflict>> = BTreeMap::new();
        let mut out = Vec::new();
        for (i, a_id) in ids.iter().enumerate() {
            for b_id in &ids[i + 1..] {
                let (la, lb) = (&self.lives[a_id], &self.lives[b_id]);
                let (ra, rb) = (&self.layout.routes[la.route], &self.layout.routes[lb.route]);
                if !opposite_arms(
                    &self.layout.arms[ra.entry_arm],
                    &self.layout.arms[rb.entry_arm],
                ) {
                    continue;
                }
                let Some((s_a, s_b, p)) = *conflicts
                    .entry((la.route, lb.route))
                    .or_insert_with(|| conflict_point(ra, rb))
                else {
                    continue;
                };
                let (half_a, half_b) = (la.body.length_m / 2.0, lb.body.length_m / 2.0);
                let times = (
                    self.passage(la, s_a - half_a),
                    self.passage(la, s_a),
                    self.passage(la, s_a + half_a),
                    self.passage(lb, s_b - half_b),
                    self.passage(lb, s_b),
                    self.passage(lb, s_b + half_b),
                );
                let (
                    Some(reach_a),
                    Some(mid_a),
                    Some(leave_a),
                    Some(reach_b),
                    Some(mid_b),
                    Some(leave_b),
                ) = times
                else {
                    continue;
                };
                if (mid_a - mid_b).abs() > PAIR_WINDOW_S {
                    continue;
                }
                let (a_first, pet) = if (reach_a, mid_a) <= (reach_b, mid_b) {
                    (true, reach_b - leave_a)
                } else {
                    (false, reach_a - leave_b)
                };
                let (mut ta, mut tb) = (renumber[a_id], renumber[b_id]);
                let (kind, swap) = PairKind::of(ra.maneuver, rb.maneuver);
                let first = if a_first { ta } else { tb };
                if swap || (kind == PairKind::Other && ta > tb) {
                    std::mem::swap(&mut ta, &mut tb);
                }
                out.push(PairRow {
                    kind,
                    track_a: ta,
                    track_b: tb,
                    conflict_x_m: p.x,
                    conflict_y_m: p.y,
                    first_through: first,
                    pet_s: pet,
                });
            }
        }
        out.sort_by_key(|p| (p.track_a, p.track_b));
        out
    }
}
