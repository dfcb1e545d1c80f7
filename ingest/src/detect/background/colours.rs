//! The road colours around each pixel: the local mean of the unambiguous pixels, the
//! typical colour (medians over cells), the colour seen most often in the samples; and
//! per pixel the samples that differ from the background.

use super::parts::{in_parts, ranges, run_all, split_mut};
use super::pixels::{data_at, data_level, differs, has_data, lum, no_data, pixel};
use super::states::channel_median;
use opencv::core::{self, Mat, Point, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// The side of the cells that typical colours are taken over, px: a colour per cell of
/// 256 pixels, not per pixel (on a 4K canvas a colour per pixel is 100 MB).
pub(super) const CELL_PX: usize = 16;

/// A typical colour (`local_median`) needs this many cells with a colour around it: any
/// cell of road that was seen gives the colour of the road around.
const TYPICAL_MIN_CELLS: usize = 1;

/// The colours seen most often (`local_road_mode`) are binned by brightness (the sum of
/// the channels, 0 to 765) in bins of this many levels: 64 bins.
const MODE_BIN_LEVELS: usize = 12;

/// The brightness bins of `local_road_mode`.
const MODE_BINS: usize = 3 * 256 / MODE_BIN_LEVELS;

/// The peak of the brightness histogram is taken over the bins this far on either side
/// of one (three bins, 36 levels), and the colours of the bins as far from the peak are
/// the road's: the road's brightness varies across a cell and over the recording.
const MODE_PEAK_REACH_BINS: usize = 1;

/// The cells around a cell (`spread_cells`) reach at least this far on each side, cells,
/// however small the window: a cell and its eight neighbours.
const SPREAD_MIN_REACH_CELLS: usize = 1;

/// A local mean needs a box-filtered weight above this, px: the weight is a sum of
/// ones (one per unambiguous pixel), so anything above a half is a pixel at least.
const MEAN_MIN_WEIGHT_PX: f32 = 0.5;

/// The typical colour around each pixel of the pixels not `excluded`: per cell of `CELL_PX`
/// px the channel medians (of `min_px` pixels or more), then the medians of those over
/// the cells within about `window` px. Medians, not means: the
/// lane markings, kerbs and stains next to a lane are a minority of any neighbourhood
/// and do not pull the road's colour towards theirs.
pub(super) fn local_median(
    image: &[u8],
    excluded: &[u8],
    w: usize,
    h: usize,
    window: i32,
    min_px: usize,
    threads: usize,
) -> CellColours {
    let (cw, ch) = (w.div_ceil(CELL_PX), h.div_ceil(CELL_PX));
    // Rows of cells in parts, one per thread.
    let cells: Vec<Option<[u8; 3]>> = in_parts(ch, threads, |rows| {
        let mut cells = Vec::with_capacity(rows.len() * cw);
        let mut chan: Vec<u8> = Vec::with_capacity(CELL_PX * CELL_PX);
        let mut vals: Vec<[u8; 3]> = Vec::with_capacity(CELL_PX * CELL_PX);
        for cy in rows {
            for cx in 0..cw {
                vals.clear();
                for y in cy * CELL_PX..((cy + 1) * CELL_PX).min(h) {
                    for x in cx * CELL_PX..((cx + 1) * CELL_PX).min(w) {
                        let p = y * w + x;
                        if excluded[p] == 0
                            && let Some(px) = pixel(image, p)
                        {
                            vals.push(px);
                        }
                    }
                }
                cells.push((vals.len() >= min_px).then(|| channel_median(&vals, &mut chan)));
            }
        }
        cells
    });
    spread_cells(&cells, w, h, window, TYPICAL_MIN_CELLS)
}

/// The cells of a road colour by `local_road_mode` must have this many cells with a
/// colour around them: the colour seen most often is the road's where the traffic drove
/// over a wide area, not where the only pixels that ever changed are those a vehicle
/// waited on.
const MODE_MIN_CELLS: usize = 9;

/// The typical road colour around each pixel from the samples themselves: per cell of
/// `CELL_PX` px, over the pixels not `excluded` in every sample, the colours of the most
/// common brightness (the road: it shows in every gap between vehicles, in one colour,
/// while the vehicles that pass or wait there each have their own), at least `min_px`
/// of them; then the medians of those over the cells within about `window` px (of
/// `MODE_MIN_CELLS` at least). A cell
/// a vehicle waited on for most of the recording still gives the road, where the
/// background image there may not.
pub(super) fn local_road_mode(
    samples: &[Vec<u8>],
    excluded: &[u8],
    w: usize,
    h: usize,
    window: i32,
    min_px: usize,
    threads: usize,
) -> CellColours {
    let (cw, ch) = (w.div_ceil(CELL_PX), h.div_ceil(CELL_PX));
    // Rows of cells in parts, one per thread.
    let cells: Vec<Option<[u8; 3]>> = in_parts(ch, threads, |rows| {
        let mut cells = Vec::with_capacity(rows.len() * cw);
        let mut hist = [0usize; MODE_BINS];
        let mut chan: Vec<u8> = Vec::new();
        let mut vals: Vec<[u8; 3]> = Vec::new();
        for cy in rows {
            for cx in 0..cw {
                let pixels = || {
                    (cy * CELL_PX..((cy + 1) * CELL_PX).min(h))
                        .flat_map(move |y| {
                            (cx * CELL_PX..((cx + 1) * CELL_PX).min(w)).map(move |x| y * w + x)
                        })
                        .filter(|&p| excluded[p] == 0)
                };
                hist.fill(0);
                for p in pixels() {
                    for px in data_at(samples, p) {
                        hist[lum(&px) as usize / MODE_BIN_LEVELS] += 1;
                    }
                }
                // The peak of the histogram summed over neighbouring bins.
                let reach = MODE_PEAK_REACH_BINS;
                let peak = (reach..MODE_BINS - reach)
                    .max_by_key(|&b| hist[b - reach..=b + reach].iter().sum::<usize>())
                    .unwrap_or(reach);
                vals.clear();
                for p in pixels() {
                    for px in data_at(samples, p) {
                        if (lum(&px) as usize / MODE_BIN_LEVELS).abs_diff(peak) <= reach {
                            vals.push(px);
                        }
                    }
                }
                cells.push((vals.len() >= min_px).then(|| channel_median(&vals, &mut chan)));
            }
        }
        cells
    });
    spread_cells(&cells, w, h, window, MODE_MIN_CELLS)
}

/// A colour per cell of `CELL_PX` px (BGR), unknown where `None`: the typical colours
/// around, kept per cell rather than per pixel (on a 4K canvas a colour per pixel is
/// 100 MB).
#[derive(Debug, Clone)]
pub(super) struct CellColours {
    /// The canvas's width, px, and the grid's width, cells.
    pub(super) w: usize,
    pub(super) cw: usize,
    pub(super) cells: Vec<Option<[f32; 3]>>,
}

impl CellColours {
    /// The colour at pixel `p` (`y × w + x`).
    pub(super) fn at(&self, p: usize) -> Option<&[f32; 3]> {
        let (x, y) = (p % self.w, p / self.w);
        self.cells[(y / CELL_PX) * self.cw + x / CELL_PX].as_ref()
    }

    /// One colour everywhere on a `w` × `h` canvas.
    #[cfg(test)]
    pub(super) fn uniform(w: usize, h: usize, c: [f32; 3]) -> CellColours {
        let cw = w.div_ceil(CELL_PX);
        CellColours {
            w,
            cw,
            cells: vec![Some(c); cw * h.div_ceil(CELL_PX)],
        }
    }

    /// Per pixel (BGR), `NO_DATA` where unknown.
    pub(super) fn to_pixels(&self, h: usize) -> Vec<u8> {
        let mut out = no_data(self.w * h);
        for (p, px) in out.chunks_exact_mut(3).enumerate() {
            if let Some(c) = self.at(p) {
                for i in 0..3 {
                    px[i] = data_level(c[i]);
                }
            }
        }
        out
    }
}

/// The channel medians of the cell colours within about `window` px of each cell, where
/// there are `min_cells` of them or more.
fn spread_cells(
    cells: &[Option<[u8; 3]>],
    w: usize,
    h: usize,
    window: i32,
    min_cells: usize,
) -> CellColours {
    let (cw, ch) = (w.div_ceil(CELL_PX), h.div_ceil(CELL_PX));
    let mut chan: Vec<u8> = Vec::new();
    let mut vals: Vec<[u8; 3]> = Vec::new();
    let k = ((window as usize).div_ceil(CELL_PX) / 2).max(SPREAD_MIN_REACH_CELLS) as isize;
    let mut smooth: Vec<Option<[f32; 3]>> = vec![None; cw * ch];
    for cy in 0..ch as isize {
        for cx in 0..cw as isize {
            vals.clear();
            for dy in -k..=k {
                for dx in -k..=k {
                    let (x, y) = (cx + dx, cy + dy);
                    let inside = x >= 0 && y >= 0 && (x as usize) < cw && (y as usize) < ch;
                    if let Some(c) = inside
                        .then(|| cells[y as usize * cw + x as usize])
                        .flatten()
                    {
                        vals.push(c);
                    }
                }
            }
            if !vals.is_empty() && vals.len() >= min_cells {
                smooth[cy as usize * cw + cx as usize] =
                    Some(channel_median(&vals, &mut chan).map(|v| v as f32));
            }
        }
    }
    CellColours {
        w,
        cw,
        cells: smooth,
    }
}

/// A colour per pixel (BGR, levels) where one is known: the local means. Kept flat, with
/// `UNKNOWN_MEAN` in every channel where none is known (an `Option` per pixel would take
/// a third more of what is 100 MB on a 4K canvas).
pub(super) struct LocalMeans(Vec<f32>);

/// What `LocalMeans` holds where no colour is known: no mean of levels is negative.
const UNKNOWN_MEAN: f32 = -1.0;

impl LocalMeans {
    /// The colour at pixel `p` (`y × w + x`), `None` where unknown.
    pub(super) fn at(&self, p: usize) -> Option<&[f32]> {
        let c = &self.0[p * 3..p * 3 + 3];
        (c[0] >= 0.0).then_some(c)
    }

    /// Per pixel (BGR), `NO_DATA` where unknown.
    pub(super) fn to_pixels(&self) -> Vec<u8> {
        let mut out = no_data(self.0.len() / 3);
        for (p, px) in out.chunks_exact_mut(3).enumerate() {
            if let Some(c) = self.at(p) {
                for (v, &m) in px.iter_mut().zip(c) {
                    *v = data_level(m);
                }
            }
        }
        out
    }
}

/// The mean colour of the pixels without a second value in a `window` square around each
/// pixel (normalised box filter), where there is one.
pub(super) fn local_mean(
    image: &[u8],
    has_alt: &[u8],
    w: usize,
    h: usize,
    window: i32,
) -> opencv::Result<LocalMeans> {
    let mut weighted = vec![0f32; w * h * 3];
    let mut weight = vec![0f32; w * h];
    for p in 0..w * h {
        if has_alt[p] == 0
            && let Some(px) = pixel(image, p)
        {
            weight[p] = 1.0;
            for c in 0..3 {
                weighted[p * 3 + c] = px[c] as f32;
            }
        }
    }
    let blur = |v: &[f32], ch: i32| -> opencv::Result<Mat> {
        let m = crate::cvmat::mat_from_slice(v, ch, h)?;
        let mut out = Mat::default();
        imgproc::box_filter(
            &m,
            &mut out,
            -1,
            Size::new(window, window),
            Point::new(-1, -1),
            false,
            core::BORDER_CONSTANT,
        )?;
        Ok(out)
    };
    // Each buffer goes once blurred: on a 4K canvas, f32 colours take 100 MB.
    let sum = blur(&weighted, 3)?;
    drop(weighted);
    let n = blur(&weight, 1)?;
    drop(weight);
    let (sum, n) = (sum.reshape(1, 1)?, n.reshape(1, 1)?);
    let (sum, n) = (sum.data_typed::<f32>()?, n.data_typed::<f32>()?);
    let mut out = vec![UNKNOWN_MEAN; w * h * 3];
    for p in 0..w * h {
        if n[p] > MEAN_MIN_WEIGHT_PX {
            for c in 0..3 {
                out[p * 3 + c] = sum[p * 3 + c] / n[p];
            }
        }
    }
    Ok(LocalMeans(out))
}

/// Per pixel: the samples differing from the background, and those holding data (on
/// `threads` threads).
pub(super) fn counts(
    samples: &[Vec<u8>],
    image: &[u8],
    levels: u8,
    threads: usize,
) -> (Vec<u16>, Vec<u16>) {
    let n_px = image.len() / 3;
    let (mut fg, mut valid) = (vec![0u16; n_px], vec![0u16; n_px]);
    // The pixels in parts, one per thread.
    let count = |p0: usize, fg: &mut [u16], valid: &mut [u16]| {
        let image = &image[p0 * 3..(p0 + fg.len()) * 3];
        for s in samples {
            let s = &s[p0 * 3..(p0 + fg.len()) * 3];
            for (i, (q, b)) in s.chunks_exact(3).zip(image.chunks_exact(3)).enumerate() {
                if has_data(q) {
                    valid[i] += 1;
                    if differs(q, b, levels) {
                        fg[i] += 1;
                    }
                }
            }
        }
    };
    let parts = ranges(n_px, threads);
    let fgs = split_mut(&mut fg, &parts);
    let valids = split_mut(&mut valid, &parts);
    let count = &count;
    let jobs = parts
        .iter()
        .zip(fgs.into_iter().zip(valids))
        .map(|(range, (fg, valid))| {
            let p0 = range.start;
            move || count(p0, fg, valid)
        })
        .collect();
    run_all(jobs);
    (fg, valid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::background::test_scenes::*;

    #[test]
    fn the_road_colour_for_the_repair_is_the_most_common_brightness_in_the_samples() {
        // Over the whole lane one grey van waits (samples 0..4), then the road shows
        // (4..9), then a white van (9..12): each pixel's median is the grey van, the
        // colour seen most often is the road's.
        let (_, samples) = samples_of(12, 13, |k, f| match k {
            0..4 => paint(f, 0, 0, W, H, [120, 122, 128]),
            4..9 => {}
            _ => paint(f, 0, 0, W, H, [200, 205, 210]),
        });
        let medians = per_channel_medians(&samples);
        let nothing = vec![0u8; W * H];
        let p = 10 * W + 30;
        let by_image = local_median(&medians, &nothing, W, H, 113, 16, 2);
        let grey = by_image.at(p).unwrap();
        assert!(grey[0] > 110.0, "the medians hold the grey van: {grey:?}");
        let mode = local_road_mode(&samples, &nothing, W, H, 113, 16, 2);
        let road = mode.at(p).unwrap();
        assert!(
            road.iter().all(|&c| (c - 88.0).abs() <= 6.0),
            "road colour {road:?}"
        );
        // Pixels left out (never driven) give nothing.
        let all = vec![255u8; W * H];
        let none = local_road_mode(&samples, &all, W, H, 113, 16, 2);
        assert!(none.cells.iter().all(Option::is_none));
    }
}
