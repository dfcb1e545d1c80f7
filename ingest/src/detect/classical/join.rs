//! Boxes of one vehicle joined across what the background holds: a vehicle that stood
//! long enough to be taken into the background and then crept forward shows as
//! foreground only in pieces; the frame matches the background between them.

use super::census::{FramePixels, slice_pixels};
use super::config::{
    JOIN_FG_SHARE, JOIN_HELD_SHARE, JOIN_MAX_TURN_DEG, JOIN_MIN_HELD_SLICES, JOIN_VEHICLE_SHARE,
    MAX_MISSED_SLICES, SAME_CENTRE_PX, SLICE_INSET_PX,
};
use super::{ClassicalDetector, colours_cover};
use crate::detect::tiles::Tiles;
use urbanflow::detection::{
    Detection, MAX_VEHICLE_LENGTH_M, MAX_VEHICLE_WIDTH_M, class_from_size, fold_axis,
};
use urbanflow::geometry::Vec2;

/// The line between two boxes that [`ClassicalDetector::join_one`] follows: from the
/// first's centre `along` to the second's `apart` px away, slices `half_w` either side
/// along `across`; the union spans `lo..hi` along it (from the first's centre) and is
/// `wide` across; `line` is the direction's angle.
struct JoinLine {
    along: Vec2,
    across: Vec2,
    line: f64,
    apart: f64,
    lo: f64,
    hi: f64,
    wide: f64,
    half_w: f64,
}

/// Two boxes of `found` to join (indices `i < j`) and the box of their union: its
/// `centre`, `axis` (rad, unfolded), `length` and `width`, canvas pixels.
struct BoxJoin {
    i: usize,
    j: usize,
    centre: Vec2,
    axis: f64,
    length: f64,
    width: f64,
}

impl ClassicalDetector {
    /// Joins two boxes in line when the background holds what lies between them: a
    /// vehicle that stood long enough to be taken into the background and then crept
    /// forward by less than its length shows as foreground only at its front (on the road
    /// it moved onto) and where its own markings moved against the background's (a bus's
    /// roof units), and a partly restored background leaves holes in a waiting one; in
    /// between, the frame matches the background. From one centre to the other every
    /// slice across must be vehicle — half of it foreground (`mask`) or darkened evenly
    /// (`dark`: a black vehicle on the road reads so), or 70% of it either or held by the
    /// background (two misses in a row allowed, as in completion) — and at least three
    /// slices 30% held: road between them (a queue's gap), or markings with road between
    /// (a crosswalk), is no vehicle. The boxes must lie along the line through their
    /// centres (side by side they lie across it), and their union be no longer than a bus.
    /// One pair at a time: `false` when no pair is joined.
    pub(super) fn join_one(&self, found: &mut Vec<Detection>, px: &FramePixels) -> bool {
        if !colours_cover(&self.road_typical, px.valid.len()) {
            return false;
        }
        let Some(BoxJoin {
            i,
            j,
            centre,
            axis,
            length,
            width: wide,
        }) = self.boxes_to_join(found, px)
        else {
            return false;
        };
        let k = self.cfg.m_per_px;
        let b = found.swap_remove(j);
        let a = &mut found[i];
        a.x_ref_px = centre.x;
        a.y_ref_px = centre.y;
        a.axis_ref_rad = fold_axis(axis);
        a.length_px = length;
        a.width_px = wide;
        a.score = a.score.max(b.score);
        a.class = class_from_size(length * k, wide * k);
        true
    }

    /// The first two boxes (in index order) that [`Self::join_one`] joins.
    fn boxes_to_join(&self, found: &[Detection], px: &FramePixels) -> Option<BoxJoin> {
        for i in 0..found.len() {
            for j in i + 1..found.len() {
                let a = &found[i];
                let Some(l) = self.join_line(a, &found[j]) else {
                    continue;
                };
                let (mut t, mut misses, mut held, mut one) = (0.0, 0u32, 0u32, true);
                while t <= l.apart && one {
                    let at = a.center() + l.along * t;
                    let census = self
                        .slice_census(at, l.across, l.half_w, px)
                        .unwrap_or_default();
                    if census.foreground >= JOIN_FG_SHARE || census.vehicle() >= JOIN_VEHICLE_SHARE
                    {
                        misses = 0;
                        if census.held >= JOIN_HELD_SHARE {
                            held += 1;
                        }
                    } else {
                        misses += 1;
                        one = misses <= MAX_MISSED_SLICES;
                    }
                    t += 1.0;
                }
                if one && held >= JOIN_MIN_HELD_SLICES {
                    return Some(BoxJoin {
                        i,
                        j,
                        centre: a.center() + l.along * ((l.lo + l.hi) / 2.0),
                        axis: l.line,
                        length: l.hi - l.lo,
                        width: l.wide,
                    });
                }
            }
        }
        None
    }

