//! The per-pixel test of a frame against the background: the frame's exposure gain, the
//! levels that still match the background, and each changed pixel's kind (vehicle,
//! shadow, or the road coming back: a ghost); then the masks' morphology, with the dark
//! vehicles among the shadows ([`super::dark`]).

use super::config::{
    GAIN_MIN_BACKGROUND_LUM_LEVELS, GHOST_LOCAL_ROAD_GAP_FG_MULTIPLE,
    GHOST_TYPICAL_ROAD_GAP_FG_MULTIPLE, MIN_BACKGROUND_LEVEL,
};
use super::dark::{Run, dark_vehicles, row_runs};
use super::{ClassicalDetector, known_colour, lum, median_ratio};
use crate::detect::bitmask::BitMask;
use crate::detect::tiles::{TILE_PX, Tiles, intersect_runs};
use opencv::core::{self, Mat};
use opencv::prelude::*;

/// A run of pixels in one row of the canvas: row-major pixel indices `start..end`.
#[derive(Debug, Clone, Copy)]
pub(super) struct PixelRun {
    pub(super) start: usize,
    pub(super) end: usize,
}

impl PixelRun {
    fn pixels(self) -> std::ops::Range<usize> {
        self.start..self.end
    }
}

/// The road's runs of pixels in each row of a canvas `width` x `height` (every row whole
/// without a road mask), and where each row's runs start: those of row `y` are
/// `runs[rows[y]..rows[y + 1]]`.
pub(super) fn road_runs(
    road: Option<&[u8]>,
    width: usize,
    height: usize,
) -> (Vec<PixelRun>, Vec<usize>) {
    let mut road_runs = Vec::new();
    let mut road_rows = vec![0];
    for y in 0..height {
        match road {
            Some(r) => {
                let row = &r[y * width..(y + 1) * width];
                let mut runs: Vec<Run> = Vec::new();
                row_runs(row, row, y, &mut runs);
                road_runs.extend(runs.iter().map(|r| PixelRun {
                    start: y * width + r.x0,
                    end: y * width + r.x1,
                }));
            }
            None => road_runs.push(PixelRun {
                start: y * width,
                end: (y + 1) * width,
            }),
        }
        road_rows.push(road_runs.len());
    }
    (road_runs, road_rows)
}

/// The frame levels `lo..=hi` that a channel may take and still match one background
/// level; empty (`lo > hi`) when none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct LevelRange {
    pub(super) lo: u8,
    pub(super) hi: u8,
}

/// For each background level, the [`LevelRange`] that matches it.
pub(super) struct UnchangedLevels([LevelRange; 256]);

impl UnchangedLevels {
    /// Whether every channel of the frame's pixel `px` matches the background's `bp`.
    pub(super) fn matches(&self, px: &[u8], bp: &[u8]) -> bool {
        (0..3).all(|k| {
            let LevelRange { lo, hi } = self.0[bp[k] as usize];
            (lo..=hi).contains(&px[k])
        })
    }
}

/// For each background level `b`, the frame levels that a channel may take and still
/// match the background (within `fg_levels` of `b` times the frame's `gain`, as the
/// foreground test has it). Built per frame, by evaluating that test, so that the table
/// and the test agree to the last rounding.
pub(super) fn unchanged_levels(gain: f32, fg_levels: f32) -> UnchangedLevels {
    let mut table = [LevelRange { lo: 1, hi: 0 }; 256];
    for (b, entry) in table.iter_mut().enumerate() {
        let level = (b as f32 * gain).max(MIN_BACKGROUND_LEVEL);
        let near = |x: u8| (x as f32 - level).abs() <= fg_levels;
        if let Some(lo) = (0..=255u8).find(|&x| near(x)) {
            let hi = (lo..=255u8).take_while(|&x| near(x)).last().unwrap_or(lo);
            *entry = LevelRange { lo, hi };
        }
    }
    UnchangedLevels(table)
}

