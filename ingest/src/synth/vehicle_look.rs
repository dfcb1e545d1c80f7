//! How a vehicle looks from above, class by class: its shadow, a body with darker sides
//! and a lit top, and the windows, roofs, cab and box that tell the classes apart.

use super::render::Sprite;
use super::scene::{CanvasFrame, SHADOW_LENGTH_SHARE, SUN_M_PER_M, bgr, darken, fill};
use super::traffic::Body;
use opencv::core::{Mat, Rect, Scalar};
use urbanflow::geometry::{Vec2, convex_hull, left_normal, unit};
use urbanflow::types::VehicleClass;

/// A car's height, m (it sets the length of its shadow).
const CAR_HEIGHT_M: f64 = 1.45;
/// A van's height, m.
const VAN_HEIGHT_M: f64 = 2.1;
/// A truck's height, m.
const TRUCK_HEIGHT_M: f64 = 3.2;
/// A bus's height, m.
const BUS_HEIGHT_M: f64 = 3.1;
/// A motorcycle's height with its rider, m.
const MOTORCYCLE_HEIGHT_M: f64 = 1.2;

/// The brightness a vehicle's shadow leaves of the ground, share.
const VEHICLE_SHADOW_SHARE: f64 = 0.5;

/// The chamfer of a vehicle's outline, m: rounded corners as seen from above.
const BODY_CHAMFER_M: f64 = 0.35;

/// The brightness of a vehicle's outline (its sides, seen at a slant), share of its
/// colour.
const BODY_EDGE_SHADE_SHARE: f64 = 0.78;

/// How much shorter than the outline the lit top of the body is at each end, m.
const BODY_TOP_END_INSET_M: f64 = 0.06;

/// How much narrower than the outline the lit top of the body is on each side, m.
const BODY_TOP_SIDE_INSET_M: f64 = 0.07;

/// The chamfer of the lit top of the body, m.
const BODY_TOP_CHAMFER_M: f64 = 0.3;

/// Tinted glass, BGR levels.
const GLASS_BGR: [f64; 3] = [38.0, 36.0, 34.0];

/// Where a car's (or a motorcycle's) windows and roof lie. Lengths along the vehicle
/// are shares of its length from its centre (ahead positive); insets are from its side,
/// m.
struct CarLook {
    /// The windscreen's front edge, share of the length ahead of the centre.
    windscreen_front_share: f64,
    /// The windscreen's rear edge (the roof's front), share of the length ahead of the
    /// centre.
    roof_front_share: f64,
    /// The rear window's front edge (the roof's rear), share of the length behind the
    /// centre.
    roof_rear_share: f64,
    /// The rear window's rear edge, share of the length behind the centre.
    rear_window_end_share: f64,
    windscreen_inset_m: f64,
    windscreen_chamfer_m: f64,
    rear_window_inset_m: f64,
    rear_window_chamfer_m: f64,
    /// The roof's gap to the windows at each end, m.
    roof_gap_m: f64,
    roof_inset_m: f64,
    roof_chamfer_m: f64,
    /// The roof's brightness on even styles, share of the body colour.
    roof_light_share: f64,
    /// The roof's brightness on odd styles, share of the body colour.
    roof_dark_share: f64,
    /// The style that has a sunroof.
    sunroof_style: u32,
    /// The sunroof's rear and front edges from the centre, m.
    sunroof_rear_m: f64,
    sunroof_front_m: f64,
    sunroof_inset_m: f64,
    sunroof_chamfer_m: f64,
}

const CAR: CarLook = CarLook {
    windscreen_front_share: 0.20,
    roof_front_share: 0.06,
    roof_rear_share: 0.26,
    rear_window_end_share: 0.36,
    windscreen_inset_m: 0.12,
    windscreen_chamfer_m: 0.1,
    rear_window_inset_m: 0.16,
    rear_window_chamfer_m: 0.08,
    roof_gap_m: 0.05,
    roof_inset_m: 0.2,
    roof_chamfer_m: 0.12,
    roof_light_share: 1.06,
    roof_dark_share: 0.92,
    sunroof_style: 3,
    sunroof_rear_m: -0.35,
    sunroof_front_m: 0.25,
    sunroof_inset_m: 0.45,
    sunroof_chamfer_m: 0.05,
};

/// Where a van's windscreen and roof lie: shares of its length from its centre (ahead
/// positive), insets from its side in m.
struct VanLook {
    windscreen_rear_share: f64,
    windscreen_front_share: f64,
    windscreen_inset_m: f64,
    windscreen_chamfer_m: f64,
    /// The roof's rear edge, share of the length behind the centre.
    roof_rear_share: f64,
    roof_front_share: f64,
    roof_inset_m: f64,
    roof_chamfer_m: f64,
    /// The roof's brightness, share of the body colour.
    roof_shade_share: f64,
}

