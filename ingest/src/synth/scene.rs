//! The static world seen from above, rendered once per recording onto a canvas a margin
//! larger than the reference frame: asphalt with texture and repairs, lane and centre
//! lines, stop lines, crosswalks, sidewalks, grass, roofs with their shadows, and trees
//! whose crowns overhang the road (kept as sprites so they can hide vehicles).
//!
//! This module holds the canvas frame, the drawing primitives and the order in which the
//! layers are drawn ([`render_scene`]); each layer is drawn by its own module:
//! `ground` (grass, sidewalks, asphalt and its wear), `buildings`, `markings` and
//! `trees`, beside this one.

use super::layout::Layout;
use super::{buildings, ground, markings, trees};
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use std::ops::Range;
use urbanflow::geometry::{Vec2, WorldFromRef, left_normal, unit};
use urbanflow::rng::SimRng;

/// Sub-pixel bits for OpenCV drawing (coordinates in 1/16 px).
const SHIFT: i32 = 4;

/// Where shadows fall: their offset on the ground per metre of height, m per m (one sun
/// for the whole world, so that roofs, trees and vehicles agree).
pub const SUN_M_PER_M: Vec2 = Vec2::new(0.9, -0.7);

/// The share of [`SUN_M_PER_M`]'s offset that roofs and vehicles cast per metre of
/// height: a high sun, so that their shadows stay short beside them.
pub const SHADOW_LENGTH_SHARE: f64 = 0.35;

/// How far the roads, their sidewalks and their lines run past the layout's far radius,
/// m: beyond the canvas, so that no road ends inside the picture.
pub(super) const ROAD_BEYOND_FAR_M: f64 = 20.0;

/// The seed of the scene's own stream of the world's generator.
const SCENE_STREAM: u64 = 0x7363_656e;

/// Mixed into the seed for OpenCV's generator, which draws the textures.
const TEXTURE_SEED_MIX: u64 = 0x5EED_0F0F;

/// Side of the blur kernel that softens the scene, px.
const SOFTEN_KERNEL_PX: i32 = 3;

/// Standard deviation of the blur that softens the scene, px: real markings and edges
/// are never pixel-sharp.
const SOFTEN_SIGMA_PX: f64 = 0.6;

/// The pixels of a texture's smooth blotches: one random value per this many pixels
/// (each way), interpolated between.
const TEXTURE_BLOTCH_PX: i32 = 24;

/// Maps world metres to canvas pixels (the reference frame shifted by the margin).
#[derive(Debug, Clone, Copy)]
pub struct CanvasFrame {
    pub world: WorldFromRef,
    pub margin_px: i32,
    pub size: Size,
}

impl CanvasFrame {
    pub fn canvas_from_world(&self, p: Vec2) -> Vec2 {
        self.world.ref_from_world(p) + Vec2::new(self.margin_px as f64, self.margin_px as f64)
    }
    pub fn px_per_m(&self) -> f64 {
        1.0 / self.world.m_per_px
    }
    /// A world polygon as fixed-point canvas points for OpenCV.
    pub fn poly(&self, pts: &[Vec2]) -> Vector<Point> {
        let k = (1 << SHIFT) as f64;
        pts.iter()
            .map(|p| {
                let c = self.canvas_from_world(*p);
                Point::new((c.x * k).round() as i32, (c.y * k).round() as i32)
            })
            .collect()
    }
    pub fn bounds(&self) -> Rect {
        Rect::new(0, 0, self.size.width, self.size.height)
    }
}

/// A tree crown: its pixels and mask over a canvas rectangle.
pub struct TreeSprite {
    pub rect: Rect,
    pub pixels: Mat,
    pub mask: Mat,
}

/// The rendered static world.
pub struct Scene {
    pub frame: CanvasFrame,
    /// The empty world with trees, BGR.
    pub canvas: Mat,
    /// 255 where a tree crown hides the ground (canvas pixels).
    pub tree_mask: Mat,
    pub trees: Vec<TreeSprite>,
    /// 255 on the carriageway (canvas pixels).
    pub road_mask: Mat,
}

/// What each layer of the scene is drawn with: the world, the canvas frame and the two
/// generators, each drawn from in the order the layers are drawn (one draw more, fewer
/// or reordered changes every pixel after it).
pub(super) struct SceneDraw<'a> {
    pub layout: &'a Layout,
    pub frame: CanvasFrame,
    /// Places, sizes and shades of everything drawn.
    pub rng: SimRng,
    /// The noise of the textures.
    pub cv_rng: core::RNG,
}

