//! The classical detector, the embedded default (no model file): each stabilized frame
//! against the recording's empty-road background; foreground where a channel differs,
//! minus shadows (the road darkened evenly in all channels); morphology; one oriented box
//! per blob (its minimum-area rectangle), split at necks when queued vehicles touch, and
//! completed to the class's typical length when cut by the frame's border.
//!
//! Works in canvas pixels, and reports in reference-frame pixels; the scale
//! (`m_per_px`) turns sizes into classes. A frame's steps, in [`ClassicalDetector::detect`]:
//!
//! - `search`: the tiles where the frame changed, found at half resolution, and the
//!   frame warped onto the canvas there;
//! - `foreground`: the per-pixel test (foreground, shadows, ghosts) and the masks'
//!   morphology, with the frame's exposure gain;
//! - `dark`: dark vehicles among the shadow-like blobs, and the side the shadows fall;
//! - `blobs`: one box per blob, pieces of one vehicle joined, boxes cut by the border
//!   completed; `split`: blobs of several vehicles cut at their necks;
//! - the refinements over what the background holds (`census`): boxes of one vehicle
//!   joined (`join`), boxes completed (`complete`), dark glass taken in (`glass`).
//!
//! `config` holds the tuning and the named thresholds of every step.

mod blobs;
mod census;
mod complete;
mod config;
mod dark;
mod foreground;
mod glass;
mod join;
mod search;
mod split;
#[cfg(test)]
mod test_support;

pub use config::ClassicalConfig;

use super::background::{
    Background, frame_footprint, lum, mask_cover, median_ratio, warp_into, warp_to_reference_within,
};
use super::canvas::Canvas;
use super::tiles::Tiles;
use census::FramePixels;
use config::FRAME_INSET_PX;
use dark::shadow_side;
use foreground::{PixelRun, frame_gain};
use opencv::core::{self, Mat, Scalar, Size};
use opencv::prelude::*;
use search::WarpCanvas;
use urbanflow::detection::Detection;
use urbanflow::geometry::Homography;

/// Detects vehicles in stabilized frames of one recording.
pub struct ClassicalDetector {
    cfg: ClassicalConfig,
    background: Vec<u8>,
    /// The background's local and typical road colours (read through `known_colour`
    /// and `colours_cover` only).
    road_colour: Vec<u8>,
    road_typical: Vec<u8>,
    /// The background's canvas: the detector works on it, its detections leave in
    /// reference-frame pixels.
    canvas: Canvas,
    /// The pixels whose ratio to the background gives a frame's exposure gain (on the
    /// half-resolution grid: even rows and columns).
    gain_grid: Vec<usize>,
    size: Size,
    /// 255 on the road (detections elsewhere are dropped).
    road: Option<Vec<u8>>,
    /// The road's runs of pixels in each row (every row whole without a road mask): the
    /// foreground is tested there only...
    road_runs: Vec<PixelRun>,
    /// ...those of row `y` being `road_runs[road_rows[y]..road_rows[y + 1]]`.
    road_rows: Vec<usize>,
    /// The columns `x0..x1` a frame is warped into in each band of
    /// [`super::tiles::TILE_PX`] rows: those covering the road and its margin, or all of
    /// them without a road mask.
    warp_bands: Vec<Vec<(usize, usize)>>,
    /// The warp region at half resolution (coarse pixel `(i, j)` is canvas pixel
    /// `(2i, 2j)`).
    coarse_region: Vec<core::Rect>,
    /// The full-resolution canvas of the last frame, kept for the next one (a detector
    /// works on one frame at a time, on one thread).
    scratch: std::cell::RefCell<Option<WarpCanvas>>,
}

/// The road's colour (BGR) at canvas pixel `p` in one of the background's buffers of
/// road colours (`road_colour`, `road_typical`: 0 where unknown), when it is known.
fn known_colour(colours: &[u8], p: usize) -> Option<&[u8]> {
    colours.get(p * 3..p * 3 + 3).filter(|rc| rc[0] != 0)
}

/// Whether a buffer of road colours covers all `n_px` pixels of the canvas (it is empty
/// when the background did not measure that colour).
fn colours_cover(colours: &[u8], n_px: usize) -> bool {
    colours.len() == n_px * 3
}

impl ClassicalDetector {
    pub fn new(
        background: &Background,
        road_mask: Option<&Mat>,
        cfg: ClassicalConfig,
    ) -> opencv::Result<Self> {
        let size = Size::new(background.width as i32, background.height as i32);
        let road = match road_mask {
            Some(m) => Some(m.data_bytes()?.to_vec()),
            None => None,
        };
        let (width, height) = (size.width as usize, size.height as usize);
        let region = search::warp_region(&background.canvas, road_mask, &cfg, width, height)?;
        let (road_runs, road_rows) = foreground::road_runs(road.as_deref(), width, height);
        let mut detector = ClassicalDetector {
            road_runs,
            road_rows,
            cfg,
            background: background.image.clone(),
            road_colour: background.road_colour.clone(),
            road_typical: background.road_typical.clone(),
            canvas: background.canvas,
            gain_grid: region.gain_grid,
            size,
            road,
            warp_bands: region.bands,
            coarse_region: Vec::new(),
            scratch: std::cell::RefCell::new(None),
        };
        detector.coarse_region =
            search::at_half_resolution(&detector.warp_rects(&Tiles::all(width, height)));
        Ok(detector)
    }

