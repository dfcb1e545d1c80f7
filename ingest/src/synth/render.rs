//! Per-frame rendering: vehicles (with shading and shadows, drawn by `vehicle_look`)
//! painted onto the world canvas under the trees, the canvas seen through the drone's
//! homography, then the camera's brightness drift and sensor noise.

use super::scene::{CanvasFrame, Scene};
use super::traffic::Body;
use super::vehicle_look::draw_vehicle;
use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::{Homography, Vec2};
use urbanflow::rng::SimRng;

/// A vehicle to draw: where it is and what it looks like.
pub struct Sprite<'a> {
    pub pos: Vec2,
    pub heading_rad: f64,
    pub body: &'a Body,
}

/// How much a vehicle's repainted rectangle reaches beyond its half diagonal, m (its
/// shadow).
const DIRTY_MARGIN_M: f64 = 0.5;

/// What a vehicle's repainted rectangle has besides, px (the anti-aliased rim).
const DIRTY_MARGIN_PX: i32 = 2;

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
        for s in sprites {
            self.paint_vehicle(&scene.frame, s)?;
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

    /// One vehicle, and the rectangles it dirtied (its shadow's, then its own).
    fn paint_vehicle(&mut self, frame: &CanvasFrame, s: &Sprite) -> opencv::Result<()> {
        if let Some(r) = draw_vehicle(&mut self.work, frame, s)? {
            self.dirty.push(r);
        }
        let b = s.body;
        let len = b.length_m;
        let p = frame.canvas_from_world(s.pos);
        let r = ((len.hypot(b.width_m) / 2.0 + DIRTY_MARGIN_M) * frame.px_per_m()) as i32
            + DIRTY_MARGIN_PX;
        let rect = Rect::new(p.x as i32 - r, p.y as i32 - r, 2 * r, 2 * r) & frame.bounds();
        if rect.width > 0 && rect.height > 0 {
            self.dirty.push(rect);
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