const VAN: VanLook = VanLook {
    windscreen_rear_share: 0.32,
    windscreen_front_share: 0.44,
    windscreen_inset_m: 0.12,
    windscreen_chamfer_m: 0.1,
    roof_rear_share: 0.46,
    roof_front_share: 0.3,
    roof_inset_m: 0.15,
    roof_chamfer_m: 0.1,
    roof_shade_share: 1.04,
};

/// What a truck looks like from above: a cab at the front and a ribbed box behind.
/// Lengths are in m from its ends or from the cab's rear; insets from its side, m.
struct TruckLook {
    /// The cab's length from the front, m (the box ends behind it).
    cab_m: f64,
    /// The cab roof's gap to the cab's rear, m.
    cab_roof_gap_m: f64,
    /// The windscreen's rear edge from the front, m (the cab roof ends there).
    windscreen_from_front_m: f64,
    /// The windscreen's front edge from the front, m.
    windscreen_end_m: f64,
    cab_roof_inset_m: f64,
    cab_roof_chamfer_m: f64,
    /// The cab roof's brightness, share of the body colour.
    cab_roof_shade_share: f64,
    windscreen_inset_m: f64,
    windscreen_chamfer_m: f64,
    /// The box's colour, BGR levels.
    box_bgr: [u8; 3],
    /// The box's gap to the truck's rear, m.
    box_rear_gap_m: f64,
    /// The box's gap to the cab, m.
    box_cab_gap_m: f64,
    box_chamfer_m: f64,
    /// The first rib's distance from the truck's rear, m; the ribs stop this far short
    /// of the cab's rear.
    rib_end_gap_m: f64,
    rib_width_m: f64,
    rib_inset_m: f64,
    /// From one rib to the next, m.
    rib_pitch_m: f64,
    /// A rib's brightness, share of the box colour.
    rib_shade_share: f64,
}

const TRUCK: TruckLook = TruckLook {
    cab_m: 2.2,
    cab_roof_gap_m: 0.2,
    windscreen_from_front_m: 0.5,
    windscreen_end_m: 0.15,
    cab_roof_inset_m: 0.15,
    cab_roof_chamfer_m: 0.1,
    cab_roof_shade_share: 0.9,
    windscreen_inset_m: 0.2,
    windscreen_chamfer_m: 0.05,
    box_bgr: [222, 224, 226],
    box_rear_gap_m: 0.1,
    box_cab_gap_m: 0.3,
    box_chamfer_m: 0.05,
    rib_end_gap_m: 0.8,
    rib_width_m: 0.08,
    rib_inset_m: 0.05,
    rib_pitch_m: 1.2,
    rib_shade_share: 0.85,
};

/// What a bus looks like from above: a band of windows round a roof with two units.
/// Lengths are in m from its ends or shares of its length from its centre; insets
/// from its side, m.
struct BusLook {
    windows_rear_gap_m: f64,
    windows_front_gap_m: f64,
    windows_inset_m: f64,
    windows_chamfer_m: f64,
    roof_rear_gap_m: f64,
    roof_front_gap_m: f64,
    roof_inset_m: f64,
    roof_chamfer_m: f64,
    /// The rear edge of the rear roof unit, share of the length behind the centre.
    rear_unit_behind_share: f64,
    /// The rear edge of the front roof unit, share of the length ahead of the centre.
    front_unit_ahead_share: f64,
    unit_length_m: f64,
    unit_half_width_m: f64,
    unit_chamfer_m: f64,
    /// The roof units' colour, BGR levels.
    unit_bgr: [f64; 3],
}

const BUS: BusLook = BusLook {
    windows_rear_gap_m: 0.3,
    windows_front_gap_m: 0.4,
    windows_inset_m: 0.05,
    windows_chamfer_m: 0.05,
    roof_rear_gap_m: 0.35,
    roof_front_gap_m: 0.45,
    roof_inset_m: 0.32,
    roof_chamfer_m: 0.05,
    rear_unit_behind_share: 0.3,
    front_unit_ahead_share: 0.1,
    unit_length_m: 1.8,
    unit_half_width_m: 0.6,
    unit_chamfer_m: 0.1,
    unit_bgr: [170.0, 172.0, 175.0],
};

fn scale(c: [u8; 3], k: f64) -> Scalar {
    Scalar::new(
        (c[0] as f64 * k).min(255.0),
        (c[1] as f64 * k).min(255.0),
        (c[2] as f64 * k).min(255.0),
        0.0,
    )
}

