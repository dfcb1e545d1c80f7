//! A constant-velocity Kalman filter in the world frame (state x, y, vx, vy in m and
//! m/s; white-acceleration process noise), its Mahalanobis gate, and the
//! Rauch–Tung–Striebel smoother over a finished track.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Vector2, Vector4};

/// Noise model of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CvModel {
    /// Spectral density of the white acceleration, (m/s²)²·s.
    pub accel_psd: f64,
    /// Standard deviation of a position measurement, m.
    pub meas_sd_m: f64,
}

impl Default for CvModel {
    fn default() -> Self {
        CvModel {
            accel_psd: 4.0,
            meas_sd_m: 0.5,
        }
    }
}

/// The filter's belief: mean and covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    pub x: Vector4<f64>,
    pub p: Matrix4<f64>,
}

fn transition(dt: f64) -> Matrix4<f64> {
    Matrix4::new(
        1.0, 0.0, dt, 0.0, //
        0.0, 1.0, 0.0, dt, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

fn process_noise(q: f64, dt: f64) -> Matrix4<f64> {
    let (a, b, c) = (dt.powi(3) / 3.0 * q, dt.powi(2) / 2.0 * q, dt * q);
    Matrix4::new(
        a, 0.0, b, 0.0, //
        0.0, a, 0.0, b, //
        b, 0.0, c, 0.0, //
        0.0, b, 0.0, c,
    )
}

fn observation() -> Matrix2x4<f64> {
    Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

impl CvModel {
    fn r(&self) -> Matrix2<f64> {
        Matrix2::identity() * self.meas_sd_m.powi(2)
    }

    /// A new track at a measured position, at rest with a wide velocity uncertainty.
    pub fn start(&self, z: Vector2<f64>, speed_sd_mps: f64) -> Gaussian {
        let mut p = Matrix4::zeros();
        p[(0, 0)] = self.meas_sd_m.powi(2);
        p[(1, 1)] = self.meas_sd_m.powi(2);
        p[(2, 2)] = speed_sd_mps.powi(2);
        p[(3, 3)] = speed_sd_mps.powi(2);
        Gaussian {
            x: Vector4::new(z.x, z.y, 0.0, 0.0),
            p,
        }
    }

    /// The belief of a vehicle held where it stands: at rest, its position as certain as
    /// it was (at most a metre off), its velocity only known to within `speed_sd_mps`.
    pub fn park(&self, g: &Gaussian, speed_sd_mps: f64) -> Gaussian {
        let mut p = Matrix4::zeros();
        p[(0, 0)] = g.p[(0, 0)].min(1.0);
        p[(1, 1)] = g.p[(1, 1)].min(1.0);
        p[(2, 2)] = speed_sd_mps.powi(2);
        p[(3, 3)] = speed_sd_mps.powi(2);
        Gaussian {
            x: Vector4::new(g.x[0], g.x[1], 0.0, 0.0),
            p,
        }
    }

    /// The belief `dt` seconds later.
    pub fn predict(&self, g: &Gaussian, dt: f64) -> Gaussian {
        let f = transition(dt);
        Gaussian {
            x: f * g.x,
            p: f * g.p * f.transpose() + process_noise(self.accel_psd, dt),
        }
    }

    /// The squared Mahalanobis distance of a measurement from the predicted position
    /// (chi-square with 2 degrees of freedom: 9.21 is its 99% gate).
    pub fn mahalanobis2(&self, g: &Gaussian, z: Vector2<f64>) -> f64 {
        let h = observation();
        let s = h * g.p * h.transpose() + self.r();
        let y = z - h * g.x;
        match s.try_inverse() {
            Some(si) => (y.transpose() * si * y)[(0, 0)],
            None => f64::INFINITY,
        }
    }

    /// The belief after measuring position `z` (Joseph form, for a covariance that stays
    /// symmetric and positive).
    pub fn update(&self, g: &Gaussian, z: Vector2<f64>) -> Gaussian {
        self.update_sd(g, z, self.meas_sd_m)
    }

    /// [`Self::update`] with a measurement of its own standard deviation, m.
    fn update_sd(&self, g: &Gaussian, z: Vector2<f64>, sd_m: f64) -> Gaussian {
        let h = observation();
        let r = Matrix2::identity() * sd_m.powi(2);
        let s = h * g.p * h.transpose() + r;
        let Some(si) = s.try_inverse() else {
            return *g;
        };
        let k = g.p * h.transpose() * si;
        let i_kh = Matrix4::identity() - k * h;
        Gaussian {
            x: g.x + k * (z - h * g.x),
            p: i_kh * g.p * i_kh.transpose() + k * r * k.transpose(),
        }
    }

    /// Filters positions at times `t` (s; `None` = no measurement at that step, the
    /// filter coasts) and smooths them backwards (Rauch–Tung–Striebel). Returns the
    /// smoothed beliefs, one per step.
    pub fn filter_smooth(
        &self,
        t: &[f64],
        z: &[Option<Vector2<f64>>],
        speed_sd_mps: f64,
    ) -> Vec<Gaussian> {
        let z: Vec<Option<(Vector2<f64>, f64)>> =
            z.iter().map(|m| m.map(|m| (m, self.meas_sd_m))).collect();
        self.filter_smooth_sd(t, &z, speed_sd_mps)
    }

    /// [`Self::filter_smooth`] with measurements of their own standard deviation (m): a
    /// less certain one pulls the track less.
    pub fn filter_smooth_sd(
        &self,
        t: &[f64],
        z: &[Option<(Vector2<f64>, f64)>],
        speed_sd_mps: f64,
    ) -> Vec<Gaussian> {
        assert_eq!(t.len(), z.len());
        let Some(first) = z.iter().position(|m| m.is_some()) else {
            return Vec::new();
        };
        let n = t.len();
        let mut filtered: Vec<Gaussian> = Vec::with_capacity(n);
        let mut predicted: Vec<Gaussian> = Vec::with_capacity(n);
        let start = self.start(z[first].expect("a measurement").0, speed_sd_mps);
        for i in 0..n {
            let prior = if i == 0 {
                start
            } else {
                self.predict(&filtered[i - 1], t[i] - t[i - 1])
            };
            predicted.push(prior);
            let post = match (i >= first, z[i]) {
                (true, Some((m, sd))) => self.update_sd(&prior, m, sd),
                _ => prior,
            };
            filtered.push(post);
        }
        let mut smoothed = filtered.clone();
        for i in (0..n - 1).rev() {
            let f = transition(t[i + 1] - t[i]);
            let Some(p_pred_inv) = predicted[i + 1].p.try_inverse() else {
                continue;
            };
            let c = filtered[i].p * f.transpose() * p_pred_inv;
            smoothed[i] = Gaussian {
                x: filtered[i].x + c * (smoothed[i + 1].x - predicted[i + 1].x),
                p: filtered[i].p + c * (smoothed[i + 1].p - predicted[i + 1].p) * c.transpose(),
            };
        }
        smoothed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SimRng;

    fn rms(errs: &[f64]) -> f64 {
        (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt()
    }

    #[test]
    fn smoothing_beats_filtering_beats_raw_on_a_noisy_drive() {
        let model = CvModel::default();
        let mut rng = SimRng::new(3);
        let dt = 1.0 / 30.0;
        let t: Vec<f64> = (0..300).map(|i| i as f64 * dt).collect();
        let truth = |t: f64| Vector2::new(-20.0 + 8.0 * t, 3.0 + 1.5 * t);
        let z: Vec<Option<Vector2<f64>>> = t
            .iter()
            .map(|&t| Some(truth(t) + Vector2::new(rng.gauss(0.0, 0.2), rng.gauss(0.0, 0.2))))
            .collect();
        let smoothed = model.filter_smooth(&t, &z, 15.0);
        let raw: Vec<f64> = t
            .iter()
            .zip(&z)
            .map(|(&t, m)| (m.unwrap() - truth(t)).norm())
            .collect();
        let mut g = model.start(z[0].unwrap(), 15.0);
        let mut filt = vec![0.0];
        for i in 1..t.len() {
            g = model.update(&model.predict(&g, dt), z[i].unwrap());
            filt.push((Vector2::new(g.x[0], g.x[1]) - truth(t[i])).norm());
        }
        let sm: Vec<f64> = t
            .iter()
            .zip(&smoothed)
            .map(|(&t, g)| (Vector2::new(g.x[0], g.x[1]) - truth(t)).norm())
            .collect();
        // After the first second, once the velocity has been learnt.
        let (r, f, s) = (rms(&raw[30..]), rms(&filt[30..]), rms(&sm[30..]));
        assert!(
            f < 0.8 * r && s < 0.6 * f,
            "raw {r} filtered {f} smoothed {s}"
        );
        let v = smoothed[150].x;
        assert!(
            (v[2] - 8.0).abs() < 0.2 && (v[3] - 1.5).abs() < 0.2,
            "{v:?}"
        );
    }

    #[test]
    fn coasting_through_a_gap_keeps_the_motion() {
        let model = CvModel::default();
        let dt = 0.1;
        let t: Vec<f64> = (0..60).map(|i| i as f64 * dt).collect();
        let z: Vec<Option<Vector2<f64>>> = t
            .iter()
            .enumerate()
            .map(|(i, &t)| (!(20..35).contains(&i)).then(|| Vector2::new(5.0 * t, 0.0)))
            .collect();
        let s = model.filter_smooth(&t, &z, 10.0);
        // In the middle of the 1.5 s gap the smoothed position is on the line.
        assert!((s[27].x[0] - 5.0 * t[27]).abs() < 0.05, "{:?}", s[27].x);
    }

    #[test]
    fn the_gate_tells_near_from_far() {
        let model = CvModel::default();
        let g = model.predict(&model.start(Vector2::new(0.0, 0.0), 1.0), 0.1);
        assert!(model.mahalanobis2(&g, Vector2::new(0.2, 0.1)) < 9.21);
        assert!(model.mahalanobis2(&g, Vector2::new(3.0, 0.0)) > 9.21);
    }
}