    /// The vehicles of one frame (BGR, its own pixels) registered by `ref_from_frame`,
    /// in reference-frame pixels.
    pub fn detect(
        &self,
        frame_index: u32,
        frame_bgr: &Mat,
        ref_from_frame: &Homography,
    ) -> opencv::Result<Vec<Detection>> {
        let canvas_from_frame = self.canvas.canvas_from_ref().compose(ref_from_frame);
        let (width, height) = (self.size.width as usize, self.size.height as usize);
        let valid = frame_footprint(
            frame_bgr.size()?,
            &canvas_from_frame,
            self.size,
            FRAME_INSET_PX,
        )?;
        let v = valid.data_bytes()?;
        let (tiles, coarse_gain) = if self.cfg.coarse_search {
            let (tiles, gain) = self.changed_tiles(frame_bgr, &canvas_from_frame, v)?;
            (tiles, Some(gain))
        } else {
            (Tiles::all(width, height), None)
        };
        // Black but where this frame is warped (read only there), as a new canvas would be.
        let mut warped = match self.scratch.take() {
            Some(c) => c.cleared()?,
            None => Mat::new_size_with_default(self.size, core::CV_8UC3, Scalar::all(0.0))?,
        };
        let mut written = self.warp_rects(&tiles);
        warp_into(frame_bgr, &canvas_from_frame, &mut warped, &written)?;
        let gain = match coarse_gain {
            Some(g) => g,
            None => {
                let w = warped.data_bytes()?;
                frame_gain(&self.gain_grid, &self.background, v, |p| {
                    &w[p * 3..p * 3 + 3]
                })
            }
        };
        let (mask, shadow_like) = self.masks_within(&warped, &valid, gain, &tiles)?;
        let mut found = self.boxes(frame_index, &mask, &valid)?;
        let dark = shadow_like.data_bytes()?;
        let sun = shadow_side(&found, dark, width);
        // The refinements read the frame beyond the blobs: those pixels are warped
        // before each step that reads them.
        let mut warped_tiles = tiles;
        let mut warp_for = |reach: Tiles, warped: &mut Mat| -> opencv::Result<()> {
            let missing = reach.minus(&warped_tiles);
            if missing.count() > 0 {
                let rects = self.warp_rects(&missing);
                warp_into(frame_bgr, &canvas_from_frame, warped, &rects)?;
                written.extend(rects);
                warped_tiles.add(&missing);
            }
            Ok(())
        };
        let refined = colours_cover(&self.road_typical, v.len());
        let masks = FramePixels {
            warped: &[],
            valid: v,
            mask: mask.data_bytes()?,
            dark,
            gain,
        };
        loop {
            if refined {
                warp_for(self.join_reach(&found), &mut warped)?;
            }
            let px = FramePixels {
                warped: warped.data_bytes()?,
                ..masks
            };
            if !self.join_one(&mut found, &px) {
                break;
            }
        }
        if refined {
            warp_for(self.completion_reach(&found), &mut warped)?;
        }
        let px = FramePixels {
            warped: warped.data_bytes()?,
            ..masks
        };
        let boxes_found = found.clone();
        for d in found.iter_mut().filter(|d| !d.truncated) {
            self.complete_in_background(d, &px);
            if let Some(sun) = sun {
                self.extend_over_glass(d, dark, mask.data_bytes()?, sun, &boxes_found);
            }
        }
        for d in &mut found {
            self.canvas.to_reference(d);
        }
        self.scratch.replace(Some(WarpCanvas {
            mat: warped,
            written,
        }));
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::{H, W, background, paint};
    use super::*;
    use crate::cvmat::mat_from_slice;

    #[test]
    fn a_detector_sees_each_frame_as_a_new_one_would() {
        // It keeps its canvas from frame to frame: nothing of a frame may show in the next.
        const BODY: [u8; 3] = [30, 30, 150];
        let road = vec![100u8; (W * H * 3) as usize];
        let mut bg = background(road.clone(), road.clone());
        bg.road_typical = road.clone();
        let frames: Vec<(Mat, Homography)> = [(20..70, 0.0), (60..110, 0.0), (140..190, 3.0)]
            .into_iter()
            .map(|(xs, shift)| {
                let mut f = road.clone();
                paint(&mut f, xs, BODY);
                let m = mat_from_slice(&f, 3, H as usize).unwrap();
                (m, Homography::translation(shift, 0.0))
            })
            .collect();
        let fresh = |i: usize| {
            let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
            d.detect(0, &frames[i].0, &frames[i].1).unwrap()
        };
        let kept = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
        for i in [0, 1, 2, 0, 2, 1] {
            let found = kept.detect(0, &frames[i].0, &frames[i].1).unwrap();
            assert_eq!(found.len(), 1, "frame {i}: {found:?}");
            assert_eq!(found, fresh(i), "frame {i}");
        }
    }
}
