//! Dark glass at a box's end away from the sun taken into the box: a van's or a truck's
//! windscreen reads as a shadow, and the short hood beyond it is lost to the morphology.

use super::ClassicalDetector;
use super::config::{
    AHEAD_MARGIN_M, AHEAD_PROBE_M, GLASS_DARK_SHARE, GLASS_END_SUN_MAX_COS, GLASS_MAX_START_M,
    GLASS_MIN_LENGTH_M, GLASS_SLICE_INSET_PX, HOOD_FG_SHARE, SAME_CENTRE_PX,
};
use urbanflow::detection::{Detection, class_from_size};
use urbanflow::geometry::{Vec2, unit};

impl ClassicalDetector {
    /// Lengthens a box over dark glass at its end away from the sun: a van's or a
    /// truck's windscreen sits at its front and reads as a shadow, and the short hood
    /// beyond it is lost to the morphology, so the box stops a metre short. A shadow
    /// falls on the sun's side (`sun`: the unit direction, canvas pixels, in which
    /// shadows fall), so what is darkened evenly at the other end is the vehicle: slices
    /// across the box beyond that end, mostly `dark`, up to `glass_max_m`, then up to
    /// `hood_max_m` of slices mostly `fg` (the hood, where it survived).
    pub(super) fn extend_over_glass(
        &self,
        d: &mut Detection,
        dark: &[u8],
        fg: &[u8],
        sun: Vec2,
        others: &[Detection],
    ) {
        let k = self.cfg.m_per_px;
        let along = unit(d.axis_ref_rad);
        let sign = if along.dot(&sun) < 0.0 { 1.0 } else { -1.0 };
        if (along * sign).dot(&sun) > GLASS_END_SUN_MAX_COS {
            return;
        }
        let dir = along * sign;
        let across = Vec2::new(-along.y, along.x);
        let half_w = (d.width_px / 2.0 - GLASS_SLICE_INSET_PX).max(1.0);
        let share = |mask: &[u8], at: Vec2| self.slice_share(mask, at, across, half_w);
        let end = d.center() + dir * (d.length_px / 2.0);
        // The glass may start a little beyond the box (the blur between it and the
        // body), and must end within `glass_max_m` (a shadow of the vehicle ahead in a
        // queue runs on into that vehicle).
        let limit = (self.cfg.glass_max_m / k).round();
        let is_dark = |t: f64| share(dark, end + dir * t) >= GLASS_DARK_SHARE;
        let Some(first) = (1..=(GLASS_MAX_START_M / k).round() as usize)
            .map(|t| t as f64)
            .find(|&t| is_dark(t))
        else {
            return;
        };
        let mut t = first;
        while t <= limit && is_dark(t) {
            t += 1.0;
        }
        let glass = t - 1.0;
        if t > limit || (glass - first + 1.0) * k < GLASS_MIN_LENGTH_M {
            return;
        }
        let mut hood = glass;
        while t <= (self.cfg.glass_max_m + self.cfg.hood_max_m) / k
            && share(fg, end + dir * t) >= HOOD_FG_SHARE
        {
            hood = t;
            t += 1.0;
        }
        // A vehicle just ahead is what cast that shadow (a tall one, queued ahead).
        let probe = end + dir * (hood + AHEAD_PROBE_M / k);
        let ahead = others.iter().any(|o| {
            let rel = probe - o.center();
            let u = unit(o.axis_ref_rad);
            rel.dot(&u).abs() <= o.length_px / 2.0 + AHEAD_MARGIN_M / k
                && (rel.x * u.y - rel.y * u.x).abs() <= o.width_px / 2.0 + AHEAD_MARGIN_M / k
                && (o.center() - d.center()).norm() > SAME_CENTRE_PX
        });
        if ahead {
            return;
        }
        d.x_ref_px += dir.x * hood / 2.0;
        d.y_ref_px += dir.y * hood / 2.0;
        d.length_px += hood;
        d.class = class_from_size(d.length_px * k, d.width_px * k);
    }

    /// The share of set pixels of `mask` in the slice across a box at `at` (`half_w`
    /// either side along `across`, a pixel apart), over its pixels inside the canvas; 0
    /// when none is.
    fn slice_share(&self, mask: &[u8], at: Vec2, across: Vec2, half_w: f64) -> f64 {
        let (width, height) = (self.size.width as i64, self.size.height as i64);
        let (mut n, mut yes) = (0usize, 0usize);
        let mut u = -half_w;
        while u <= half_w {
            let q = at + across * u;
            let (x, y) = (q.x.round() as i64, q.y.round() as i64);
            if x >= 0 && y >= 0 && x < width && y < height {
                n += 1;
                yes += usize::from(mask[(y * width + x) as usize] != 0);
            }
            u += 1.0;
        }
        if n == 0 { 0.0 } else { yes as f64 / n as f64 }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W, background, vans_in_the_sun};
    use super::super::{ClassicalConfig, ClassicalDetector};
    use urbanflow::geometry::Homography;

    #[test]
    fn a_vans_windscreen_away_from_the_sun_belongs_to_the_van() {
        let road = vec![100u8; (W * H * 3) as usize];
        let bg = background(road.clone(), road);
        let frame = vans_in_the_sun();
        let found_with = |cfg: ClassicalConfig| {
            let d = ClassicalDetector::new(&bg, None, cfg).unwrap();
            let mut found = d.detect(0, &frame, &Homography::identity()).unwrap();
            found.sort_by(|a, b| {
                (a.y_ref_px, a.x_ref_px)
                    .partial_cmp(&(b.y_ref_px, b.x_ref_px))
                    .unwrap()
            });
            found
        };
        let found = found_with(ClassicalConfig::new(0.1));
        assert_eq!(found.len(), 6, "{found:?}");
        // The west-bound vans (glass on the side away from the shadows) are whole...
        for (d, x) in found[..2].iter().zip([46.0, 146.0]) {
            assert!((d.x_ref_px - x).abs() < 2.0, "{d:?}");
            assert!((d.length_px - 52.0).abs() < 3.5, "{d:?}");
        }
        // ...the east-bound keep their glass with their shadow (not taken in).
        for d in &found[2..] {
            assert!(d.length_px < 46.0, "{d:?}");
        }
        // Without the rule the west-bound vans lose their front too.
        let mut cfg = ClassicalConfig::new(0.1);
        cfg.glass_max_m = 0.0;
        let found = found_with(cfg);
        assert!(found[..2].iter().all(|d| d.length_px < 46.0), "{found:?}");
    }
}