/// A rectangle in the vehicle's own frame (x forward from the centre, y to the left),
/// with chamfered corners when `chamfer` > 0.
fn part(pos: Vec2, heading: f64, x0: f64, x1: f64, half_w: f64, chamfer: f64) -> Vec<Vec2> {
    let f = unit(heading);
    let l = left_normal(f);
    let at = |x: f64, y: f64| pos + f * x + l * y;
    if chamfer <= 0.0 {
        return vec![
            at(x1, half_w),
            at(x1, -half_w),
            at(x0, -half_w),
            at(x0, half_w),
        ];
    }
    let c = chamfer.min(half_w * 0.9).min((x1 - x0) * 0.45);
    vec![
        at(x1, half_w - c),
        at(x1, -half_w + c),
        at(x1 - c, -half_w),
        at(x0 + c, -half_w),
        at(x0, -half_w + c),
        at(x0, half_w - c),
        at(x0 + c, half_w),
        at(x1 - c, half_w),
    ]
}

/// One vehicle being drawn onto the working canvas: its pose and size, and where.
struct VehicleDraw<'a> {
    work: &'a mut Mat,
    frame: &'a CanvasFrame,
    pos: Vec2,
    heading_rad: f64,
    /// Half the vehicle's width, m.
    hw: f64,
    /// The vehicle's length, m.
    len: f64,
    body: &'a Body,
}

impl VehicleDraw<'_> {
    /// Fills a [`part`] of the vehicle (its own frame, m) with `color`.
    fn fill_part(
        &mut self,
        x0: f64,
        x1: f64,
        half_w: f64,
        chamfer: f64,
        color: Scalar,
    ) -> opencv::Result<()> {
        let pts = part(self.pos, self.heading_rad, x0, x1, half_w, chamfer);
        fill(self.work, self.frame, &pts, color)
    }

    /// The body: its darker outline and its lit top.
    fn body(&mut self, outline: &[Vec2]) -> opencv::Result<()> {
        let (hw, len, c) = (self.hw, self.len, self.body.color);
        fill(
            self.work,
            self.frame,
            outline,
            scale(c, BODY_EDGE_SHADE_SHARE),
        )?;
        self.fill_part(
            -len / 2.0 + BODY_TOP_END_INSET_M,
            len / 2.0 - BODY_TOP_END_INSET_M,
            hw - BODY_TOP_SIDE_INSET_M,
            BODY_TOP_CHAMFER_M,
            scale(c, 1.0),
        )
    }

    /// A car's or motorcycle's windscreen, rear window, roof and perhaps sunroof.
    fn car(&mut self) -> opencv::Result<()> {
        let (hw, len, c) = (self.hw, self.len, self.body.color);
        let glass = bgr(GLASS_BGR);
        let (x_ws, x_roof, x_rear, x_end) = (
            len * CAR.windscreen_front_share,
            len * CAR.roof_front_share,
            -len * CAR.roof_rear_share,
            -len * CAR.rear_window_end_share,
        );
        self.fill_part(
            x_roof,
            x_ws,
            hw - CAR.windscreen_inset_m,
            CAR.windscreen_chamfer_m,
            glass,
        )?;
        self.fill_part(
            x_end,
            x_rear,
            hw - CAR.rear_window_inset_m,
            CAR.rear_window_chamfer_m,
            glass,
        )?;
        let roof_k = if self.body.style % 2 == 0 {
            CAR.roof_light_share
        } else {
            CAR.roof_dark_share
        };
        self.fill_part(
            x_rear + CAR.roof_gap_m,
            x_roof - CAR.roof_gap_m,
            hw - CAR.roof_inset_m,
            CAR.roof_chamfer_m,
            scale(c, roof_k),
        )?;
        if self.body.style == CAR.sunroof_style {
            self.fill_part(
                CAR.sunroof_rear_m,
                CAR.sunroof_front_m,
                hw - CAR.sunroof_inset_m,
                CAR.sunroof_chamfer_m,
                glass,
            )?;
        }
        Ok(())
    }

    /// A van's windscreen and long roof.
    fn van(&mut self) -> opencv::Result<()> {
        let (hw, len, c) = (self.hw, self.len, self.body.color);
        self.fill_part(
            len * VAN.windscreen_rear_share,
            len * VAN.windscreen_front_share,
            hw - VAN.windscreen_inset_m,
            VAN.windscreen_chamfer_m,
            bgr(GLASS_BGR),
        )?;
        self.fill_part(
            -len * VAN.roof_rear_share,
            len * VAN.roof_front_share,
            hw - VAN.roof_inset_m,
            VAN.roof_chamfer_m,
            scale(c, VAN.roof_shade_share),
        )
    }

    /// A truck's cab roof, windscreen and ribbed box.
    fn truck(&mut self) -> opencv::Result<()> {
        let (hw, len, c) = (self.hw, self.len, self.body.color);
        let cab = len / 2.0 - TRUCK.cab_m;
        self.fill_part(
            cab + TRUCK.cab_roof_gap_m,
            len / 2.0 - TRUCK.windscreen_from_front_m,
            hw - TRUCK.cab_roof_inset_m,
            TRUCK.cab_roof_chamfer_m,
            scale(c, TRUCK.cab_roof_shade_share),
        )?;
        self.fill_part(
            len / 2.0 - TRUCK.windscreen_from_front_m,
            len / 2.0 - TRUCK.windscreen_end_m,
            hw - TRUCK.windscreen_inset_m,
            TRUCK.windscreen_chamfer_m,
            bgr(GLASS_BGR),
        )?;
        let box_c = TRUCK.box_bgr;
        self.fill_part(
            -len / 2.0 + TRUCK.box_rear_gap_m,
            cab - TRUCK.box_cab_gap_m,
            hw,
            TRUCK.box_chamfer_m,
            scale(box_c, 1.0),
        )?;
        let mut x = -len / 2.0 + TRUCK.rib_end_gap_m;
        while x < cab - TRUCK.rib_end_gap_m {
            self.fill_part(
                x,
                x + TRUCK.rib_width_m,
                hw - TRUCK.rib_inset_m,
                0.0,
                scale(box_c, TRUCK.rib_shade_share),
            )?;
            x += TRUCK.rib_pitch_m;
        }
        Ok(())
    }

    /// A bus's band of windows, its roof and the units on it.
    fn bus(&mut self) -> opencv::Result<()> {
        let (hw, len, c) = (self.hw, self.len, self.body.color);
        self.fill_part(
            -len / 2.0 + BUS.windows_rear_gap_m,
            len / 2.0 - BUS.windows_front_gap_m,
            hw - BUS.windows_inset_m,
            BUS.windows_chamfer_m,
            bgr(GLASS_BGR),
        )?;
        self.fill_part(
            -len / 2.0 + BUS.roof_rear_gap_m,
            len / 2.0 - BUS.roof_front_gap_m,
            hw - BUS.roof_inset_m,
            BUS.roof_chamfer_m,
            scale(c, 1.0),
        )?;
        for x in [
            -len * BUS.rear_unit_behind_share,
            len * BUS.front_unit_ahead_share,
        ] {
            self.fill_part(
                x,
                x + BUS.unit_length_m,
                BUS.unit_half_width_m,
                BUS.unit_chamfer_m,
                bgr(BUS.unit_bgr),
            )?;
        }
        Ok(())
    }
}