    /// The line along which two boxes may be one vehicle ([`Self::join_one`]): neither
    /// cut by the border, centres at most [`MAX_VEHICLE_LENGTH_M`] apart, both within
    /// [`JOIN_MAX_TURN_DEG`] of the line through them, their union no longer than a bus
    /// nor wider than any vehicle.
    fn join_line(&self, a: &Detection, b: &Detection) -> Option<JoinLine> {
        let k = self.cfg.m_per_px;
        let max_turn = JOIN_MAX_TURN_DEG.to_radians();
        if a.truncated || b.truncated {
            return None;
        }
        let offset = b.center() - a.center();
        let apart = offset.norm();
        if apart < SAME_CENTRE_PX || apart * k > MAX_VEHICLE_LENGTH_M {
            return None;
        }
        let along = offset / apart;
        let line = along.y.atan2(along.x);
        if fold_axis(a.axis_ref_rad - line).abs() > max_turn
            || fold_axis(b.axis_ref_rad - line).abs() > max_turn
        {
            return None;
        }
        // Along the line from a's centre: a's back end to b's front end.
        let (lo, hi) = (-a.length_px / 2.0, apart + b.length_px / 2.0);
        let wide = a.width_px.max(b.width_px);
        if (hi - lo) * k > MAX_VEHICLE_LENGTH_M || wide * k > MAX_VEHICLE_WIDTH_M {
            return None;
        }
        Some(JoinLine {
            along,
            across: Vec2::new(-along.y, along.x),
            line,
            apart,
            lo,
            hi,
            wide,
            half_w: (a.width_px.min(b.width_px) / 2.0 - SLICE_INSET_PX).max(1.0),
        })
    }

    /// The tiles that the joins of `found` may read ([`Self::join_one`]).
    pub(super) fn join_reach(&self, found: &[Detection]) -> Tiles {
        let mut reach = Tiles::none(self.size.width as usize, self.size.height as usize);
        for (i, a) in found.iter().enumerate() {
            for b in &found[i + 1..] {
                if let Some(line) = self.join_line(a, b) {
                    let mut t = 0.0;
                    while t <= line.apart {
                        for (x, y) in
                            slice_pixels(a.center() + line.along * t, line.across, line.half_w)
                        {
                            reach.mark(x, y);
                        }
                        t += 1.0;
                    }
                }
            }
        }
        reach
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W, background, paint};
    use super::super::{ClassicalConfig, ClassicalDetector};
    use crate::cvmat::mat_from_slice;
    use urbanflow::geometry::Homography;

    #[test]
    fn a_bus_that_crept_forward_out_of_the_background_is_one_box() {
        const BODY: [u8; 3] = [30, 30, 150];
        const ROOF: [u8; 3] = [235, 235, 235];
        let road = vec![100u8; (W * H * 3) as usize];
        // The background holds the bus where it waited (x 30..140); it then moved 3 m on.
        let mut image = road.clone();
        paint(&mut image, 30..140, BODY);
        let mut frame = road.clone();
        paint(&mut frame, 60..170, BODY);
        // Its roof units where the background shows plain roof.
        paint(&mut frame, 70..100, ROOF);
        let detect = |image: &[u8], frame: &[u8]| {
            let mut bg = background(image.to_vec(), vec![0; (W * H * 3) as usize]);
            bg.road_typical = road.clone();
            let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
            let frame = mat_from_slice(frame, 3, H as usize).unwrap();
            d.detect(0, &frame, &Homography::identity()).unwrap()
        };
        // Foreground at the roof unit and the front only; the background between them.
        let found = detect(&image, &frame);
        assert_eq!(found.len(), 1, "{found:?}");
        // From the roof units' back to the front (x 70..170), less the blur's spread.
        let bus = &found[0];
        assert!((bus.length_px - 98.0).abs() < 2.0, "{bus:?}");
        assert!((bus.x_ref_px - 120.0).abs() < 2.0, "{bus:?}");
        // Two vehicles with the road between them stay two.
        let mut two = road.clone();
        paint(&mut two, 70..100, ROOF);
        paint(&mut two, 140..170, BODY);
        assert_eq!(detect(&road, &two).len(), 2);
        // So do two over a crosswalk (stripes of 0.5 m the background holds too).
        let mut crossing = road.clone();
        for x in (100..140).step_by(10) {
            paint(&mut crossing, x..x + 5, ROOF);
        }
        let mut two = crossing.clone();
        paint(&mut two, 70..100, ROOF);
        paint(&mut two, 140..170, BODY);
        assert_eq!(detect(&crossing, &two).len(), 2);
    }
}
