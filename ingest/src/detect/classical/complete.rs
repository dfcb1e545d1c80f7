//! Boxes completed over what the background holds: beyond each end of a box, the slices
//! where the frame matches a background that is not the road are the same vehicle, taken
//! partly into the background while it waited.

use super::census::{FramePixels, slice_pixels};
use super::config::{
    COMPLETION_HELD_SHARE, COMPLETION_MIN_RUN_PX, MAX_MISSED_SLICES, SLICE_INSET_PX,
};
use super::{ClassicalDetector, colours_cover};
use crate::detect::tiles::Tiles;
use urbanflow::detection::{
    BIG_VEHICLE_MIN_WIDTH_M, Detection, MAX_VEHICLE_LENGTH_M, SMALL_VEHICLE_MAX_LENGTH_M,
    class_from_size,
};
use urbanflow::geometry::{Vec2, unit};

/// Where [`ClassicalDetector::complete_in_background`] looks: up to `max_len` px of
/// vehicle along `along`, slices `half_w` either side along `across`.
struct Completion {
    max_len: f64,
    along: Vec2,
    across: Vec2,
    half_w: f64,
}

impl ClassicalDetector {
    /// Lengthens a box over the part of its vehicle that the background holds: a vehicle
    /// that waited long enough to be partly taken into the background shows as
    /// foreground only where the road was put back under it. Beyond each end of the box,
    /// slices across it where the frame matches the background and the background is
    /// not the road (far from its typical colour: held) are that vehicle, up to the first
    /// slice that is not (70% held). An end whose run does not stop within the longest
    /// vehicle of the box's width (another vehicle standing in the background, a queue)
    /// is left alone.
    pub(super) fn complete_in_background(&self, d: &mut Detection, px: &FramePixels) {
        if !colours_cover(&self.road_typical, px.valid.len()) {
            return;
        }
        let k = self.cfg.m_per_px;
        let Completion {
            max_len,
            along,
            across,
            half_w,
        } = self.completion_geometry(d);
        let slice_held = |at: Vec2| {
            self.slice_census(at, across, half_w, px)
                .and_then(|c| c.held_known)
                .is_some_and(|h| h >= COMPLETION_HELD_SHARE)
        };
        let mut grown = [0.0f64; 2];
        for (i, sign) in [1.0f64, -1.0].into_iter().enumerate() {
            let room = max_len - d.length_px - grown[0];
            let end = d.center() + along * (sign * d.length_px / 2.0);
            // Up to `MAX_MISSED_SLICES` in a row may fail (a windscreen, the codec's noise).
            let (mut t, mut run, mut misses) = (1.0, 0.0, 0u32);
            while t <= room + 1.0 && misses <= MAX_MISSED_SLICES {
                if slice_held(end + along * (sign * t)) {
                    run = t;
                    misses = 0;
                } else {
                    misses += 1;
                }
                t += 1.0;
            }
            if run >= COMPLETION_MIN_RUN_PX && run <= room {
                grown[i] = run;
            }
        }
        if grown[0] + grown[1] > 0.0 {
            let shift = (grown[0] - grown[1]) / 2.0;
            d.x_ref_px += along.x * shift;
            d.y_ref_px += along.y * shift;
            d.length_px += grown[0] + grown[1];
            d.class = class_from_size(d.length_px * k, d.width_px * k);
        }
    }

    /// Where [`Self::complete_in_background`] looks beyond a box's ends: up to the
    /// longest vehicle of its width.
    fn completion_geometry(&self, d: &Detection) -> Completion {
        let k = self.cfg.m_per_px;
        let along = unit(d.axis_ref_rad);
        let max_len_m = if d.width_px * k < BIG_VEHICLE_MIN_WIDTH_M {
            SMALL_VEHICLE_MAX_LENGTH_M
        } else {
            MAX_VEHICLE_LENGTH_M
        };
        Completion {
            max_len: max_len_m / k,
            along,
            across: Vec2::new(-along.y, along.x),
            half_w: (d.width_px / 2.0 - SLICE_INSET_PX).max(1.0),
        }
    }

    /// The tiles that the completions of `found` may read ([`Self::complete_in_background`]).
    pub(super) fn completion_reach(&self, found: &[Detection]) -> Tiles {
        let mut reach = Tiles::none(self.size.width as usize, self.size.height as usize);
        for d in found.iter().filter(|d| !d.truncated) {
            let c = self.completion_geometry(d);
            let room = c.max_len - d.length_px;
            for sign in [1.0f64, -1.0] {
                let end = d.center() + c.along * (sign * d.length_px / 2.0);
                let mut t = 1.0;
                while t <= room + 1.0 {
                    for (x, y) in slice_pixels(end + c.along * (sign * t), c.across, c.half_w) {
                        reach.mark(x, y);
                    }
                    t += 1.0;
                }
            }
        }
        reach
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W, background};
    use super::super::{ClassicalConfig, ClassicalDetector};
    use opencv::core::{self, Mat, Rect, Scalar, Size};
    use opencv::imgproc;
    use urbanflow::geometry::Homography;

    #[test]
    fn a_vehicle_half_in_the_background_is_completed_but_not_into_a_queue() {
        // The background holds the front of a white car (x 50..74; the road was put
        // back under its rear); the frame shows the whole car, x 50..96.
        let with_white = |x0: i32, x1: i32| {
            let mut image = vec![90u8; (W * H * 3) as usize];
            for y in 40..58 {
                for x in x0..x1 {
                    let p = ((y * W + x) * 3) as usize;
                    image[p..p + 3].fill(230);
                }
            }
            image
        };
        let frame_with = |x0: i32| {
            let mut frame =
                Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(90.0))
                    .unwrap();
            imgproc::rectangle(
                &mut frame,
                Rect::new(x0, 40, 96 - x0, 18),
                Scalar::all(230.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
            frame
        };
        let found_with = |image: Vec<u8>, frame: Mat| {
            let mut bg = background(image, vec![90; (W * H * 3) as usize]);
            bg.road_typical = vec![90; (W * H * 3) as usize];
            let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
            d.detect(0, &frame, &Homography::identity()).unwrap()
        };
        let found = found_with(with_white(50, 74), frame_with(50));
        assert_eq!(found.len(), 1, "{found:?}");
        let b = &found[0];
        assert!((b.length_px - 45.0).abs() < 3.0, "{b:?}");
        assert!((b.x_ref_px - 72.5).abs() < 2.0, "{b:?}");
        // A white vehicle standing right in front of it, in the background and in the
        // frame: the run is longer than any car, so the box keeps to what it sees.
        let found = found_with(with_white(10, 74), frame_with(10));
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].length_px < 25.0, "{:?}", found[0]);
    }
}
