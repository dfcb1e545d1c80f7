//! Vehicle detections: oriented boxes in reference-frame pixels, as every detector
//! (classical or ONNX) reports them and the tracker consumes them, with their CSV form.
//!
//! Angles are in the reference image (x right, y down): `axis_ref_rad` is the direction of
//! the box's long axis, folded into (-π/2, π/2]; which end is the front is the tracker's
//! call (from the motion), not the detector's.

use crate::geometry::{Vec2, box_corners};
use crate::types::VehicleClass;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// One vehicle seen in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub frame: u32,
    /// Box centre, reference-frame px.
    pub x_ref_px: f64,
    pub y_ref_px: f64,
    /// Long axis, rad in (-π/2, π/2], reference image.
    pub axis_ref_rad: f64,
    /// Along the long axis, px.
    pub length_px: f64,
    /// Across it, px.
    pub width_px: f64,
    /// Detector confidence, 0..1.
    pub score: f32,
    pub class: VehicleClass,
    /// Part of the vehicle lies outside the frame; the box was completed along its axis to
    /// the class's typical length.
    pub truncated: bool,
    /// The detector gave an axis-aligned box (ONNX detectors): its orientation and its
    /// length and width are the tracker's to estimate from the motion.
    pub axis_aligned: bool,
}

impl Detection {
    pub fn center(&self) -> Vec2 {
        Vec2::new(self.x_ref_px, self.y_ref_px)
    }

    /// The box's corners, reference-frame px.
    pub fn corners(&self) -> [Vec2; 4] {
        box_corners(
            self.center(),
            self.axis_ref_rad,
            self.length_px,
            self.width_px,
        )
    }

    /// The smallest axis-aligned rectangle holding the box: (x0, y0, x1, y1), px.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        self.corners().iter().fold(
            (f64::MAX, f64::MAX, f64::MIN, f64::MIN),
            |(x0, y0, x1, y1), p| (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y)),
        )
    }
}

/// Folds an axis direction into (-π/2, π/2] (a box turned by π is the same box).
pub fn fold_axis(angle_rad: f64) -> f64 {
    let mut a = angle_rad % PI;
    if a > FRAC_PI_2 {
        a -= PI;
    } else if a <= -FRAC_PI_2 {
        a += PI;
    }
    a
}

/// No vehicle is wider, m: a box wider than this is vehicles side by side, merged.
pub const MAX_VEHICLE_WIDTH_M: f64 = 2.8;

/// No vehicle is longer, m: a box or a union of boxes longer than this is more than one
/// vehicle (the longest class, a bus, is 12 m typical).
pub const MAX_VEHICLE_LENGTH_M: f64 = 13.0;

/// A vehicle at least this wide is a truck or a bus, one narrower a car or a van, m: the
/// typical widths are 1.84 and 2.0 m against 2.5 and 2.55 m, and a width shows whole
/// even when the frame's border cuts the vehicle's length.
pub const BIG_VEHICLE_MIN_WIDTH_M: f64 = 2.3;

/// No vehicle narrower than [`BIG_VEHICLE_MIN_WIDTH_M`] is longer, m (a van is 5.5 m
/// typical): how far a box of a car or a van may be completed.
pub const SMALL_VEHICLE_MAX_LENGTH_M: f64 = 6.2;

/// A wide vehicle cut by the frame's border is a bus when more than this much of it
/// shows, m: more than a truck's typical 9 m.
pub const VISIBLE_BUS_MIN_LENGTH_M: f64 = 9.5;

/// A narrow vehicle cut by the frame's border is a van when more than this much of it
/// shows, m: more than a car's typical 4.6 m, short of a van's 5.5.
pub const VISIBLE_VAN_MIN_LENGTH_M: f64 = 5.2;

/// A vehicle this long or longer is a bus, m (12 m typical, trucks 9).
pub const BUS_MIN_LENGTH_M: f64 = 10.7;

/// A vehicle this long or longer (and shorter than a bus) is a truck, m.
pub const TRUCK_MIN_LENGTH_M: f64 = 6.6;

/// A vehicle shorter than this and narrower than [`MOTORCYCLE_MAX_WIDTH_M`] is a
/// motorcycle, m (2.1 x 0.8 m typical).
pub const MOTORCYCLE_MAX_LENGTH_M: f64 = 2.8;

/// See [`MOTORCYCLE_MAX_LENGTH_M`], m.
pub const MOTORCYCLE_MAX_WIDTH_M: f64 = 1.2;