/// A value uniform in `span` (one draw of `rng`).
pub(super) fn uniform_in(rng: &mut SimRng, span: Range<f64>) -> f64 {
    rng.uniform(span.start, span.end)
}

/// A BGR colour with 0..255 levels as an OpenCV scalar.
pub(super) fn bgr(c: [f64; 3]) -> Scalar {
    Scalar::new(c[0], c[1], c[2], 0.0)
}

pub fn fill(img: &mut Mat, frame: &CanvasFrame, pts: &[Vec2], color: Scalar) -> opencv::Result<()> {
    imgproc::fill_convex_poly(img, &frame.poly(pts), color, imgproc::LINE_AA, SHIFT)
}

/// A straight stripe of `width_m` from `a` to `b`.
pub(super) fn stripe(a: Vec2, b: Vec2, width_m: f64) -> [Vec2; 4] {
    let n = left_normal((b - a).normalize()) * (width_m / 2.0);
    [a + n, b + n, b - n, a - n]
}

pub(super) fn disk(
    img: &mut Mat,
    frame: &CanvasFrame,
    c: Vec2,
    r_m: f64,
    color: Scalar,
) -> opencv::Result<()> {
    let p = frame.canvas_from_world(c);
    let k = (1 << SHIFT) as f64;
    imgproc::circle(
        img,
        Point::new((p.x * k) as i32, (p.y * k) as i32),
        (r_m * frame.px_per_m() * k) as i32,
        color,
        -1,
        imgproc::LINE_AA,
        SHIFT,
    )
}

/// A surface's look: a base colour with smooth blotches and grain of normal noise.
pub(super) struct Texture {
    /// The mean colour, BGR levels.
    pub base_bgr: [f64; 3],
    /// Standard deviation of the smooth blotches, grey levels.
    pub blotch_sd_levels: f64,
    /// Standard deviation of the per-pixel grain, grey levels.
    pub grain_sd_levels: f64,
}

/// A BGR texture of `size`: `look`'s base plus smooth blotches and grain.
pub(super) fn texture(size: Size, look: &Texture, rng: &mut core::RNG) -> opencv::Result<Mat> {
    let base = look.base_bgr;
    let small = Size::new(
        (size.width / TEXTURE_BLOTCH_PX).max(2),
        (size.height / TEXTURE_BLOTCH_PX).max(2),
    );
    let mut low = Mat::new_size_with_default(small, core::CV_32FC1, Scalar::all(0.0))?;
    rng.fill(
        &mut low,
        core::RNG_NORMAL,
        &Scalar::all(0.0),
        &Scalar::all(look.blotch_sd_levels),
        false,
    )?;
    let mut low_big = Mat::default();
    imgproc::resize(&low, &mut low_big, size, 0.0, 0.0, imgproc::INTER_CUBIC)?;
    let mut grain = Mat::new_size_with_default(size, core::CV_32FC1, Scalar::all(0.0))?;
    rng.fill(
        &mut grain,
        core::RNG_NORMAL,
        &Scalar::all(0.0),
        &Scalar::all(look.grain_sd_levels),
        false,
    )?;
    let mut sum = Mat::default();
    core::add(&low_big, &grain, &mut sum, &core::no_array(), -1)?;
    let mut sum3 = Mat::default();
    imgproc::cvt_color(&sum, &mut sum3, imgproc::COLOR_GRAY2BGR, 0)?;
    let base_m = Mat::new_size_with_default(
        size,
        core::CV_32FC3,
        Scalar::new(base[0], base[1], base[2], 0.0),
    )?;
    let mut tex = Mat::default();
    core::add(&sum3, &base_m, &mut tex, &core::no_array(), -1)?;
    let mut out = Mat::default();
    tex.convert_to(&mut out, core::CV_8UC3, 1.0, 0.0)?;
    Ok(out)
}

