//! The canvas detection works on: the reference frame grown to cover every frame of the
//! recording.
//!
//! A drone drifts, so later frames show ground beyond the reference frame's border (tens
//! of pixels on the synthetic recordings; 1.7% of four_way seed 7's visible vehicle rows
//! have their centre there). The background, the road mask and the foreground live on
//! the canvas; detections leave it in reference-frame pixels, which may then be
//! negative or beyond the reference frame's size.

use opencv::core::{self, Mat, Rect, Scalar};
use opencv::prelude::*;
use urbanflow::detection::Detection;
use urbanflow::geometry::{Homography, Vec2};

/// A rectangle of reference-frame pixels: canvas pixel `(0, 0)` is reference pixel
/// `(origin_x, origin_y)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Canvas {
    pub origin_x: i32,
    pub origin_y: i32,
    pub width: usize,
    pub height: usize,
    /// The reference frame's own size.
    pub ref_width: usize,
    pub ref_height: usize,
}

impl Canvas {
    /// What the margins are multiples of: the background model's cell size.
    pub const ALIGN_PX: usize = 16;

    /// The reference frame itself.
    pub fn reference(width: usize, height: usize) -> Canvas {
        Canvas {
            origin_x: 0,
            origin_y: 0,
            width,
            height,
            ref_width: width,
            ref_height: height,
        }
    }

