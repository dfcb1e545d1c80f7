//! The second look: a background's samples kept on its canvas, and the background built
//! again from them with the vehicles the tracks found left out.

use super::pixels::{clear, has_data};
use super::{Background, BackgroundConfig, build_from};
use crate::detect::canvas::Canvas;
use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::Vec2;

/// A background's samples on its canvas (BGR, `(0, 0, 0)` = no data), kept for a
/// second look.
pub struct KeptSamples {
    /// The frame each sample was taken from.
    pub frames: Vec<u32>,
    pub(super) pixels: Vec<Vec<u8>>,
    pub(super) canvas: Canvas,
    pub(super) cfg: BackgroundConfig,
}

/// Which pixels of a background built again without the vehicles replace the first
/// background's ([`KeptSamples::rebuild`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RebuildConfig {
    /// Seen in fewer samples than this (once the vehicles are out), a pixel keeps the
    /// first background's value...
    pub min_seen: u16,
    /// ...and in fewer than this, it takes the new value only where that is the road
    /// (within `road_levels` of the typical road colour, any channel) and the first
    /// one was not: a few samples show the road that a queue hid, or the shadows and
    /// edges of what drove by untracked.
    pub sure_seen: u16,
    pub road_levels: f32,
}

impl Default for RebuildConfig {
    fn default() -> Self {
        RebuildConfig {
            min_seen: 3,
            sure_seen: 8,
            road_levels: 30.0,
        }
    }
}

impl KeptSamples {
    /// The background built again with the vehicles of each sample left out:
    /// `vehicles(frame)` gives the polygons (canvas pixels, convex) where vehicles stood
    /// in that frame; their pixels count as not seen. A vehicle that waited in the
    /// first background's samples for most of the recording is then gone from it
    /// wherever the road was seen around it. Where too few samples are left (`cfg`),
    /// `first`'s pixel stays (and its local road colour); its typical road colour and
    /// traffic counts stay everywhere (where traffic drove is what the samples showed
    /// before their vehicles were left out; the road mask is built from it).
    pub fn rebuild(
        mut self,
        vehicles: &dyn Fn(u32) -> Vec<Vec<Vec2>>,
        first: &Background,
        cfg: &RebuildConfig,
    ) -> opencv::Result<Background> {
        let (w, h) = (self.canvas.width, self.canvas.height);
        assert_eq!((first.width, first.height), (w, h), "the same canvas");
        let size = Size::new(w as i32, h as i32);
        for (pixels, &frame) in self.pixels.iter_mut().zip(&self.frames) {
            let polys = vehicles(frame);
            if polys.is_empty() {
                continue;
            }
            let mut mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
            for poly in polys {
                let pts: Vector<Point> = poly
                    .iter()
                    .map(|p| Point::new(p.x.round() as i32, p.y.round() as i32))
                    .collect();
                imgproc::fill_convex_poly(&mut mask, &pts, Scalar::all(255.0), imgproc::LINE_8, 0)?;
            }
            for (px, &m) in pixels.chunks_exact_mut(3).zip(mask.data_bytes()?) {
                if m != 0 {
                    clear(px);
                }
            }
        }
        let mut b = build_from(
            &self.cfg,
            &mut self.pixels,
            self.canvas,
            Some(&first.foreground_counts),
        )?;
        let road = |px: &[u8], t: &[u8]| {
            has_data(t)
                && px
                    .iter()
                    .zip(t)
                    .all(|(&a, &b)| (a as f32 - b as f32).abs() <= cfg.road_levels)
        };
        for p in 0..w * h {
            let at = p * 3..p * 3 + 3;
            let seen = b.valid_counts[p];
            let typical = &first.road_typical[at.clone()];
            // Few samples left: the new value only where it shows the road the first
            // one did not.
            let reveals_road =
                road(&b.image[at.clone()], typical) && !road(&first.image[at.clone()], typical);
            let keep_first = seen < cfg.min_seen || (seen < cfg.sure_seen && !reveals_road);
            if keep_first {
                b.image[at.clone()].copy_from_slice(&first.image[at.clone()]);
                b.road_colour[at.clone()].copy_from_slice(&first.road_colour[at]);
            }
        }
        // The typical road colour is a median over metres around, which what waited in
        // the first background did not pull.
        b.road_typical.clone_from(&first.road_typical);
        b.foreground_counts.clone_from(&first.foreground_counts);
        b.valid_counts.clone_from(&first.valid_counts);
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::super::BackgroundBuilder;
    use super::*;
    use crate::detect::background::test_scenes::*;

    #[test]
    fn a_second_look_without_the_vehicles_found_puts_the_road_back_under_them() {
        // Two white vans wait on one spot in turn: the road shows there in 4 of 40
        // samples, and a car stands at another spot in all of them.
        let stands = |k: usize| (2..20).contains(&k) || (21..39).contains(&k);
        let (empty, samples) = samples_of(40, 9, |k, f| {
            if stands(k) {
                paint(f, 10, 4, 30, 12, [235, 235, 235]);
            }
            paint(f, 40, 26, 52, 32, [40, 40, 160]);
        });
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for s in samples {
            b.add_reference_pixels(s);
        }
        let (first, kept) = b.build_keeping(Canvas::reference(W, H), true).unwrap();
        let kept = kept.unwrap();
        assert_eq!(kept.frames, (0..40).collect::<Vec<u32>>());
        let vans = |bg: &Background| wrong_in(&bg.image, &empty, 10..30, 4..12);
        assert!(vans(&first) > 100, "the first background holds the vans");
        let rect = |x0: f64, y0: f64, x1: f64, y1: f64| {
            vec![
                Vec2::new(x0, y0),
                Vec2::new(x1, y0),
                Vec2::new(x1, y1),
                Vec2::new(x0, y1),
            ]
        };
        let second = kept
            .rebuild(
                &|f| {
                    let mut v = vec![rect(39.0, 25.0, 52.0, 32.0)];
                    if stands(f as usize) {
                        v.push(rect(9.0, 3.0, 30.0, 12.0));
                    }
                    v
                },
                &first,
                // Four samples are enough here.
                &RebuildConfig {
                    sure_seen: 3,
                    ..RebuildConfig::default()
                },
            )
            .unwrap();
        assert_eq!(vans(&second), 0);
        // Where no sample is left, the first background's pixel stays, as do the counts.
        for p in (26..32).flat_map(|y| (40..52).map(move |x| y * W + x)) {
            assert_eq!(
                second.image[p * 3..p * 3 + 3],
                first.image[p * 3..p * 3 + 3]
            );
        }
        assert_eq!(second.valid_counts, first.valid_counts);
        assert_eq!(second.foreground_counts, first.foreground_counts);
    }
}