/// The frame's exposure relative to the background: the median luminance ratio over a
/// sparse grid of pixels (vehicles are a minority of them).
pub(super) fn frame_gain<'a>(
    grid: &[usize],
    background: &[u8],
    valid: &[u8],
    frame_at: impl Fn(usize) -> &'a [u8],
) -> f32 {
    let mut ratios: Vec<f32> = grid
        .iter()
        .copied()
        .filter(|&p| valid[p] != 0)
        .filter_map(|p| {
            let (a, b) = (lum(frame_at(p)), lum(&background[p * 3..p * 3 + 3]));
            (b > GAIN_MIN_BACKGROUND_LUM_LEVELS && a > 0.0).then(|| a / b)
        })
        .collect();
    median_ratio(&mut ratios).unwrap_or(1.0)
}

/// Which raw mask a pixel that differs from the background sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Changed {
    /// A vehicle.
    Vehicle,
    /// Darkened evenly: a shadow or a dark vehicle.
    Shadow,
}

/// Whether a pixel `px` that differs from the background `bp` is the road showing where
/// the background holds a vehicle no road was seen under (it has left): `px` within
/// `ghost_levels` of the road colour of `colours` at `p`, the background farther than
/// `bg_far` from it.
fn is_ghost(
    colours: &[u8],
    p: usize,
    px: &[u8],
    bp: &[u8],
    gain: f32,
    ghost_levels: f32,
    bg_far: f32,
) -> bool {
    known_colour(colours, p).is_some_and(|rc| {
        let (mut to_road, mut bg_to_road) = (0.0f32, 0.0f32);
        for c in 0..3 {
            let road = rc[c] as f32 * gain;
            to_road = to_road.max((px[c] as f32 - road).abs());
            bg_to_road = bg_to_road.max((bp[c] as f32 * gain - road).abs());
        }
        to_road <= ghost_levels && bg_to_road > bg_far
    })
}

impl ClassicalDetector {
    /// The foreground mask (255 = vehicle) of a warped frame.
    pub fn foreground(&self, warped: &Mat, valid: &Mat) -> opencv::Result<Mat> {
        let w = warped.data_bytes()?;
        let v = valid.data_bytes()?;
        let gain = frame_gain(&self.gain_grid, &self.background, v, |p| {
            &w[p * 3..p * 3 + 3]
        });
        let all = Tiles::all(self.size.width as usize, self.size.height as usize);
        Ok(self.masks_within(warped, valid, gain, &all)?.0)
    }

    /// The foreground mask and the mask of what is darkened evenly there and was not
    /// taken for a vehicle (shadows, and dark glass at a vehicle's end), 255 = set, of a
    /// frame whose exposure `gain` is known, tested in `tiles` only (the rest is unset).
    pub(super) fn masks_within(
        &self,
        warped: &Mat,
        valid: &Mat,
        gain: f32,
        tiles: &Tiles,
    ) -> opencv::Result<(Mat, Mat)> {
        let tested = self.tested_runs(tiles);
        let (vehicles_raw, shadow_raw) =
            self.raw_masks(warped.data_bytes()?, valid.data_bytes()?, gain, &tested);
        self.settled_masks(&vehicles_raw, &shadow_raw)
    }

    /// The road's runs of pixels in row `y`.
    pub(super) fn road_runs_in_row(&self, y: usize) -> &[PixelRun] {
        &self.road_runs[self.road_rows[y]..self.road_rows[y + 1]]
    }

    /// The road's runs within the tiles, row by row: the pixels the foreground test reads.
    fn tested_runs(&self, tiles: &Tiles) -> Vec<PixelRun> {
        let width = self.size.width as usize;
        let mut tested = Vec::new();
        let mut road = Vec::new();
        for ty in 0..tiles.rows {
            let columns = tiles.column_runs(ty);
            if columns.is_empty() {
                continue;
            }
            let rows = ty * TILE_PX..((ty + 1) * TILE_PX).min(self.size.height as usize);
            for y in rows {
                road.clear();
                road.extend(
                    self.road_runs_in_row(y)
                        .iter()
                        .map(|r| (r.start - y * width, r.end - y * width)),
                );
                tested.extend(
                    intersect_runs(&road, &columns)
                        .into_iter()
                        .map(|(s, e)| PixelRun {
                            start: y * width + s,
                            end: y * width + e,
                        }),
                );
            }
        }
        tested
    }

