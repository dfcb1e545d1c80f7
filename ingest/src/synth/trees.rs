//! The trees of the static scene: crowns of overlapping green disks with leaf texture,
//! along the sidewalks and overhanging the outer lanes, with their shadows; each crown
//! is also kept as a sprite so that it can be drawn again over the vehicles beneath.

use super::layout::Arm;
use super::scene::{
    SUN_M_PER_M, SceneDraw, Texture, TreeSprite, circle_poly, darken, disk, texture, uniform_in,
};
use opencv::core::{self, Mat, Rect, Scalar};
use opencv::prelude::*;
use std::ops::Range;
use urbanflow::geometry::{Vec2, unit};

/// The share of trees on the entry side of their arm (the others stand on the exit
/// side).
const TREE_ENTRY_SIDE_SHARE: f64 = 0.5;

/// A crown's radius, m.
const CROWN_RADIUS_M: Range<f64> = 2.6..4.2;

/// The nearest a tree stands past its arm's stop radius, m.
const TREE_NEAREST_PAST_STOP_M: f64 = 10.0;

/// The farthest a tree may stand, share of the layout's far radius: trees stay in the
/// picture.
const TREE_FARTHEST_SHARE: f64 = 0.55;

/// The farthest a tree may stand past its arm's stop radius at the least, m (where the
/// far share would leave no room).
const TREE_FARTHEST_PAST_STOP_M: f64 = 12.0;

/// How far outside the carriageway's edge a trunk stands, m.
const TRUNK_OUTSIDE_EDGE_M: Range<f64> = 0.8..2.2;

/// The height a crown casts its shadow from, m.
const CROWN_SHADOW_HEIGHT_M: f64 = 2.5;

/// A crown shadow's radius, share of the crown's.
const CROWN_SHADOW_RADIUS_SHARE: f64 = 1.05;

/// The brightness a crown's shadow leaves of the ground, share.
const CROWN_SHADOW_SHARE: f64 = 0.62;

/// The smaller disks around a crown's central one.
const CROWN_LOBES: usize = 6;

/// A lobe's distance from the crown's centre, share of the crown's radius.
const LOBE_OFFSET_SHARE: Range<f64> = 0.3..0.6;

/// A lobe's radius, share of the crown's.
const LOBE_RADIUS_SHARE: Range<f64> = 0.35..0.6;

/// A lobe's brightness, share of the crown's colour.
const LOBE_SHADE_SHARE: Range<f64> = 0.85..1.25;

/// The crowns' colour, BGR levels.
const CROWN_BGR: [f64; 3] = [38.0, 96.0, 58.0];

/// A crown sprite's half side, share of the crown's radius (lobes reach beyond it).
const SPRITE_HALF_SIDE_SHARE: f64 = 1.6;

/// What a crown sprite's half side has besides its share of the radius, px (the
/// anti-aliased rim).
const SPRITE_MARGIN_PX: i32 = 3;

/// The leaves' texture inside the crowns: grain alone, added to the crown's colour.
const LEAVES: Texture = Texture {
    base_bgr: [0.0, 0.0, 0.0],
    blotch_sd_levels: 0.0,
    grain_sd_levels: 14.0,
};

/// The scene's trees: where they hide the ground, and their crowns as sprites.
pub(super) struct Trees {
    /// 255 where a crown hides the ground (canvas pixels).
    pub mask: Mat,
    pub sprites: Vec<TreeSprite>,
}

/// A tree's crown in the world.
struct Crown {
    center: Vec2,
    radius_m: f64,
}

/// One disk of a crown.
struct Lobe {
    center: Vec2,
    radius_m: f64,
}