/// A vehicle this long or longer (short of a truck) is a van, m (5.5 m typical, cars
/// 4.6)...
pub const VAN_MIN_LENGTH_M: f64 = 5.15;

/// ...and so is one this long or longer that is at least [`WIDE_VAN_MIN_WIDTH_M`] wide, m.
pub const WIDE_VAN_MIN_LENGTH_M: f64 = 4.85;

/// See [`WIDE_VAN_MIN_LENGTH_M`], m (vans 2.0 m wide, cars 1.84).
pub const WIDE_VAN_MIN_WIDTH_M: f64 = 1.97;

/// The typical footprint (length, width) of a class, m: what completes a box cut by the
/// image border, and what the size classifier compares with.
pub fn typical_size_m(class: VehicleClass) -> (f64, f64) {
    match class {
        VehicleClass::Car => (4.6, 1.84),
        VehicleClass::Van => (5.5, 2.0),
        VehicleClass::Truck => (9.0, 2.5),
        VehicleClass::Bus => (12.0, 2.55),
        VehicleClass::Motorcycle => (2.1, 0.8),
    }
}

/// The class of a vehicle from its footprint, m: buses and trucks by length alone (a
/// measured width can lose the dark window bands along a bus's sides), vans from cars by
/// length and width together.
pub fn class_from_size(length_m: f64, width_m: f64) -> VehicleClass {
    if length_m >= BUS_MIN_LENGTH_M {
        VehicleClass::Bus
    } else if length_m >= TRUCK_MIN_LENGTH_M {
        VehicleClass::Truck
    } else if length_m < MOTORCYCLE_MAX_LENGTH_M && width_m < MOTORCYCLE_MAX_WIDTH_M {
        VehicleClass::Motorcycle
    } else if length_m >= VAN_MIN_LENGTH_M
        || (length_m >= WIDE_VAN_MIN_LENGTH_M && width_m >= WIDE_VAN_MIN_WIDTH_M)
    {
        VehicleClass::Van
    } else {
        VehicleClass::Car
    }
}

/// The class of a vehicle cut by the frame's border, from what shows of it, m: the width
/// shows whole and tells big from small ([`BIG_VEHICLE_MIN_WIDTH_M`]); the visible
/// length is only a lower bound on the vehicle's, so it tells a bus from a truck, or a
/// van from a car, only when it is longer than the shorter class can be.
pub fn class_from_visible_size(visible_length_m: f64, width_m: f64) -> VehicleClass {
    if width_m >= BIG_VEHICLE_MIN_WIDTH_M {
        if visible_length_m > VISIBLE_BUS_MIN_LENGTH_M {
            VehicleClass::Bus
        } else {
            VehicleClass::Truck
        }
    } else if visible_length_m > VISIBLE_VAN_MIN_LENGTH_M {
        VehicleClass::Van
    } else {
        VehicleClass::Car
    }
}

/// The footprint (length, width) of a vehicle heading `heading_rad` whose axis-aligned
/// bounding box is `box_w` x `box_h`: how an ONNX detector's boxes get their size once
/// the tracker knows the direction of travel (its smoothed velocity). The box of a
/// rectangle turned by θ is `L|cos θ| + W|sin θ|` wide and `L|sin θ| + W|cos θ|` high;
/// solved for L and W. `None` within 17° of a diagonal, where the two equations become
/// one (the tracker takes the size from the track's other frames), or when the box is
/// inconsistent with the heading.
pub fn footprint_in_axis_box(box_w: f64, box_h: f64, heading_rad: f64) -> Option<(f64, f64)> {
    let (c, s) = (heading_rad.cos().abs(), heading_rad.sin().abs());
    let det = c * c - s * s;
    if det.abs() < 0.5 {
        return None;
    }
    let l = (box_w * c - box_h * s) / det;
    let w = (box_h * c - box_w * s) / det;
    (l > 0.0 && w > 0.0).then_some((l.max(w), l.min(w)))
}

/// The CSV header of [`write_csv`].
pub const CSV_HEADER: &str =
    "frame,x_ref_px,y_ref_px,axis_ref_rad,length_px,width_px,score,class,truncated,axis_aligned";

/// Writes detections as CSV (one row per detection, the header first).
pub fn write_csv(w: impl std::io::Write, detections: &[Detection]) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(w);
    for d in detections {
        w.serialize(d)?;
    }
    w.flush()?;
    Ok(())
}