    /// The masks before morphology, over the `tested` pixels of a warped frame `w`
    /// (inside the frame, `v`): set in the first, foreground; in the second, darkened
    /// evenly (a shadow or a dark vehicle).
    fn raw_masks(&self, w: &[u8], v: &[u8], gain: f32, tested: &[PixelRun]) -> (BitMask, BitMask) {
        let (width, height) = (self.size.width as usize, self.size.height as usize);
        let mut vehicles_raw = BitMask::new(width, height);
        let mut shadow_raw = BitMask::new(width, height);
        let bg = &self.background;
        // On this thread alone: the frames keep the cores busy already.
        let stride = vehicles_raw.stride;
        let unchanged = unchanged_levels(gain, self.cfg.fg_levels as f32);
        {
            let (vehicle_out, shadow_out) = (&mut vehicles_raw.words, &mut shadow_raw.words);
            let set = |out: &mut [u64], i: usize| {
                out[(i / width) * stride + (i % width) / 64] |= 1 << (i % width % 64);
            };
            for p in tested.iter().flat_map(|r| r.pixels()) {
                if v[p] == 0 {
                    continue;
                }
                let (px, bp) = (&w[p * 3..p * 3 + 3], &bg[p * 3..p * 3 + 3]);
                // Most pixels are the background (every channel within `fg_levels` of it
                // times the gain, by the table): the ratios only where it changed.
                if unchanged.matches(px, bp) {
                    continue;
                }
                match self.changed(p, px, bp, gain) {
                    Some(Changed::Vehicle) => set(vehicle_out, p),
                    Some(Changed::Shadow) => set(shadow_out, p),
                    None => {}
                }
            }
        }
        (vehicles_raw, shadow_raw)
    }

    /// What canvas pixel `p` of the frame (`px`), which differs from the background
    /// (`bp`), is: `None` when it is the road coming back (a ghost), or darkened evenly
    /// but no darker than the road itself.
    fn changed(&self, p: usize, px: &[u8], bp: &[u8], gain: f32) -> Option<Changed> {
        let cfg = &self.cfg;
        let b = [
            (bp[0] as f32 * gain).max(MIN_BACKGROUND_LEVEL),
            (bp[1] as f32 * gain).max(MIN_BACKGROUND_LEVEL),
            (bp[2] as f32 * gain).max(MIN_BACKGROUND_LEVEL),
        ];
        let x = [px[0] as f32, px[1] as f32, px[2] as f32];
        let (mut rmin, mut rmax, mut rsum) = (f32::MAX, f32::MIN, 0.0f32);
        for c in 0..3 {
            let r = x[c] / b[c];
            rmin = rmin.min(r);
            rmax = rmax.max(r);
            rsum += r;
        }
        let r = rsum / 3.0;
        let shadow = r >= cfg.shadow_min_ratio
            && r <= cfg.shadow_max_ratio
            && rmax - rmin <= cfg.shadow_spread;
        if shadow {
            // Darker than the road itself, too (not the road coming back where the
            // background holds something brighter): its typical colour, which a vehicle
            // standing beside does not pull, else the local one.
            let on_road =
                known_colour(&self.road_typical, p).or_else(|| known_colour(&self.road_colour, p));
            let darker = on_road.is_none_or(|rc| {
                (0..3).all(|c| px[c] as f32 <= cfg.shadow_max_ratio * rc[c] as f32 * gain)
            });
            return darker.then_some(Changed::Shadow);
        }
        // A ghost: the road showing where the background holds a vehicle no road was
        // seen under (it has left), by the local road colour or the typical one (which
        // markings and stains around do not pull).
        let far = cfg.fg_levels as f32;
        let ghost = |colours: &[u8], bg_far: f32| {
            is_ghost(colours, p, px, bp, gain, cfg.ghost_levels, bg_far)
        };
        if ghost(&self.road_colour, GHOST_LOCAL_ROAD_GAP_FG_MULTIPLE * far)
            || ghost(&self.road_typical, GHOST_TYPICAL_ROAD_GAP_FG_MULTIPLE * far)
        {
            return None;
        }
        Some(Changed::Vehicle)
    }

