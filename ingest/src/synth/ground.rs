//! The ground of the static scene: grass with worn patches, the sidewalks and the
//! carriageway with its curb, and the asphalt's wear (repairs, stains where cars wait,
//! cracks).

use super::scene::{
    SceneDraw, Texture, bgr, darken, fill, road_polys, stripe, texture, uniform_in,
};
use opencv::core::{self, Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use std::ops::Range;
use urbanflow::geometry::{Vec2, box_corners, convex_hull, unit};

/// The grass and soil around the roads.
const GRASS: Texture = Texture {
    base_bgr: [72.0, 112.0, 92.0],
    blotch_sd_levels: 10.0,
    grain_sd_levels: 7.0,
};

/// Worn and dry patches shading the grass.
const GRASS_PATCHES: usize = 60;

/// Where the grass patches' centres lie across the world, m (x, then y, from the
/// centre): the whole canvas of the largest scenario.
const GRASS_PATCH_X_M: Range<f64> = -150.0..150.0;
const GRASS_PATCH_Y_M: Range<f64> = -100.0..100.0;

/// A grass patch's radius, m.
const GRASS_PATCH_RADIUS_M: Range<f64> = 2.0..10.0;

/// The vertices of a grass patch's outline before its hull is taken.
const GRASS_PATCH_VERTICES: usize = 16;

/// Each vertex's distance from the patch centre, share of its radius: irregular blotches.
const GRASS_PATCH_JITTER_SHARE: Range<f64> = 0.7..1.15;

/// The brightness a patch leaves of the grass, share: darker (worn) or lighter (dry).
const GRASS_PATCH_SHADE_SHARE: Range<f64> = 0.86..1.12;

/// How far the sidewalks reach beyond the carriageway's edge, m.
const SIDEWALK_WIDTH_M: f64 = 2.8;

/// How far the carriageway reaches beyond the outer lanes' edges, m.
const CARRIAGEWAY_MARGIN_M: f64 = 0.3;

/// The sidewalks' paving.
const SIDEWALK: Texture = Texture {
    base_bgr: [162.0, 166.0, 168.0],
    blotch_sd_levels: 6.0,
    grain_sd_levels: 6.0,
};

/// The asphalt of the carriageway.
const ASPHALT: Texture = Texture {
    base_bgr: [86.0, 87.0, 90.0],
    blotch_sd_levels: 5.0,
    grain_sd_levels: 7.0,
};

/// The curb's width around the carriageway, px (dilations by one pixel).
const CURB_WIDTH_PX: i32 = 2;

/// The curb's colour, BGR levels.
const CURB_BGR: [f64; 3] = [118.0, 120.0, 122.0];

/// Repaired patches of asphalt, anywhere on the arms.
const REPAIRS: usize = 60;

/// Standard deviation of a repair's heading about its arm's, rad.
const REPAIR_HEADING_SD_RAD: f64 = 0.1;

/// A repair's length along its arm, m.
const REPAIR_LENGTH_M: Range<f64> = 1.5..7.0;

/// A repair's width across its arm, m.
const REPAIR_WIDTH_M: Range<f64> = 0.8..3.0;

/// A repair's grey, levels: fresh (dark) to faded (light) asphalt.
const REPAIR_GREY_LEVELS: Range<f64> = 62.0..112.0;

/// How much redder than grey a repair is, levels.
const REPAIR_RED_LIFT_LEVELS: f64 = 2.0;

/// Oil stains in each entry lane, one per waiting car.
const STAINS_PER_LANE: usize = 6;

/// Where the first stain lies past the stop line, m.
const STAIN_FIRST_M: f64 = 1.5;

/// Spacing of the stains along the lane, m: a waiting car's length and gap.
const STAIN_SPACING_M: f64 = 6.5;

/// How far past its place along the lane a stain may lie, m.
const STAIN_JITTER_M: Range<f64> = 0.0..2.0;

/// Standard deviation of a stain's offset from the lane's centre, m.
const STAIN_OFFSET_SD_M: f64 = 0.2;

/// A stain's length along the lane, m.
const STAIN_LENGTH_M: Range<f64> = 0.8..1.8;

/// A stain's width across the lane, m.
const STAIN_WIDTH_M: Range<f64> = 0.5..1.0;

/// The brightness a stain leaves of the asphalt, share.
const STAIN_SHADE_SHARE: Range<f64> = 0.75..0.9;

/// Cracks in the asphalt, anywhere on the arms.
const CRACKS: usize = 50;

/// The fewest segments of a crack.
const CRACK_MIN_SEGMENTS: usize = 3;

/// How many more segment counts a crack may have (uniform over this many).
const CRACK_SEGMENT_CHOICES: usize = 8;

/// Standard deviation of a crack's turn between segments, rad.
const CRACK_TURN_SD_RAD: f64 = 0.5;

/// A crack segment's length, m.
const CRACK_SEGMENT_M: Range<f64> = 0.4..1.5;

/// A crack's width, m.
const CRACK_WIDTH_M: f64 = 0.08;

/// A crack's colour, BGR levels.
const CRACK_BGR: [f64; 3] = [52.0, 52.0, 55.0];

/// The ground under everything: grass with worn and dry patches.
pub(super) fn draw_grass(d: &mut SceneDraw) -> opencv::Result<Mat> {
    let mut canvas = texture(d.frame.size, &GRASS, &mut d.cv_rng)?;
    // Irregular blotches that shade the grass texture.
    for _ in 0..GRASS_PATCHES {
        let c = Vec2::new(
            uniform_in(&mut d.rng, GRASS_PATCH_X_M),
            uniform_in(&mut d.rng, GRASS_PATCH_Y_M),
        );
        let r = uniform_in(&mut d.rng, GRASS_PATCH_RADIUS_M);
        let blotch: Vec<Vec2> = (0..GRASS_PATCH_VERTICES)
            .map(|k| {
                c + unit(k as f64 * std::f64::consts::TAU / GRASS_PATCH_VERTICES as f64)
                    * (r * uniform_in(&mut d.rng, GRASS_PATCH_JITTER_SHARE))
            })
            .collect();
        darken(
            &mut canvas,
            &d.frame,
            &convex_hull(&blotch),
            uniform_in(&mut d.rng, GRASS_PATCH_SHADE_SHARE),
        )?;
    }
    Ok(canvas)
}

/// Sidewalks, then the curb and the carriageway on top; the carriageway's mask (255 on
/// the road, canvas pixels).
pub(super) fn draw_pavement(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<Mat> {
    let size = d.frame.size;
    let mut walk_mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
    for p in road_polys(d.layout, SIDEWALK_WIDTH_M) {
        fill(&mut walk_mask, &d.frame, &p, Scalar::all(255.0))?;
    }
    let walk = texture(size, &SIDEWALK, &mut d.cv_rng)?;
    walk.copy_to_masked(canvas, &walk_mask)?;
    let mut road_mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
    for p in road_polys(d.layout, CARRIAGEWAY_MARGIN_M) {
        fill(&mut road_mask, &d.frame, &p, Scalar::all(255.0))?;
    }
    let asphalt = texture(size, &ASPHALT, &mut d.cv_rng)?;
    let mut curb = Mat::default();
    imgproc::dilate(
        &road_mask,
        &mut curb,
        &Mat::default(),
        Point::new(-1, -1),
        CURB_WIDTH_PX,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    canvas.set_to(&bgr(CURB_BGR), &curb)?;
    asphalt.copy_to_masked(canvas, &road_mask)?;
    Ok(road_mask)
}

/// Repairs, stains and cracks on the asphalt.
pub(super) fn draw_wear(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<()> {
    draw_repairs(d, canvas)?;
    draw_stains(d, canvas)?;
    draw_cracks(d, canvas)
}

/// Patches of newer or older asphalt anywhere on the arms.
fn draw_repairs(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<()> {
    let layout = d.layout;
    for _ in 0..REPAIRS {
        let arm = &layout.arms[d.rng.below(layout.arms.len())];
        let r = d.rng.uniform(0.0, layout.r_far);
        let off = d.rng.uniform(-arm.out_width(), arm.in_width());
        let c = arm.point(r, off);
        let patch = box_corners(
            c,
            arm.heading_rad() + d.rng.gauss(0.0, REPAIR_HEADING_SD_RAD),
            uniform_in(&mut d.rng, REPAIR_LENGTH_M),
            uniform_in(&mut d.rng, REPAIR_WIDTH_M),
        );
        let g = uniform_in(&mut d.rng, REPAIR_GREY_LEVELS);
        fill(
            canvas,
            &d.frame,
            &patch,
            Scalar::new(g, g, g + REPAIR_RED_LIFT_LEVELS, 0.0),
        )?;
    }
    Ok(())
}

/// Oil stains where cars wait in the entry lanes, one row per lane.
fn draw_stains(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<()> {
    let layout = d.layout;
    for arm in &layout.arms {
        for lane in 1..=arm.spec.lanes_in {
            for k in 0..STAINS_PER_LANE {
                let c = arm.point(
                    arm.r_stop
                        + STAIN_FIRST_M
                        + k as f64 * STAIN_SPACING_M
                        + uniform_in(&mut d.rng, STAIN_JITTER_M),
                    arm.in_lane_offset(lane) + d.rng.gauss(0.0, STAIN_OFFSET_SD_M),
                );
                let stain = box_corners(
                    c,
                    arm.heading_rad(),
                    uniform_in(&mut d.rng, STAIN_LENGTH_M),
                    uniform_in(&mut d.rng, STAIN_WIDTH_M),
                );
                darken(
                    canvas,
                    &d.frame,
                    &stain,
                    uniform_in(&mut d.rng, STAIN_SHADE_SHARE),
                )?;
            }
        }
    }
    Ok(())
}

/// Cracks: random walks of short dark segments anywhere on the arms.
fn draw_cracks(d: &mut SceneDraw, canvas: &mut Mat) -> opencv::Result<()> {
    let layout = d.layout;
    for _ in 0..CRACKS {
        let arm = &layout.arms[d.rng.below(layout.arms.len())];
        let mut p = arm.point(
            d.rng.uniform(0.0, layout.r_far),
            d.rng.uniform(-arm.out_width(), arm.in_width()),
        );
        let mut dir = d.rng.uniform(0.0, std::f64::consts::TAU);
        for _ in 0..d.rng.below(CRACK_SEGMENT_CHOICES) + CRACK_MIN_SEGMENTS {
            dir += d.rng.gauss(0.0, CRACK_TURN_SD_RAD);
            let q = p + unit(dir) * uniform_in(&mut d.rng, CRACK_SEGMENT_M);
            fill(
                canvas,
                &d.frame,
                &stripe(p, q, CRACK_WIDTH_M),
                bgr(CRACK_BGR),
            )?;
            p = q;
        }
    }
    Ok(())
}