/// Darkens `img` by `factor` under the polygon (shadows).
pub fn darken(
    img: &mut Mat,
    frame: &CanvasFrame,
    pts: &[Vec2],
    factor: f64,
) -> opencv::Result<Option<Rect>> {
    let poly = frame.poly(pts);
    let k = (1 << SHIFT) as f64;
    let (mut x0, mut y0, mut x1, mut y1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for p in poly.iter() {
        x0 = x0.min((p.x as f64 / k).floor() as i32 - 1);
        y0 = y0.min((p.y as f64 / k).floor() as i32 - 1);
        x1 = x1.max((p.x as f64 / k).ceil() as i32 + 1);
        y1 = y1.max((p.y as f64 / k).ceil() as i32 + 1);
    }
    let rect = Rect::new(x0, y0, x1 - x0, y1 - y0) & frame.bounds();
    if rect.width <= 0 || rect.height <= 0 {
        return Ok(None);
    }
    let mut mask = Mat::new_size_with_default(rect.size(), core::CV_8UC1, Scalar::all(0.0))?;
    let shifted: Vector<Point> = poly
        .iter()
        .map(|p| Point::new(p.x - (rect.x << SHIFT), p.y - (rect.y << SHIFT)))
        .collect();
    imgproc::fill_convex_poly(
        &mut mask,
        &shifted,
        Scalar::all(255.0),
        imgproc::LINE_8,
        SHIFT,
    )?;
    let mut roi = img.roi_mut(rect)?;
    let mut dark = Mat::default();
    roi.convert_to(&mut dark, -1, factor, 0.0)?;
    dark.copy_to_masked(&mut roi, &mask)?;
    Ok(Some(rect))
}

/// The road's outline: each arm from the centre out, and the box between stop lines.
pub(super) fn road_polys(layout: &Layout, extra_m: f64) -> Vec<Vec<Vec2>> {
    let r = layout.r_far + ROAD_BEYOND_FAR_M;
    let mut polys: Vec<Vec<Vec2>> = layout
        .arms
        .iter()
        .map(|a| {
            let (wi, wo) = (a.in_width() + extra_m, a.out_width() + extra_m);
            vec![
                a.point(0.0, wi),
                a.point(r, wi),
                a.point(r, -wo),
                a.point(0.0, -wo),
            ]
        })
        .collect();
    // The box: the hull of the stop-line ends, which chamfers the corners like curbs.
    let mut pts: Vec<Vec2> = Vec::new();
    for a in &layout.arms {
        pts.push(a.point(a.r_stop + extra_m, a.in_width() + extra_m));
        pts.push(a.point(a.r_stop + extra_m, -a.out_width() - extra_m));
    }
    pts.sort_by(|p, q| p.y.atan2(p.x).total_cmp(&q.y.atan2(q.x)));
    polys.push(pts);
    polys
}

/// Whether a world point is clear of the road and its sidewalks by `clear_m`.
pub(super) fn off_road(layout: &Layout, p: Vec2, clear_m: f64) -> bool {
    let r_box = layout.arms.iter().map(|a| a.r_stop).fold(0.0, f64::max);
    if p.norm() < r_box + clear_m {
        return false;
    }
    layout.arms.iter().all(|a| {
        let along = p.dot(&a.u);
        let across = p.dot(&a.n_in);
        along < -clear_m || across > a.in_width() + clear_m || across < -a.out_width() - clear_m
    })
}

/// Renders the static world for `layout` under the given canvas frame.
pub fn render_scene(
    layout: &Layout,
    frame: CanvasFrame,
    seed: u64,
    n_trees: usize,
) -> opencv::Result<Scene> {
    let mut d = SceneDraw {
        layout,
        frame,
        rng: SimRng::new(seed).fork(SCENE_STREAM),
        cv_rng: core::RNG::new(seed ^ TEXTURE_SEED_MIX)?,
    };
    let mut canvas = ground::draw_grass(&mut d)?;
    buildings::draw_buildings(&mut d, &mut canvas)?;
    let road_mask = ground::draw_pavement(&mut d, &mut canvas)?;
    ground::draw_wear(&mut d, &mut canvas)?;
    markings::draw_markings(&mut d, &mut canvas)?;
    let mut canvas = soften(&canvas)?;
    let trees = trees::draw_trees(&mut d, &mut canvas, n_trees)?;
    Ok(Scene {
        frame,
        canvas,
        tree_mask: trees.mask,
        trees: trees.sprites,
        road_mask,
    })
}

/// The canvas blurred a little: real markings and edges are never pixel-sharp.
fn soften(canvas: &Mat) -> opencv::Result<Mat> {
    let mut soft = Mat::default();
    imgproc::gaussian_blur(
        canvas,
        &mut soft,
        Size::new(SOFTEN_KERNEL_PX, SOFTEN_KERNEL_PX),
        SOFTEN_SIGMA_PX,
        SOFTEN_SIGMA_PX,
        core::BORDER_REPLICATE,
    )?;
    Ok(soft)
}

/// The vertices of the polygon drawn for a circle.
const CIRCLE_VERTICES: usize = 24;

/// A circle of radius `r` (m) around `c` as a polygon.
pub(super) fn circle_poly(c: Vec2, r: f64) -> Vec<Vec2> {
    (0..CIRCLE_VERTICES)
        .map(|k| c + unit(k as f64 * std::f64::consts::TAU / CIRCLE_VERTICES as f64) * r)
        .collect()
}