    /// The masks after morphology (opened by a 3×3 square: specks go; closed by a 5×5
    /// ellipse: gaps close), as images: the vehicles with the dark ones among the
    /// shadows; and what is darkened evenly and is neither.
    fn settled_masks(
        &self,
        vehicles_raw: &BitMask,
        shadow_raw: &BitMask,
    ) -> opencv::Result<(Mat, Mat)> {
        let cfg = &self.cfg;
        let width = self.size.width as usize;
        let as_mat = |bits: &BitMask| -> opencv::Result<Mat> {
            // SAFETY: every byte is written by `write_bytes` before it is read.
            let mut m = unsafe { Mat::new_size(self.size, core::CV_8UC1)? };
            bits.write_bytes(m.data_bytes_mut()?);
            Ok(m)
        };
        let (vehicles_bits, shadow_bits) = (vehicles_raw.open3_close5(), shadow_raw.open3_close5());
        let mut vehicles = as_mat(&vehicles_bits)?;
        let shadow_like = as_mat(&shadow_bits)?;
        let k2 = cfg.m_per_px * cfg.m_per_px;
        let dark = dark_vehicles(
            &vehicles,
            &shadow_like,
            (cfg.dark_min_area_m2 / k2) as usize,
            cfg.dark_max_fg_share,
        )?;
        // The vehicles with the dark ones; what is darkened evenly and is neither.
        let mut left = as_mat(&shadow_bits.and_not(&vehicles_bits))?;
        let (out_px, left_px) = (vehicles.data_bytes_mut()?, left.data_bytes_mut()?);
        for r in dark {
            let run = r.y * width + r.x0..r.y * width + r.x1;
            out_px[run.clone()].fill(255);
            left_px[run].fill(0);
        }
        Ok((vehicles, left))
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W, all_valid, background};
    use super::*;
    use opencv::core::{Rect, Scalar, Size};
    use opencv::imgproc;

    #[test]
    fn the_table_of_unchanged_levels_is_the_foreground_test() {
        for gain in [0.7f32, 0.93, 1.0, 1.0137, 1.41] {
            let table = unchanged_levels(gain, 25.0);
            for b in 0..=255u8 {
                let level = (b as f32 * gain).max(1.0);
                let LevelRange { lo, hi } = table.0[b as usize];
                for x in 0..=255u8 {
                    let near = (x as f32 - level).abs() <= 25.0;
                    assert_eq!((lo..=hi).contains(&x), near, "gain {gain}, b {b}, x {x}");
                }
            }
        }
    }

    #[test]
    fn the_road_returning_under_a_vehicle_of_the_background_is_no_vehicle() {
        // The background still holds a white vehicle at x 50..100 (no road was seen under
        // it); the local road colour there is the asphalt around.
        let mut image = vec![90u8; (W * H * 3) as usize];
        for y in 40..60 {
            for x in 50..100 {
                let p = ((y * W + x) * 3) as usize;
                image[p..p + 3].fill(230);
            }
        }
        let bg = background(image, vec![90; (W * H * 3) as usize]);
        let d = ClassicalDetector::new(&bg, None, super::super::ClassicalConfig::new(0.1)).unwrap();
        // The frame: asphalt everywhere (the vehicle left), and a red car elsewhere.
        let mut frame =
            Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(92.0)).unwrap();
        imgproc::rectangle(
            &mut frame,
            Rect::new(120, 80, 48, 20),
            Scalar::new(40.0, 40.0, 200.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        let fg = d.foreground(&frame, &all_valid()).unwrap();
        let found = d.boxes(0, &fg, &all_valid()).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0].x_ref_px - 144.0).abs() < 1.5, "{:?}", found[0]);
        // The same by the typical road colour alone (the local mean unknown, as where
        // markings and the vehicle itself pull it), for a blue vehicle (no shadow's hue).
        let mut image = bg.image;
        for y in 40..60 {
            for x in 50..100 {
                let p = ((y * W + x) * 3) as usize;
                image[p..p + 3].copy_from_slice(&[200, 60, 40]);
            }
        }
        let mut bg = background(image, vec![0; (W * H * 3) as usize]);
        bg.road_typical = vec![90; (W * H * 3) as usize];
        let d = ClassicalDetector::new(&bg, None, super::super::ClassicalConfig::new(0.1)).unwrap();
        let fg = d.foreground(&frame, &all_valid()).unwrap();
        let found = d.boxes(0, &fg, &all_valid()).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
    }
}
