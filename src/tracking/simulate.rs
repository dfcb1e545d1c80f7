//! The tracker on its own: detections made from the truth footprints with noise,
//! dropouts, occlusion bursts and false alarms, so that the tracker is measured apart
//! from the detector (`bench track --tracker-only`).

use crate::detection::{Detection, fold_axis};
use crate::geometry::{Vec2, WorldFromRef};
use crate::rng::SimRng;
use crate::truth::TrackRow;
use std::collections::HashMap;

/// How the simulated detector errs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorNoise {
    /// Centre noise per axis, m.
    pub pos_sd_m: f64,
    /// Relative noise of length and width.
    pub size_sd: f64,
    /// Noise of the box axis, degrees.
    pub axis_sd_deg: f64,
    /// Chance that a visible vehicle is missed in a frame.
    pub dropout: f64,
    /// Chance per frame and vehicle that an occlusion of `burst_frames` starts.
    pub burst_start: f64,
    pub burst_frames: u32,
    /// Mean number of false alarms per frame (anywhere the vehicles drive).
    pub false_alarms_per_frame: f64,
    pub seed: u64,
}

impl Default for DetectorNoise {
    fn default() -> Self {
        DetectorNoise {
            pos_sd_m: 0.15,
            size_sd: 0.05,
            axis_sd_deg: 2.0,
            dropout: 0.05,
            burst_start: 0.003,
            burst_frames: 20,
            false_alarms_per_frame: 0.2,
            seed: 1,
        }
    }
}

/// Detections of the visible truth rows as a detector with `noise` would give them.
pub fn detections_from_truth(
    rows: &[TrackRow],
    world: &WorldFromRef,
    noise: &DetectorNoise,
) -> Vec<Detection> {
    let mut rng = SimRng::new(noise.seed);
    let mut occluded_until: HashMap<i64, u32> = HashMap::new();
    let mut out = Vec::new();
    let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
    let mut frames: Vec<u32> = Vec::new();
    for r in rows {
        if r.visible == 0 {
            continue;
        }
        lo = Vec2::new(lo.x.min(r.x_m), lo.y.min(r.y_m));
        hi = Vec2::new(hi.x.max(r.x_m), hi.y.max(r.y_m));
        if frames.last() != Some(&r.frame) {
            frames.push(r.frame);
        }
        let until = occluded_until.entry(r.track_id).or_insert(0);
        if r.frame < *until {
            continue;
        }
        if rng.chance(noise.burst_start) {
            *until = r.frame + noise.burst_frames;
            continue;
        }
        if rng.chance(noise.dropout) {
            continue;
        }
        let c = world.world_from_ref(Vec2::new(r.x_ref_px, r.y_ref_px))
            + Vec2::new(
                rng.gauss(0.0, noise.pos_sd_m),
                rng.gauss(0.0, noise.pos_sd_m),
            );
        let p = world.ref_from_world(c);
        let axis = -r.heading_rad + rng.gauss(0.0, noise.axis_sd_deg.to_radians());
        out.push(Detection {
            frame: r.frame,
            x_ref_px: p.x,
            y_ref_px: p.y,
            axis_ref_rad: fold_axis(axis),
            length_px: r.length_m * (1.0 + rng.gauss(0.0, noise.size_sd)) / world.m_per_px,
            width_px: r.width_m * (1.0 + rng.gauss(0.0, noise.size_sd)) / world.m_per_px,
            score: rng.uniform(0.55, 0.95) as f32,
            class: r.class,
            truncated: false,
            axis_aligned: false,
        });
    }
    frames.sort_unstable();
    frames.dedup();
    if lo.x <= hi.x {
        for &f in &frames {
            let mut budget = noise.false_alarms_per_frame;
            while budget > 0.0 {
                let p = budget.min(1.0);
                budget -= 1.0;
                if !rng.chance(p) {
                    continue;
                }
                let c = Vec2::new(rng.uniform(lo.x, hi.x), rng.uniform(lo.y, hi.y));
                let q = world.ref_from_world(c);
                out.push(Detection {
                    frame: f,
                    x_ref_px: q.x,
                    y_ref_px: q.y,
                    axis_ref_rad: fold_axis(rng.uniform(-3.2, 3.2)),
                    length_px: 4.4 / world.m_per_px,
                    width_px: 1.8 / world.m_per_px,
                    score: rng.uniform(0.3, 0.8) as f32,
                    class: crate::types::VehicleClass::Car,
                    truncated: false,
                    axis_aligned: false,
                });
            }
        }
    }
    out.sort_by_key(|d| d.frame);
    out
}