/// `n_trees` trees, taking the arms in turn, drawn onto `canvas` with their shadows.
pub(super) fn draw_trees(
    d: &mut SceneDraw,
    canvas: &mut Mat,
    n_trees: usize,
) -> opencv::Result<Trees> {
    let layout = d.layout;
    let mut tree_layer = canvas.clone();
    let mut tree_mask = Mat::new_size_with_default(d.frame.size, core::CV_8UC1, Scalar::all(0.0))?;
    let mut tree_rects = Vec::new();
    for t in 0..n_trees {
        let arm = &layout.arms[t % layout.arms.len()];
        let crown = place_crown(d, arm);
        for img in [&mut *canvas, &mut tree_layer] {
            darken(
                img,
                &d.frame,
                &circle_poly(
                    crown.center + SUN_M_PER_M * CROWN_SHADOW_HEIGHT_M,
                    crown.radius_m * CROWN_SHADOW_RADIUS_SHARE,
                ),
                CROWN_SHADOW_SHARE,
            )?;
        }
        draw_crown(d, &crown, &mut tree_layer, &mut tree_mask)?;
        if let Some(rect) = sprite_rect(d, &crown) {
            tree_rects.push(rect);
        }
    }
    // Leaf texture inside the crowns.
    let leaves = texture(d.frame.size, &LEAVES, &mut d.cv_rng)?;
    let mut leaves_signed = Mat::default();
    leaves.convert_to(&mut leaves_signed, core::CV_8UC3, 1.0, 0.0)?;
    let mut textured = Mat::default();
    core::add(&tree_layer, &leaves_signed, &mut textured, &tree_mask, -1)?;
    textured.copy_to_masked(canvas, &tree_mask)?;
    let mut sprites = Vec::new();
    for rect in tree_rects {
        sprites.push(TreeSprite {
            rect,
            pixels: Mat::roi(canvas, rect)?.try_clone()?,
            mask: Mat::roi(&tree_mask, rect)?.try_clone()?,
        });
    }
    Ok(Trees {
        mask: tree_mask,
        sprites,
    })
}

/// Where a tree beside `arm` stands and how large its crown is.
fn place_crown(d: &mut SceneDraw, arm: &Arm) -> Crown {
    let side_in = d.rng.chance(TREE_ENTRY_SIDE_SHARE);
    let edge = if side_in {
        arm.in_width()
    } else {
        -arm.out_width()
    };
    let out = if side_in { 1.0 } else { -1.0 };
    let radius = uniform_in(&mut d.rng, CROWN_RADIUS_M);
    let r_along = d.rng.uniform(
        arm.r_stop + TREE_NEAREST_PAST_STOP_M,
        (d.layout.r_far * TREE_FARTHEST_SHARE).max(arm.r_stop + TREE_FARTHEST_PAST_STOP_M),
    );
    let c = arm.point(
        r_along,
        edge + out * uniform_in(&mut d.rng, TRUNK_OUTSIDE_EDGE_M),
    );
    Crown {
        center: c,
        radius_m: radius,
    }
}

/// A crown's central disk and its lobes onto the tree layer and the tree mask.
fn draw_crown(
    d: &mut SceneDraw,
    crown: &Crown,
    tree_layer: &mut Mat,
    tree_mask: &mut Mat,
) -> opencv::Result<()> {
    let (c, radius) = (crown.center, crown.radius_m);
    let mut lobes = vec![Lobe {
        center: c,
        radius_m: radius,
    }];
    for _ in 0..CROWN_LOBES {
        let off = unit(d.rng.uniform(0.0, std::f64::consts::TAU))
            * uniform_in(&mut d.rng, LOBE_OFFSET_SHARE)
            * radius;
        lobes.push(Lobe {
            center: c + off,
            radius_m: radius * uniform_in(&mut d.rng, LOBE_RADIUS_SHARE),
        });
    }
    for (k, lobe) in lobes.iter().enumerate() {
        let g = if k == 0 {
            1.0
        } else {
            uniform_in(&mut d.rng, LOBE_SHADE_SHARE)
        };
        let color = Scalar::new(CROWN_BGR[0] * g, CROWN_BGR[1] * g, CROWN_BGR[2] * g, 0.0);
        disk(tree_layer, &d.frame, lobe.center, lobe.radius_m, color)?;
        disk(
            tree_mask,
            &d.frame,
            lobe.center,
            lobe.radius_m,
            Scalar::all(255.0),
        )?;
    }
    Ok(())
}

/// The canvas rectangle a crown's sprite covers, if it is on the canvas.
fn sprite_rect(d: &SceneDraw, crown: &Crown) -> Option<Rect> {
    let frame = &d.frame;
    let p = frame.canvas_from_world(crown.center);
    let rp = (crown.radius_m * SPRITE_HALF_SIDE_SHARE * frame.px_per_m()) as i32 + SPRITE_MARGIN_PX;
    let rect = Rect::new(p.x as i32 - rp, p.y as i32 - rp, 2 * rp, 2 * rp) & frame.bounds();
    (rect.width > 0 && rect.height > 0).then_some(rect)
}