/// Reads detections written by [`write_csv`].
pub fn read_csv(r: impl std::io::Read) -> csv::Result<Vec<Detection>> {
    csv::Reader::from_reader(r).deserialize().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det(axis: f64) -> Detection {
        Detection {
            frame: 3,
            x_ref_px: 100.0,
            y_ref_px: 50.0,
            axis_ref_rad: axis,
            length_px: 46.0,
            width_px: 18.0,
            score: 0.9,
            class: VehicleClass::Car,
            truncated: false,
            axis_aligned: false,
        }
    }

    #[test]
    fn axes_fold_into_half_turn() {
        for (a, want) in [
            (0.0, 0.0),
            (PI, 0.0),
            (3.0, 3.0 - PI),
            (-2.0, PI - 2.0),
            (1.0, 1.0),
        ] {
            assert!(
                (fold_axis(a) - want).abs() < 1e-12,
                "{a} -> {}",
                fold_axis(a)
            );
        }
        assert!((fold_axis(FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
        assert!((fold_axis(-FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn bounds_of_a_turned_box() {
        let (x0, y0, x1, y1) = det(FRAC_PI_2).bounds();
        assert!((x1 - x0 - 18.0).abs() < 1e-9 && (y1 - y0 - 46.0).abs() < 1e-9);
    }

    #[test]
    fn csv_round_trips() {
        let ds = vec![det(0.3), det(-1.2)];
        let mut buf = Vec::new();
        write_csv(&mut buf, &ds).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert_eq!(text.lines().next().unwrap(), CSV_HEADER);
        assert_eq!(read_csv(&buf[..]).unwrap(), ds);
    }

    #[test]
    fn footprints_from_axis_aligned_boxes() {
        for heading in [0.0, 0.2, -0.4, 2.9, FRAC_PI_2 + 0.3] {
            let d = Detection {
                axis_ref_rad: heading,
                ..det(0.0)
            };
            let (x0, y0, x1, y1) = d.bounds();
            let (l, w) = footprint_in_axis_box(x1 - x0, y1 - y0, heading).unwrap();
            assert!(
                (l - 46.0).abs() < 1e-6 && (w - 18.0).abs() < 1e-6,
                "{heading}: {l} {w}"
            );
        }
        assert_eq!(footprint_in_axis_box(40.0, 40.0, PI / 4.0), None);
    }

    #[test]
    fn classes_from_typical_sizes() {
        for c in [
            VehicleClass::Car,
            VehicleClass::Van,
            VehicleClass::Truck,
            VehicleClass::Bus,
            VehicleClass::Motorcycle,
        ] {
            let (l, w) = typical_size_m(c);
            assert_eq!(class_from_size(l, w), c);
        }
    }

    #[test]
    fn classes_of_vehicles_cut_by_the_border() {
        use VehicleClass::*;
        for (visible_m, width_m, want) in [
            // Wide: a bus once more shows than any truck has.
            (9.6, 2.5, Bus),
            (9.5, 2.5, Truck),
            (3.0, 2.55, Truck),
            (4.0, 2.3, Truck),
            // Narrow: a van once more shows than any car has.
            (5.3, 2.29, Van),
            (5.2, 2.0, Car),
            (2.5, 1.8, Car),
            // However long what shows, a narrow vehicle is no truck.
            (8.0, 2.0, Van),
        ] {
            assert_eq!(
                class_from_visible_size(visible_m, width_m),
                want,
                "{visible_m} x {width_m} m"
            );
        }
    }

    #[test]
    fn what_shows_of_a_typical_vehicle_past_its_rivals_gives_its_class() {
        for c in [
            VehicleClass::Car,
            VehicleClass::Van,
            VehicleClass::Truck,
            VehicleClass::Bus,
        ] {
            let (l, w) = typical_size_m(c);
            assert_eq!(class_from_visible_size(l, w), c);
        }
        // A narrow vehicle's length never exceeds what completion allows it.
        let (van_l, van_w) = typical_size_m(VehicleClass::Van);
        assert!(van_l < SMALL_VEHICLE_MAX_LENGTH_M && van_w < BIG_VEHICLE_MIN_WIDTH_M);
        let (bus_l, _) = typical_size_m(VehicleClass::Bus);
        assert!(bus_l < MAX_VEHICLE_LENGTH_M);
    }
}
