//! Per-frame rendering: vehicles (with shading and shadows) drawn onto the world canvas
//! under the trees, the canvas seen through the drone's homography, then the camera's
//! brightness drift and sensor noise.

use super::scene::{Scene, darken, fill};
use super::traffic::Body;
use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::{Homography, Vec2, convex_hull, left_normal, unit};
use urbanflow::rng::SimRng;
use urbanflow::types::VehicleClass;

/// A vehicle to draw: where it is and what it looks like.
pub struct Sprite<'a> {
    pub pos: Vec2,
    pub heading_rad: f64,
    pub body: &'a Body,
}

/// Shadow offset on the ground per metre of vehicle height (same sun as the scene).
const SUN: (f64, f64) = (0.9, -0.7);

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

/// Draws the canvas's vehicles and restores what the previous frame drew.
pub struct VehiclePainter {
    /// The working canvas: the scene plus this frame's vehicles.
    pub work: Mat,
    dirty: Vec<Rect>,
}

impl VehiclePainter {
    pub fn new(scene: &Scene) -> opencv::Result<Self> {
        Ok(VehiclePainter {
            work: scene.canvas.try_clone()?,
            dirty: Vec::new(),
        })
    }

    /// Replaces last frame's vehicles with `sprites`.
    pub fn paint(&mut self, scene: &Scene, sprites: &[Sprite]) -> opencv::Result<()> {
        for r in self.dirty.drain(..) {
            let src = Mat::roi(&scene.canvas, r)?;
            let mut dst = self.work.roi_mut(r)?;
            src.copy_to(&mut dst)?;
        }
        let frame = &scene.frame;
        for s in sprites {
            let b = s.body;
            let (h, hw, len) = (s.heading_rad, b.width_m / 2.0, b.length_m);
            let height = match b.class {
                VehicleClass::Car => 1.45,
                VehicleClass::Van => 2.1,
                VehicleClass::Truck => 3.2,
                VehicleClass::Bus => 3.1,
                VehicleClass::Motorcycle => 1.2,
            };
            let shadow_off = Vec2::new(SUN.0, SUN.1) * (height * 0.35);
            let outline = part(s.pos, h, -len / 2.0, len / 2.0, hw, 0.35);
            let mut shadow: Vec<Vec2> = outline.iter().map(|p| p + shadow_off).collect();
            shadow.extend(outline.iter().copied());
            let shadow = convex_hull(&shadow);
            if let Some(r) = darken(&mut self.work, frame, &shadow, 0.5)? {
                self.dirty.push(r);
            }
            let work = &mut self.work;
            let c = b.color;
            fill(work, frame, &outline, scale(c, 0.78))?;
            fill(
                work,
                frame,
                &part(
                    s.pos,
                    h,
                    -len / 2.0 + 0.06,
                    len / 2.0 - 0.06,
                    hw - 0.07,
                    0.3,
                ),
                scale(c, 1.0),
            )?;
            let glass = Scalar::new(38.0, 36.0, 34.0, 0.0);
            match b.class {
                VehicleClass::Car | VehicleClass::Motorcycle => {
                    let (x_ws, x_roof, x_rear, x_end) =
                        (len * 0.20, len * 0.06, -len * 0.26, -len * 0.36);
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, x_roof, x_ws, hw - 0.12, 0.1),
                        glass,
                    )?;
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, x_end, x_rear, hw - 0.16, 0.08),
                        glass,
                    )?;
                    let roof_k = if b.style % 2 == 0 { 1.06 } else { 0.92 };
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, x_rear + 0.05, x_roof - 0.05, hw - 0.2, 0.12),
                        scale(c, roof_k),
                    )?;
                    if b.style == 3 {
                        // Sunroof.
                        fill(
                            work,
                            frame,
                            &part(s.pos, h, -0.35, 0.25, hw - 0.45, 0.05),
                            glass,
                        )?;
                    }
                }
                VehicleClass::Van => {
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, len * 0.32, len * 0.44, hw - 0.12, 0.1),
                        glass,
                    )?;
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, -len * 0.46, len * 0.3, hw - 0.15, 0.1),
                        scale(c, 1.04),
                    )?;
                }
                VehicleClass::Truck => {
                    let cab = len / 2.0 - 2.2;
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, cab + 0.2, len / 2.0 - 0.5, hw - 0.15, 0.1),
                        scale(c, 0.9),
                    )?;
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, len / 2.0 - 0.5, len / 2.0 - 0.15, hw - 0.2, 0.05),
                        glass,
                    )?;
                    let box_c = [222, 224, 226];
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, -len / 2.0 + 0.1, cab - 0.3, hw, 0.05),
                        scale(box_c, 1.0),
                    )?;
                    let mut x = -len / 2.0 + 0.8;
                    while x < cab - 0.8 {
                        fill(
                            work,
                            frame,
                            &part(s.pos, h, x, x + 0.08, hw - 0.05, 0.0),
                            scale(box_c, 0.85),
                        )?;
                        x += 1.2;
                    }
                }
                VehicleClass::Bus => {
                    fill(
                        work,
                        frame,
                        &part(s.pos, h, -len / 2.0 + 0.3, len / 2.0 - 0.4, hw - 0.05, 0.05),
                        glass,
                    )?;
                    fill(
                        work,
                        frame,
                        &part(
                            s.pos,
                            h,
                            -len / 2.0 + 0.35,
                            len / 2.0 - 0.45,
                            hw - 0.32,
                            0.05,
                        ),
                        scale(c, 1.0),
                    )?;
                    for x in [-len * 0.3, len * 0.1] {
                        fill(
                            work,
                            frame,
                            &part(s.pos, h, x, x + 1.8, 0.6, 0.1),
                            Scalar::new(170.0, 172.0, 175.0, 0.0),
                        )?;
                    }
                }
            }
            let p = frame.canvas_from_world(s.pos);
            let r = ((len.hypot(b.width_m) / 2.0 + 0.5) * frame.px_per_m()) as i32 + 2;
            let rect = Rect::new(p.x as i32 - r, p.y as i32 - r, 2 * r, 2 * r) & frame.bounds();
            if rect.width > 0 && rect.height > 0 {
                self.dirty.push(rect);
            }
        }
        // Tree crowns stay on top of whatever drove beneath them.
        for t in &scene.trees {
            if self.dirty.iter().any(|r| (*r & t.rect).area() > 0) {
                let mut dst = self.work.roi_mut(t.rect)?;
                t.pixels.copy_to_masked(&mut dst, &t.mask)?;
            }
        }
        Ok(())
    }
}

