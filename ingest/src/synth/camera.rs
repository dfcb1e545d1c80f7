//! Drone motion: slow drift in translation, rotation and scale, a touch of perspective
//! from tilt, and shake, as the homography `frame_from_ref` of every frame (identity at
//! frame 0, which is the reference frame).

use super::scenario::Scenario;
use nalgebra::Matrix3;
use urbanflow::geometry::Homography;
use urbanflow::rng::SimRng;

/// Sum of slow sinusoids with random periods and phases, peak about `amp`.
struct Drift {
    terms: Vec<(f64, f64, f64)>,
}

impl Drift {
    fn new(rng: &mut SimRng, amp: f64) -> Self {
        let terms = (0..3)
            .map(|k| {
                let period = rng.uniform(18.0, 70.0) / (k as f64 + 1.0);
                (
                    amp * rng.uniform(0.5, 1.0) / (k as f64 + 1.5),
                    period,
                    rng.uniform(0.0, std::f64::consts::TAU),
                )
            })
            .collect();
        Drift { terms }
    }
    fn at(&self, t: f64) -> f64 {
        self.terms
            .iter()
            .map(|(a, p, ph)| a * (std::f64::consts::TAU * t / p + ph).sin())
            .sum()
    }
}

/// Homographies `frame_from_ref` for frames `0..n_frames`.
pub fn frame_from_ref_series(sc: &Scenario, seed: u64, n_frames: u32) -> Vec<Homography> {
    let mut rng = SimRng::new(seed).fork(0x6361_6d65);
    let d = &sc.drone;
    let tx = Drift::new(&mut rng, d.drift_px);
    let ty = Drift::new(&mut rng, d.drift_px);
    let rot = Drift::new(&mut rng, d.rotation_deg.to_radians());
    let scale = Drift::new(&mut rng, d.scale);
    let tilt_x = Drift::new(&mut rng, 4e-6);
    let tilt_y = Drift::new(&mut rng, 4e-6);
    let (cx, cy) = (sc.width as f64 / 2.0, sc.height as f64 / 2.0);
    // Shake: an AR(1) process per axis, so consecutive frames are correlated as a gimbal's are.
    let rho: f64 = 0.85;
    let innov = d.jitter_px * (1.0 - rho * rho).sqrt();
    let (mut jx, mut jy, mut jr) = (0.0, 0.0, 0.0);
    let drone = |t: f64, jx: f64, jy: f64, jr: f64| {
        let s = 1.0 + scale.at(t);
        let a = rot.at(t) + jr;
        let (sin, cos) = a.sin_cos();
        let m = Matrix3::new(
            s * cos,
            -s * sin,
            0.0,
            s * sin,
            s * cos,
            0.0,
            tilt_x.at(t),
            tilt_y.at(t),
            1.0,
        );
        let to_c = Homography::translation(cx + tx.at(t) + jx, cy + ty.at(t) + jy);
        let from_c = Homography::translation(-cx, -cy);
        to_c.compose(&Homography(m)).compose(&from_c)
    };
    let d0_inv = drone(0.0, 0.0, 0.0, 0.0)
        .inverse()
        .expect("drone pose is invertible");
    (0..n_frames)
        .map(|f| {
            if f > 0 {
                jx = rho * jx + innov * rng.normal();
                jy = rho * jy + innov * rng.normal();
                jr = rho * jr + innov * 2e-4 * rng.normal();
            }
            let t = f as f64 / sc.fps;
            if f == 0 {
                Homography::identity()
            } else {
                drone(t, jx, jy, jr).compose(&d0_inv).normalized()
            }
        })
        .collect()
}

/// The largest displacement, px, of any image corner over the series: how much margin the
/// rendered world needs beyond the reference frame.
pub fn max_corner_shift_px(sc: &Scenario, hs: &[Homography]) -> f64 {
    let (w, h) = (sc.width as f64, sc.height as f64);
    let corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)];
    let mut worst: f64 = 0.0;
    for hm in hs {
        let inv = hm.inverse().expect("invertible");
        for (x, y) in corners {
            let p = urbanflow::geometry::Vec2::new(x, y);
            if let Some(q) = inv.apply(p) {
                worst = worst.max((q - p).norm());
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motion_is_smooth_bounded_and_starts_at_identity() {
        let sc = Scenario::four_way();
        let hs = frame_from_ref_series(&sc, 3, 600);
        assert_eq!(hs[0], Homography::identity());
        let shift = max_corner_shift_px(&sc, &hs);
        assert!(shift > 5.0 && shift < 120.0, "{shift}");
        let c = urbanflow::geometry::Vec2::new(960.0, 540.0);
        for w in hs.windows(2) {
            let d = (w[1].apply(c).unwrap() - w[0].apply(c).unwrap()).norm();
            assert!(d < 5.0, "frame-to-frame jump {d}");
        }
        assert_eq!(hs, frame_from_ref_series(&sc, 3, 600));
    }
}