    /// The reference frame grown to hold every frame of `frame_w` × `frame_h` placed by
    /// `ref_from_frames`, by at most `max_margin` of the frame's size on each side (a
    /// wild homography does not blow up the memory). Margins are whole multiples of
    /// [`Canvas::ALIGN_PX`], so the background's cells keep their place in the reference
    /// frame.
    pub fn covering<'a>(
        frame_w: usize,
        frame_h: usize,
        ref_from_frames: impl IntoIterator<Item = &'a Homography>,
        max_margin: f64,
    ) -> Canvas {
        let (fw, fh) = (frame_w as f64, frame_h as f64);
        let (mut x0, mut y0, mut x1, mut y1) = (0.0f64, 0.0f64, fw, fh);
        for h in ref_from_frames {
            for c in [(0.0, 0.0), (fw, 0.0), (fw, fh), (0.0, fh)] {
                if let Some(p) = h.apply(Vec2::new(c.0, c.1))
                    && p.x.is_finite()
                    && p.y.is_finite()
                {
                    x0 = x0.min(p.x);
                    y0 = y0.min(p.y);
                    x1 = x1.max(p.x);
                    y1 = y1.max(p.y);
                }
            }
        }
        let (mx, my) = (max_margin * fw, max_margin * fh);
        let a = Self::ALIGN_PX;
        let margin = |m: f64, cap: f64| (m.clamp(0.0, cap).ceil() as usize).div_ceil(a) * a;
        let left = margin(-x0, mx) as i32;
        let top = margin(-y0, my) as i32;
        let right = margin(x1 - fw, mx);
        let bottom = margin(y1 - fh, my);
        Canvas {
            origin_x: -left,
            origin_y: -top,
            width: frame_w + left as usize + right,
            height: frame_h + top as usize + bottom,
            ref_width: frame_w,
            ref_height: frame_h,
        }
    }

    /// Maps reference-frame pixels to canvas pixels.
    pub fn canvas_from_ref(&self) -> Homography {
        Homography::translation(-self.origin_x as f64, -self.origin_y as f64)
    }

    /// The reference frame inside the canvas.
    pub fn reference_rect(&self) -> Rect {
        Rect::new(
            -self.origin_x,
            -self.origin_y,
            self.ref_width as i32,
            self.ref_height as i32,
        )
    }

    /// Canvas pixel indices (row-major) of every `step`-th pixel of the reference frame:
    /// sparse grids for exposure gains that stay where they were when the canvas grows.
    pub fn reference_grid(&self, step: usize) -> Vec<usize> {
        let r = self.reference_rect();
        (0..self.ref_width * self.ref_height)
            .step_by(step.max(1))
            .map(|p| {
                let (x, y) = (p % self.ref_width, p / self.ref_width);
                (y + r.y as usize) * self.width + x + r.x as usize
            })
            .collect()
    }

    /// A detection in canvas pixels moved to reference-frame pixels.
    pub fn to_reference(&self, d: &mut Detection) {
        d.x_ref_px += self.origin_x as f64;
        d.y_ref_px += self.origin_y as f64;
    }

    /// A detection in reference-frame pixels moved to canvas pixels.
    pub fn to_canvas(&self, d: &Detection) -> Detection {
        Detection {
            x_ref_px: d.x_ref_px - self.origin_x as f64,
            y_ref_px: d.y_ref_px - self.origin_y as f64,
            ..d.clone()
        }
    }

    /// An image of the reference frame's size grown to the canvas, its border pixels
    /// repeated outwards (a road runs on past the edge).
    pub fn pad(&self, image: &Mat) -> opencv::Result<Mat> {
        let r = self.reference_rect();
        let mut out = Mat::default();
        core::copy_make_border(
            image,
            &mut out,
            r.y,
            self.height as i32 - r.y - r.height,
            r.x,
            self.width as i32 - r.x - r.width,
            core::BORDER_REPLICATE,
            Scalar::all(0.0),
        )?;
        Ok(out)
    }

    /// Copies `reference` (the reference frame's pixels, `channels` bytes each) into its
    /// place in `canvas` (the canvas's pixels).
    pub fn paste_reference(&self, canvas: &mut [u8], reference: &[u8], channels: usize) {
        let r = self.reference_rect();
        let row = self.ref_width * channels;
        for (y, src) in reference.chunks_exact(row).enumerate() {
            let at = ((y + r.y as usize) * self.width + r.x as usize) * channels;
            canvas[at..at + row].copy_from_slice(src);
        }
    }

    /// The reference frame's part of a canvas image.
    pub fn crop(&self, image: &Mat) -> opencv::Result<Mat> {
        Mat::roi(image, self.reference_rect())?.try_clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drifting_camera_grows_the_canvas_on_the_sides_it_drifts_to() {
        // Frames shifted 12.5 px left and 30 px down of the reference, and 5 px right.
        let hs = [
            Homography::identity(),
            Homography::translation(-12.5, 30.0),
            Homography::translation(5.0, 0.0),
        ];
        let c = Canvas::covering(200, 100, &hs, 0.2);
        assert_eq!((c.origin_x, c.origin_y), (-16, 0), "13 px rounded up to 16");
        assert_eq!(
            (c.width, c.height),
            (200 + 16 + 16, 100 + 32),
            "30 px capped at 20 px, then rounded up"
        );
        let p = c.canvas_from_ref().apply(Vec2::new(0.0, 0.0)).unwrap();
        assert_eq!((p.x, p.y), (16.0, 0.0));
        let mut d = Detection {
            frame: 0,
            x_ref_px: 3.0,
            y_ref_px: 4.0,
            axis_ref_rad: 0.0,
            length_px: 10.0,
            width_px: 5.0,
            score: 1.0,
            class: urbanflow::types::VehicleClass::Car,
            truncated: false,
            axis_aligned: false,
        };
        c.to_reference(&mut d);
        assert_eq!((d.x_ref_px, d.y_ref_px), (-13.0, 4.0));
        assert_eq!(c.to_canvas(&d).x_ref_px, 3.0);
        // Reference pixels 0, 150 (x 150, y 0) and 300 (x 100, y 1) on the 232-wide canvas.
        let grid = c.reference_grid(150);
        assert_eq!(grid.len(), (200 * 100usize).div_ceil(150));
        assert_eq!(grid[..3], [16, 150 + 16, 232 + 100 + 16]);
        assert_eq!(
            Canvas::reference(200, 100).reference_grid(150)[..3],
            [0, 150, 300]
        );
    }

    #[test]
    fn pad_repeats_the_border_and_crop_undoes_it() {
        let c = Canvas {
            origin_x: -2,
            origin_y: -1,
            width: 7,
            height: 4,
            ref_width: 4,
            ref_height: 2,
        };
        let img = Mat::from_slice_2d(&[[1u8, 2, 3, 4], [5, 6, 7, 8]]).unwrap();
        let padded = c.pad(&img).unwrap();
        assert_eq!((padded.cols(), padded.rows()), (7, 4));
        assert_eq!(*padded.at_2d::<u8>(0, 0).unwrap(), 1);
        assert_eq!(*padded.at_2d::<u8>(3, 6).unwrap(), 8);
        assert_eq!(*padded.at_2d::<u8>(1, 2).unwrap(), 1);
        let back = c.crop(&padded).unwrap();
        assert_eq!(back.data_bytes().unwrap(), img.data_bytes().unwrap());
        let mut blank = vec![0u8; 7 * 4];
        c.paste_reference(&mut blank, img.data_bytes().unwrap(), 1);
        assert_eq!(blank[7 + 2..7 + 6], [1, 2, 3, 4]);
        assert_eq!(blank[14 + 2..14 + 6], [5, 6, 7, 8]);
        assert_eq!(blank.iter().filter(|&&v| v != 0).count(), 8);
        assert_eq!(Canvas::reference(4, 2).pad(&img).unwrap().cols(), 4);
    }
}
