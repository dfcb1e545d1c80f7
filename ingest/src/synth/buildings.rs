//! The buildings of the static scene: flat roofs beside the roads, aligned with the
//! first arm or across it, each with its rim, rooftop units and shadow on the ground.

use super::scene::{
    SHADOW_LENGTH_SHARE, SUN_M_PER_M, SceneDraw, bgr, darken, fill, off_road, uniform_in,
};
use opencv::core::{Mat, Scalar};
use std::ops::Range;
use urbanflow::geometry::{Vec2, box_corners, convex_hull};

/// Tries at placing a building before the scene makes do with those placed.
const BUILDING_TRIES: usize = 400;

/// The most buildings a scene holds.
const MAX_BUILDINGS: usize = 18;

/// Where a building's centre may lie across the world, m (x, then y, from the centre).
const BUILDING_X_M: Range<f64> = -140.0..140.0;
const BUILDING_Y_M: Range<f64> = -90.0..90.0;

/// A building's length, m.
const BUILDING_LENGTH_M: Range<f64> = 14.0..34.0;

/// A building's width, m.
const BUILDING_WIDTH_M: Range<f64> = 11.0..24.0;

/// The share of buildings aligned with the first arm (the others lie across it).
const BUILDING_ALIGNED_SHARE: f64 = 0.5;

/// How far a building's corners and centre keep clear of the road and sidewalks, m.
const BUILDING_ROAD_CLEARANCE_M: f64 = 6.0;

/// Two buildings' centres lie at least this share of the sum of their half diagonals
/// apart: they may touch at the corners but not stand inside each other.
const BUILDING_SPACING_SHARE: f64 = 0.85;

/// A building's height, m (it sets the length of its shadow).
const BUILDING_HEIGHT_M: Range<f64> = 4.0..14.0;

/// The brightness a building's shadow leaves of the ground, share.
const BUILDING_SHADOW_SHARE: f64 = 0.6;

/// The roofs' colours, BGR levels: greys, tiles, tar and gravel.
const ROOF_BGR: [[f64; 3]; 5] = [
    [120.0, 120.0, 124.0],
    [70.0, 80.0, 150.0],
    [60.0, 62.0, 66.0],
    [170.0, 172.0, 170.0],
    [95.0, 105.0, 115.0],
];

/// The brightness of a roof's rim, share of its colour.
const ROOF_RIM_SHADE_SHARE: f64 = 0.8;

/// How much shorter and narrower the roof is than its rim, m.
const ROOF_RIM_M: f64 = 0.8;

/// Rooftop units on a roof: fewer than this many.
const ROOF_UNIT_CHOICES: usize = 4;

/// Where a rooftop unit's centre lies from the roof's, share of its length and width.
const ROOF_UNIT_PLACE_SHARE: Range<f64> = -0.3..0.3;

/// A rooftop unit's length, m.
const ROOF_UNIT_LENGTH_M: Range<f64> = 1.2..2.5;

/// A rooftop unit's width, m.
const ROOF_UNIT_WIDTH_M: Range<f64> = 1.0..2.0;

/// The rooftop units' colour, BGR levels.
const ROOF_UNIT_BGR: [f64; 3] = [185.0, 188.0, 190.0];

/// A building placed on the ground: its centre and half its diagonal, m.
struct Footprint {
    center: Vec2,
    half_diag_m: f64,
}

/// A building's footprint, as drawn.
struct Building {
    center: Vec2,
    heading_rad: f64,
    length_m: f64,
    width_m: f64,
    corners: [Vec2; 4],
}

/// Buildings with flat roofs off the road, and their shadows on the ground.
pub(super) fn draw_buildings(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<()> {
    let mut placed: Vec<Footprint> = Vec::new();
    let rot = d.layout.arms[0].heading_rad();
    for _ in 0..BUILDING_TRIES {
        if placed.len() >= MAX_BUILDINGS {
            break;
        }
        let c = Vec2::new(
            uniform_in(&mut d.rng, BUILDING_X_M),
            uniform_in(&mut d.rng, BUILDING_Y_M),
        );
        let (len, wid) = (
            uniform_in(&mut d.rng, BUILDING_LENGTH_M),
            uniform_in(&mut d.rng, BUILDING_WIDTH_M),
        );
        let ang = rot
            + if d.rng.chance(BUILDING_ALIGNED_SHARE) {
                0.0
            } else {
                std::f64::consts::FRAC_PI_2
            };
        let corners = box_corners(c, ang, len, wid);
        let half_diag = 0.5 * len.hypot(wid);
        if !corners
            .iter()
            .chain(std::iter::once(&c))
            .all(|p| off_road(d.layout, *p, BUILDING_ROAD_CLEARANCE_M))
            || placed.iter().any(|q| {
                (q.center - c).norm() < (q.half_diag_m + half_diag) * BUILDING_SPACING_SHARE
            })
        {
            continue;
        }
        placed.push(Footprint {
            center: c,
            half_diag_m: half_diag,
        });
        let building = Building {
            center: c,
            heading_rad: ang,
            length_m: len,
            width_m: wid,
            corners,
        };
        draw_building(d, canvas, &building)?;
    }
    Ok(())
}

/// One building: its shadow, its roof within a rim, and its rooftop units.
fn draw_building(d: &mut SceneDraw, canvas: &mut Mat, b: &Building) -> opencv::Result<()> {
    let (c, ang, len, wid) = (b.center, b.heading_rad, b.length_m, b.width_m);
    let corners = b.corners;
    let height = uniform_in(&mut d.rng, BUILDING_HEIGHT_M);
    let shadow: Vec<Vec2> = corners
        .iter()
        .map(|p| p + SUN_M_PER_M * height * SHADOW_LENGTH_SHARE)
        .collect();
    let mut hull = corners.to_vec();
    hull.extend(shadow.iter().copied());
    darken(canvas, &d.frame, &convex_hull(&hull), BUILDING_SHADOW_SHARE)?;
    let rc = ROOF_BGR[d.rng.below(ROOF_BGR.len())];
    fill(
        canvas,
        &d.frame,
        &corners,
        Scalar::new(
            rc[0] * ROOF_RIM_SHADE_SHARE,
            rc[1] * ROOF_RIM_SHADE_SHARE,
            rc[2] * ROOF_RIM_SHADE_SHARE,
            0.0,
        ),
    )?;
    let inner = box_corners(c, ang, len - ROOF_RIM_M, wid - ROOF_RIM_M);
    fill(canvas, &d.frame, &inner, bgr(rc))?;
    for _ in 0..d.rng.below(ROOF_UNIT_CHOICES) {
        let u = Vec2::new(
            uniform_in(&mut d.rng, ROOF_UNIT_PLACE_SHARE) * len,
            uniform_in(&mut d.rng, ROOF_UNIT_PLACE_SHARE) * wid,
        );
        let (s, cs) = ang.sin_cos();
        let p = c + Vec2::new(u.x * cs - u.y * s, u.x * s + u.y * cs);
        let unit_box = box_corners(
            p,
            ang,
            uniform_in(&mut d.rng, ROOF_UNIT_LENGTH_M),
            uniform_in(&mut d.rng, ROOF_UNIT_WIDTH_M),
        );
        fill(canvas, &d.frame, &unit_box, bgr(ROOF_UNIT_BGR))?;
    }
    Ok(())
}
