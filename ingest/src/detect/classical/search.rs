//! Where a frame is worked at full resolution: the warp region (the road and its margin),
//! the tiles where the frame changed (found on a half-resolution warp), the rectangles a
//! frame is warped into, and the kept canvas those rectangles are cleared from.

use super::config::{ClassicalConfig, GAIN_GRID_STEP_PX, OPENING_REACH_PX, WARP_MERGE_GAP_PX};
use super::foreground::{frame_gain, unchanged_levels};
use super::{ClassicalDetector, mask_cover, warp_to_reference_within};
use crate::cvmat::{disk, morph};
use crate::detect::canvas::Canvas;
use crate::detect::tiles::{TILE_PX, Tiles, intersect_runs};
use opencv::core::{self, Mat, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::Homography;

/// A canvas a frame was warped into, black but in `written`.
pub(super) struct WarpCanvas {
    pub(super) mat: Mat,
    pub(super) written: Vec<core::Rect>,
}

impl WarpCanvas {
    /// The canvas all black again: only what was written is cleared, not the whole
    /// canvas (a frame's tiles are a few percent of it).
    pub(super) fn cleared(mut self) -> opencv::Result<Mat> {
        for r in self.written.drain(..) {
            Mat::roi_mut(&mut self.mat, r)?.set_to_def(&Scalar::all(0.0))?;
        }
        Ok(self.mat)
    }
}

/// Where a frame is warped onto the canvas, and where its exposure is measured.
pub(super) struct WarpRegion {
    /// The columns `x0..x1` warped in each band of [`TILE_PX`] rows.
    pub(super) bands: Vec<Vec<(usize, usize)>>,
    /// The pixels whose ratio to the background gives a frame's exposure gain, on the
    /// half-resolution grid (even rows and columns), within the warp region.
    pub(super) gain_grid: Vec<usize>,
}

/// The warp region of a canvas `width` x `height`: the road and `warp_margin_m` around
/// it, or all of the canvas without a road mask.
pub(super) fn warp_region(
    canvas: &Canvas,
    road_mask: Option<&Mat>,
    cfg: &ClassicalConfig,
    width: usize,
    height: usize,
) -> opencv::Result<WarpRegion> {
    let mut gain_grid: Vec<usize> = canvas
        .reference_grid(GAIN_GRID_STEP_PX)
        .into_iter()
        .map(|p| ((p / width) & !1) * width + ((p % width) & !1))
        .collect();
    gain_grid.dedup();
    let mut warp_bands = vec![vec![(0, width)]; height.div_ceil(TILE_PX)];
    if let Some(m) = road_mask {
        let margin_px = (cfg.warp_margin_m / cfg.m_per_px).ceil() as i32;
        let near = morph(m, imgproc::MORPH_DILATE, &disk(2 * margin_px + 1)?)?;
        let near = near.data_bytes()?;
        // The exposure gain from the pixels that are warped.
        gain_grid.retain(|&p| near[p] != 0);
        warp_bands.iter_mut().for_each(Vec::clear);
        for r in mask_cover(near, width, TILE_PX, WARP_MERGE_GAP_PX) {
            let band = r.y as usize / TILE_PX;
            warp_bands[band].push((r.x as usize, (r.x + r.width) as usize));
        }
    }
    Ok(WarpRegion {
        bands: warp_bands,
        gain_grid,
    })
}

/// Canvas rectangles at half resolution: coarse pixel `(i, j)` is canvas pixel
/// `(2i, 2j)`, and each rectangle holds the coarse pixels of the canvas pixels it holds.
pub(super) fn at_half_resolution(rects: &[core::Rect]) -> Vec<core::Rect> {
    rects
        .iter()
        .map(|r| {
            let (x0, y0) = (r.x / 2, r.y / 2);
            core::Rect::new(
                x0,
                y0,
                (r.x + r.width + 1) / 2 - x0,
                (r.y + r.height + 1) / 2 - y0,
            )
        })
        .collect()
}

/// Rectangles given band by band, top to bottom, each merged with the one just above it
/// that spans the same columns (a warp call has a cost of its own).
fn merge_down(rects: Vec<core::Rect>) -> Vec<core::Rect> {
    let mut out: Vec<core::Rect> = Vec::with_capacity(rects.len());
    // The rectangles of `out` that end where the current band starts.
    let mut open: Vec<usize> = Vec::new();
    let mut band_y = i32::MIN;
    let mut next_open = Vec::new();
    for r in rects {
        if r.y != band_y {
            open = std::mem::take(&mut next_open);
            open.retain(|&i| out[i].y + out[i].height == r.y);
            band_y = r.y;
        }
        match open
            .iter()
            .find(|&&i| out[i].x == r.x && out[i].width == r.width)
        {
            Some(&i) => {
                out[i].height += r.height;
                next_open.push(i);
            }
            None => {
                next_open.push(out.len());
                out.push(r);
            }
        }
    }
    out
}

impl ClassicalDetector {
    /// The tiles within [`OPENING_REACH_PX`] of a pixel where the frame, warped at half
    /// resolution (every second pixel of every second row of the canvas), differs from
    /// the background on the road as the foreground test has it (any channel beyond
    /// `fg_levels` of the background times the gain), and that gain, measured on the
    /// same grid. A pixel left after the masks' opening lies in a 3×3 block of changed
    /// pixels, which holds such a grid pixel: the block lies in these tiles.
    pub(super) fn changed_tiles(
        &self,
        frame_bgr: &Mat,
        canvas_from_frame: &Homography,
        v: &[u8],
    ) -> opencv::Result<(Tiles, f32)> {
        let (width, height) = (self.size.width as usize, self.size.height as usize);
        let (cw, ch) = (width.div_ceil(2), height.div_ceil(2));
        let half = Homography::from_row_major([0.5, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0])
            .compose(canvas_from_frame);
        // Coarse pixel (i, j) is canvas pixel (2i, 2j).
        let coarse = warp_to_reference_within(
            frame_bgr,
            &half,
            Size::new(cw as i32, ch as i32),
            Some(&self.coarse_region),
        )?;
        let c = coarse.data_bytes()?;
        let at = |p: usize| {
            let i = (p / width / 2) * cw + (p % width) / 2;
            &c[i * 3..i * 3 + 3]
        };
        let gain = frame_gain(&self.gain_grid, &self.background, v, at);
        let unchanged = unchanged_levels(gain, self.cfg.fg_levels as f32);
        let bg = &self.background;
        let mut tiles = Tiles::none(width, height);
        let reach = OPENING_REACH_PX;
        for y in (0..height).step_by(2) {
            let (row, coarse_row) = (y * width, (y / 2) * cw);
            for run in self.road_runs_in_row(y) {
                let (s, e) = (run.start, run.end);
                // The even pixels of the run, sliced once: the canvas's every second
                // pixel and the coarse image's every pixel.
                let x0 = s - row + (s - row) % 2;
                let x1 = e - row;
                if x0 >= x1 {
                    continue;
                }
                let n = (x1 - x0).div_ceil(2);
                let (p0, i0) = (row + x0, coarse_row + x0 / 2);
                let valid = v[p0..p0 + 2 * n - 1].iter().step_by(2);
                let frame = c[i0 * 3..(i0 + n) * 3].chunks_exact(3);
                let back = bg[p0 * 3..(p0 + 2 * n - 1) * 3].chunks(6);
                for (j, ((&ok, px), bp)) in valid.zip(frame).zip(back).enumerate() {
                    if ok == 0 || unchanged.matches(px, bp) {
                        continue;
                    }
                    let x = x0 + 2 * j;
                    // The square around it that the opening reaches: the tiles of its
                    // corners, within the canvas.
                    for (dx, dy) in [
                        (-reach, -reach),
                        (reach, -reach),
                        (-reach, reach),
                        (reach, reach),
                    ] {
                        tiles.mark(
                            (x as i64 + dx).clamp(0, width as i64 - 1),
                            (y as i64 + dy).clamp(0, height as i64 - 1),
                        );
                    }
                }
            }
        }
        Ok((tiles, gain))
    }

    /// The rectangles of `tiles` that lie in the warp region.
    pub(super) fn warp_rects(&self, tiles: &Tiles) -> Vec<core::Rect> {
        let height = self.size.height as usize;
        let mut rects = Vec::new();
        for (ty, band) in self.warp_bands.iter().enumerate() {
            let (y0, y1) = (ty * TILE_PX, ((ty + 1) * TILE_PX).min(height));
            for (x0, x1) in intersect_runs(&tiles.column_runs(ty), band) {
                rects.push(core::Rect::new(
                    x0 as i32,
                    y0 as i32,
                    (x1 - x0) as i32,
                    (y1 - y0) as i32,
                ));
            }
        }
        merge_down(rects)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W};
    use super::*;
    use opencv::core::Rect;

    #[test]
    fn a_kept_canvas_is_black_again_once_cleared() {
        let mut mat =
            Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(0.0)).unwrap();
        let written = vec![Rect::new(0, 0, 16, 16), Rect::new(40, 32, 48, 16)];
        for r in &written {
            Mat::roi_mut(&mut mat, *r)
                .unwrap()
                .set_to_def(&Scalar::all(77.0))
                .unwrap();
        }
        let mat = WarpCanvas { mat, written }.cleared().unwrap();
        assert!(mat.data_bytes().unwrap().iter().all(|&b| b == 0));
    }
}
