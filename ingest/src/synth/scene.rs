//! The static world seen from above, rendered once per recording onto a canvas a margin
//! larger than the reference frame: asphalt with texture and repairs, lane and centre
//! lines, stop lines, crosswalks, sidewalks, grass, roofs with their shadows, and trees
//! whose crowns overhang the road (kept as sprites so they can hide vehicles).

use super::layout::{CROSSWALK_M, Layout};
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::{Vec2, WorldFromRef, convex_hull, left_normal, unit};
use urbanflow::rng::SimRng;

/// Sub-pixel bits for OpenCV drawing (coordinates in 1/16 px).
const SHIFT: i32 = 4;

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

pub fn fill(img: &mut Mat, frame: &CanvasFrame, pts: &[Vec2], color: Scalar) -> opencv::Result<()> {
    imgproc::fill_convex_poly(img, &frame.poly(pts), color, imgproc::LINE_AA, SHIFT)
}

/// A straight stripe of `width_m` from `a` to `b`.
fn stripe(a: Vec2, b: Vec2, width_m: f64) -> [Vec2; 4] {
    let n = left_normal((b - a).normalize()) * (width_m / 2.0);
    [a + n, b + n, b - n, a - n]
}

fn disk(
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

/// A BGR texture: `base` plus smooth blotches (`sd_low`) and grain (`sd_high`).
fn texture(
    size: Size,
    base: [f64; 3],
    sd_low: f64,
    sd_high: f64,
    rng: &mut core::RNG,
) -> opencv::Result<Mat> {
    let small = Size::new((size.width / 24).max(2), (size.height / 24).max(2));
    let mut low = Mat::new_size_with_default(small, core::CV_32FC1, Scalar::all(0.0))?;
    rng.fill(
        &mut low,
        core::RNG_NORMAL,
        &Scalar::all(0.0),
        &Scalar::all(sd_low),
        false,
    )?;
    let mut low_big = Mat::default();
    imgproc::resize(&low, &mut low_big, size, 0.0, 0.0, imgproc::INTER_CUBIC)?;
    let mut grain = Mat::new_size_with_default(size, core::CV_32FC1, Scalar::all(0.0))?;
    rng.fill(
        &mut grain,
        core::RNG_NORMAL,
        &Scalar::all(0.0),
        &Scalar::all(sd_high),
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
fn road_polys(layout: &Layout, extra_m: f64) -> Vec<Vec<Vec2>> {
    let r = layout.r_far + 20.0;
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
fn off_road(layout: &Layout, p: Vec2, clear_m: f64) -> bool {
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
    let mut rng = SimRng::new(seed).fork(0x7363_656e);
    let mut cv_rng = core::RNG::new(seed ^ 0x5EED_0F0F)?;
    let size = frame.size;
    let sun = Vec2::new(0.9, -0.7); // shadows fall this way, metres per metre of height

    // Ground: grass and soil.
    let mut canvas = texture(size, [72.0, 112.0, 92.0], 10.0, 7.0, &mut cv_rng)?;
    // Worn and dry patches: irregular blotches that shade the grass texture.
    for _ in 0..60 {
        let c = Vec2::new(rng.uniform(-150.0, 150.0), rng.uniform(-100.0, 100.0));
        let r = rng.uniform(2.0, 10.0);
        let blotch: Vec<Vec2> = (0..16)
            .map(|k| {
                c + unit(k as f64 * std::f64::consts::TAU / 16.0) * (r * rng.uniform(0.7, 1.15))
            })
            .collect();
        darken(
            &mut canvas,
            &frame,
            &convex_hull(&blotch),
            rng.uniform(0.86, 1.12),
        )?;
    }

    // Buildings with flat roofs, and their shadows on the ground.
    let mut placed: Vec<(Vec2, f64)> = Vec::new();
    let rot = layout.arms[0].heading_rad();
    for _ in 0..400 {
        if placed.len() >= 18 {
            break;
        }
        let c = Vec2::new(rng.uniform(-140.0, 140.0), rng.uniform(-90.0, 90.0));
        let (len, wid) = (rng.uniform(14.0, 34.0), rng.uniform(11.0, 24.0));
        let ang = rot
            + if rng.chance(0.5) {
                0.0
            } else {
                std::f64::consts::FRAC_PI_2
            };
        let corners = urbanflow::geometry::box_corners(c, ang, len, wid);
        let half_diag = 0.5 * len.hypot(wid);
        if !corners
            .iter()
            .chain(std::iter::once(&c))
            .all(|p| off_road(layout, *p, 6.0))
            || placed
                .iter()
                .any(|(q, r)| (q - c).norm() < (r + half_diag) * 0.85)
        {
            continue;
        }
        placed.push((c, half_diag));
        let height = rng.uniform(4.0, 14.0);
        let shadow: Vec<Vec2> = corners.iter().map(|p| p + sun * height * 0.35).collect();
        let mut hull = corners.to_vec();
        hull.extend(shadow.iter().copied());
        darken(&mut canvas, &frame, &convex_hull(&hull), 0.6)?;
        let roofs = [
            [120.0, 120.0, 124.0],
            [70.0, 80.0, 150.0],
            [60.0, 62.0, 66.0],
            [170.0, 172.0, 170.0],
            [95.0, 105.0, 115.0],
        ];
        let rc = roofs[rng.below(roofs.len())];
        fill(
            &mut canvas,
            &frame,
            &corners,
            Scalar::new(rc[0] * 0.8, rc[1] * 0.8, rc[2] * 0.8, 0.0),
        )?;
        let inner = urbanflow::geometry::box_corners(c, ang, len - 0.8, wid - 0.8);
        fill(
            &mut canvas,
            &frame,
            &inner,
            Scalar::new(rc[0], rc[1], rc[2], 0.0),
        )?;
        for _ in 0..rng.below(4) {
            let u = Vec2::new(rng.uniform(-0.3, 0.3) * len, rng.uniform(-0.3, 0.3) * wid);
            let (s, cs) = ang.sin_cos();
            let p = c + Vec2::new(u.x * cs - u.y * s, u.x * s + u.y * cs);
            let unit_box = urbanflow::geometry::box_corners(
                p,
                ang,
                rng.uniform(1.2, 2.5),
                rng.uniform(1.0, 2.0),
            );
            fill(
                &mut canvas,
                &frame,
                &unit_box,
                Scalar::new(185.0, 188.0, 190.0, 0.0),
            )?;
        }
    }

    // Sidewalks, then the carriageway on top.
    let mut walk_mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
    for p in road_polys(layout, 2.8) {
        fill(&mut walk_mask, &frame, &p, Scalar::all(255.0))?;
    }
    let walk = texture(size, [162.0, 166.0, 168.0], 6.0, 6.0, &mut cv_rng)?;
    walk.copy_to_masked(&mut canvas, &walk_mask)?;
    let mut road_mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
    for p in road_polys(layout, 0.3) {
        fill(&mut road_mask, &frame, &p, Scalar::all(255.0))?;
    }
    let asphalt = texture(size, [86.0, 87.0, 90.0], 5.0, 7.0, &mut cv_rng)?;
    let mut curb = Mat::default();
    imgproc::dilate(
        &road_mask,
        &mut curb,
        &Mat::default(),
        Point::new(-1, -1),
        2,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    canvas.set_to(&Scalar::new(118.0, 120.0, 122.0, 0.0), &curb)?;
    asphalt.copy_to_masked(&mut canvas, &road_mask)?;

    // Repairs, stains and cracks on the asphalt.
    for _ in 0..60 {
        let arm = &layout.arms[rng.below(layout.arms.len())];
        let r = rng.uniform(0.0, layout.r_far);
        let off = rng.uniform(-arm.out_width(), arm.in_width());
        let c = arm.point(r, off);
        let patch = urbanflow::geometry::box_corners(
            c,
            arm.heading_rad() + rng.gauss(0.0, 0.1),
            rng.uniform(1.5, 7.0),
            rng.uniform(0.8, 3.0),
        );
        let g = rng.uniform(62.0, 112.0);
        fill(&mut canvas, &frame, &patch, Scalar::new(g, g, g + 2.0, 0.0))?;
    }
    for arm in &layout.arms {
        for lane in 1..=arm.spec.lanes_in {
            for k in 0..6 {
                let c = arm.point(
                    arm.r_stop + 1.5 + k as f64 * 6.5 + rng.uniform(0.0, 2.0),
                    arm.in_lane_offset(lane) + rng.gauss(0.0, 0.2),
                );
                let stain = urbanflow::geometry::box_corners(
                    c,
                    arm.heading_rad(),
                    rng.uniform(0.8, 1.8),
                    rng.uniform(0.5, 1.0),
                );
                darken(&mut canvas, &frame, &stain, rng.uniform(0.75, 0.9))?;
            }
        }
    }
    for _ in 0..50 {
        let arm = &layout.arms[rng.below(layout.arms.len())];
        let mut p = arm.point(
            rng.uniform(0.0, layout.r_far),
            rng.uniform(-arm.out_width(), arm.in_width()),
        );
        let mut dir = rng.uniform(0.0, std::f64::consts::TAU);
        for _ in 0..rng.below(8) + 3 {
            dir += rng.gauss(0.0, 0.5);
            let q = p + unit(dir) * rng.uniform(0.4, 1.5);
            fill(
                &mut canvas,
                &frame,
                &stripe(p, q, 0.08),
                Scalar::new(52.0, 52.0, 55.0, 0.0),
            )?;
            p = q;
        }
    }

    draw_markings(&mut canvas, layout, &frame, &mut rng)?;

    // Soften everything a little: real markings and edges are never pixel-sharp.
    let mut soft = Mat::default();
    imgproc::gaussian_blur(
        &canvas,
        &mut soft,
        Size::new(3, 3),
        0.6,
        0.6,
        core::BORDER_REPLICATE,
    )?;
    let mut canvas = soft;

    // Trees along the sidewalks, overhanging the outer lanes.
    let mut tree_layer = canvas.clone();
    let mut tree_mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
    let mut tree_rects = Vec::new();
    for t in 0..n_trees {
        let arm = &layout.arms[t % layout.arms.len()];
        let side_in = rng.chance(0.5);
        let edge = if side_in {
            arm.in_width()
        } else {
            -arm.out_width()
        };
        let out = if side_in { 1.0 } else { -1.0 };
        let radius = rng.uniform(2.6, 4.2);
        let r_along = rng.uniform(
            arm.r_stop + 10.0,
            (layout.r_far * 0.55).max(arm.r_stop + 12.0),
        );
        let c = arm.point(r_along, edge + out * rng.uniform(0.8, 2.2));
        darken(
            &mut canvas,
            &frame,
            &circle_poly(c + sun * 2.5, radius * 1.05),
            0.62,
        )?;
        darken(
            &mut tree_layer,
            &frame,
            &circle_poly(c + sun * 2.5, radius * 1.05),
            0.62,
        )?;
        let mut blobs = vec![(c, radius)];
        for _ in 0..6 {
            let off =
                unit(rng.uniform(0.0, std::f64::consts::TAU)) * rng.uniform(0.3, 0.6) * radius;
            blobs.push((c + off, radius * rng.uniform(0.35, 0.6)));
        }
        for (k, (bc, br)) in blobs.iter().enumerate() {
            let g = if k == 0 { 1.0 } else { rng.uniform(0.85, 1.25) };
            let color = Scalar::new(38.0 * g, 96.0 * g, 58.0 * g, 0.0);
            disk(&mut tree_layer, &frame, *bc, *br, color)?;
            disk(&mut tree_mask, &frame, *bc, *br, Scalar::all(255.0))?;
        }
        let p = frame.canvas_from_world(c);
        let rp = (radius * 1.6 * frame.px_per_m()) as i32 + 3;
        let rect = Rect::new(p.x as i32 - rp, p.y as i32 - rp, 2 * rp, 2 * rp) & frame.bounds();
        if rect.width > 0 && rect.height > 0 {
            tree_rects.push(rect);
        }
    }
    // Leaf texture inside the crowns.
    let leaves = texture(size, [0.0, 0.0, 0.0], 0.0, 14.0, &mut cv_rng)?;
    let mut leaves_signed = Mat::default();
    leaves.convert_to(&mut leaves_signed, core::CV_8UC3, 1.0, 0.0)?;
    let mut textured = Mat::default();
    core::add(&tree_layer, &leaves_signed, &mut textured, &tree_mask, -1)?;
    textured.copy_to_masked(&mut canvas, &tree_mask)?;
    let mut trees = Vec::new();
    for rect in tree_rects {
        trees.push(TreeSprite {
            rect,
            pixels: Mat::roi(&canvas, rect)?.try_clone()?,
            mask: Mat::roi(&tree_mask, rect)?.try_clone()?,
        });
    }
    Ok(Scene {
        frame,
        canvas,
        tree_mask,
        trees,
        road_mask,
    })
}

fn circle_poly(c: Vec2, r: f64) -> Vec<Vec2> {
    (0..24)
        .map(|k| c + unit(k as f64 * std::f64::consts::TAU / 24.0) * r)
        .collect()
}

fn draw_markings(
    canvas: &mut Mat,
    layout: &Layout,
    frame: &CanvasFrame,
    rng: &mut SimRng,
) -> opencv::Result<()> {
    let white = Scalar::new(214.0, 218.0, 220.0, 0.0);
    let yellow = Scalar::new(40.0, 180.0, 214.0, 0.0);
    let far = layout.r_far + 20.0;
    for arm in &layout.arms {
        let r0 = arm.r_stop;
        // Double yellow centre line.
        for off in [-0.15, 0.15] {
            fill(
                canvas,
                frame,
                &stripe(arm.point(r0, off), arm.point(far, off), 0.12),
                yellow,
            )?;
        }
        // Edge lines.
        for off in [arm.in_width() - 0.25, -arm.out_width() + 0.25] {
            fill(
                canvas,
                frame,
                &stripe(arm.point(r0, off), arm.point(far, off), 0.15),
                white,
            )?;
        }
        // Dashed lines between lanes of one direction (3 m on, 9 m off).
        let dashes = |lanes: u32, sign: f64| {
            (1..lanes).map(move |k| sign * k as f64 * arm.spec.lane_width_m)
        };
        for off in dashes(arm.spec.lanes_in, 1.0).chain(dashes(arm.spec.lanes_out, -1.0)) {
            let mut r = r0 + 2.0;
            while r < far {
                fill(
                    canvas,
                    frame,
                    &stripe(arm.point(r, off), arm.point(r + 3.0, off), 0.15),
                    white,
                )?;
                r += 12.0;
            }
        }
        // Stop line across the entry lanes.
        fill(
            canvas,
            frame,
            &stripe(
                arm.point(r0 + 0.25, 0.3),
                arm.point(r0 + 0.25, arm.in_width() - 0.2),
                0.45,
            ),
            white,
        )?;
        // Crosswalk bars in front of the stop line, across the whole road.
        let (a, b) = (r0 - 1.0 - CROSSWALK_M, r0 - 1.0);
        let mut off = -arm.out_width() + 0.4;
        while off < arm.in_width() - 0.4 {
            let worn = Scalar::new(200.0 + rng.uniform(-12.0, 8.0), 205.0, 206.0, 0.0);
            fill(
                canvas,
                frame,
                &stripe(arm.point(a, off), arm.point(b, off), 0.5),
                worn,
            )?;
            off += 1.1;
        }
    }
    Ok(())
}