/// The camera: what the drone's sensor makes of the world canvas.
pub struct Camera {
    size: Size,
    margin_px: i32,
    noise_pos: Mat,
    noise_neg: Mat,
    pad: i32,
    rng: SimRng,
    brightness_drift: f64,
    brightness_phase: (f64, f64),
}

impl Camera {
    pub fn new(
        size: Size,
        margin_px: i32,
        noise_sd: f64,
        brightness_drift: f64,
        seed: u64,
    ) -> opencv::Result<Self> {
        let pad = 64;
        let big = Size::new(size.width + pad, size.height + pad);
        let mut cv_rng = core::RNG::new(seed ^ 0xC0FF_EE00)?;
        let mut noise = Mat::new_size_with_default(big, core::CV_16SC3, Scalar::all(0.0))?;
        cv_rng.fill(
            &mut noise,
            core::RNG_NORMAL,
            &Scalar::all(0.0),
            &Scalar::all(noise_sd),
            false,
        )?;
        let mut noise_pos = Mat::default();
        noise.convert_to(&mut noise_pos, core::CV_8UC3, 1.0, 0.0)?;
        let mut negated = Mat::default();
        noise.convert_to(&mut negated, core::CV_16SC3, -1.0, 0.0)?;
        let mut noise_neg = Mat::default();
        negated.convert_to(&mut noise_neg, core::CV_8UC3, 1.0, 0.0)?;
        let mut rng = SimRng::new(seed).fork(0x6e6f_6973);
        let tau = std::f64::consts::TAU;
        let brightness_phase = (rng.uniform(0.0, tau), rng.uniform(0.0, tau));
        Ok(Camera {
            size,
            margin_px,
            noise_pos,
            noise_neg,
            pad,
            rng,
            brightness_drift,
            brightness_phase,
        })
    }

    /// Warps the canvas into frame pixels with `frame_from_ref`.
    pub fn project(
        &self,
        canvas: &Mat,
        frame_from_ref: &Homography,
        out: &mut Mat,
    ) -> opencv::Result<()> {
        let m = self.margin_px as f64;
        let frame_from_canvas = frame_from_ref.compose(&Homography::translation(-m, -m));
        let hm = crate::cvmat::mat_from_homography(&frame_from_canvas)?;
        imgproc::warp_perspective(
            canvas,
            out,
            &hm,
            self.size,
            imgproc::INTER_LINEAR,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )
    }

    /// Brightness drift and sensor noise on a projected frame, at time `t_s`.
    pub fn expose(&mut self, frame: &Mat, t_s: f64, out: &mut Mat) -> opencv::Result<()> {
        let d = self.brightness_drift;
        let gain = 1.0
            + d * (0.7 * (t_s / 23.0 + self.brightness_phase.0).sin()
                + 0.3 * (t_s / 7.0 + self.brightness_phase.1).sin());
        let mut lit = Mat::default();
        frame.convert_to(&mut lit, -1, gain, 2.0 * d * 10.0 * (t_s / 31.0).sin())?;
        let (dx, dy) = (
            self.rng.below(self.pad as usize) as i32,
            self.rng.below(self.pad as usize) as i32,
        );
        let rect = Rect::new(dx, dy, self.size.width, self.size.height);
        let mut tmp = Mat::default();
        core::add(
            &lit,
            &Mat::roi(&self.noise_pos, rect)?,
            &mut tmp,
            &core::no_array(),
            -1,
        )?;
        core::subtract(
            &tmp,
            &Mat::roi(&self.noise_neg, rect)?,
            out,
            &core::no_array(),
            -1,
        )?;
        Ok(())
    }
}