/// A vehicle's height, m: how long its shadow is.
fn height_m(class: VehicleClass) -> f64 {
    match class {
        VehicleClass::Car => CAR_HEIGHT_M,
        VehicleClass::Van => VAN_HEIGHT_M,
        VehicleClass::Truck => TRUCK_HEIGHT_M,
        VehicleClass::Bus => BUS_HEIGHT_M,
        VehicleClass::Motorcycle => MOTORCYCLE_HEIGHT_M,
    }
}

/// Draws one vehicle onto `work`: its shadow, then its body and its class's details;
/// the rectangle the shadow darkened, if any.
pub(super) fn draw_vehicle(
    work: &mut Mat,
    frame: &CanvasFrame,
    s: &Sprite,
) -> opencv::Result<Option<Rect>> {
    let b = s.body;
    let (h, hw, len) = (s.heading_rad, b.width_m / 2.0, b.length_m);
    let height = height_m(b.class);
    let shadow_off = SUN_M_PER_M * (height * SHADOW_LENGTH_SHARE);
    let outline = part(s.pos, h, -len / 2.0, len / 2.0, hw, BODY_CHAMFER_M);
    let mut shadow: Vec<Vec2> = outline.iter().map(|p| p + shadow_off).collect();
    shadow.extend(outline.iter().copied());
    let shadow = convex_hull(&shadow);
    let shadow_rect = darken(work, frame, &shadow, VEHICLE_SHADOW_SHARE)?;
    let mut v = VehicleDraw {
        work,
        frame,
        pos: s.pos,
        heading_rad: h,
        hw,
        len,
        body: b,
    };
    v.body(&outline)?;
    match b.class {
        VehicleClass::Car | VehicleClass::Motorcycle => v.car()?,
        VehicleClass::Van => v.van()?,
        VehicleClass::Truck => v.truck()?,
        VehicleClass::Bus => v.bus()?,
    }
    Ok(shadow_rect)
}
