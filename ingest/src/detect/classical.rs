//! The classical detector, the embedded default (no model file): each stabilized frame
//! against the recording's empty-road background; foreground where a channel differs,
//! minus shadows (the road darkened evenly in all channels); morphology; one oriented box
//! per blob (its minimum-area rectangle), split at necks when queued vehicles touch, and
//! completed to the class's typical length when cut by the frame's border.
//!
//! Works in reference-frame pixels; the scale (`m_per_px`) turns sizes into classes.

use super::background::{
    Background, frame_footprint, lum, mask_cover, median_ratio, warp_into, warp_to_reference_within,
};
use super::bitmask::BitMask;
use super::canvas::Canvas;
use super::tiles::{TILE_PX, Tiles, intersect_runs};
use crate::cvmat::{disk, morph};
use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::detection::{
    Detection, MAX_VEHICLE_WIDTH_M, class_from_size, fold_axis, typical_size_m,
};
use urbanflow::geometry::{Homography, Vec2, unit};
use urbanflow::types::VehicleClass;

/// Tuning of the classical detector.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassicalConfig {
    /// Metres per reference-frame pixel.
    pub m_per_px: f64,
    /// Foreground when a channel differs from the background by more, grey levels.
    pub fg_levels: u8,
    /// Shadow: the road darkened to this ratio of the background (mean of the channels)...
    pub shadow_ratio: (f32, f32),
    /// ...with the channels' ratios this close together (shadows keep the road's hue;
    /// the codec's chroma sub-sampling blurs hue at edges, hence the slack).
    pub shadow_spread: f32,
    /// A blob of shadow-like pixels this large or larger, with less than
    /// `dark_max_fg_share` of foreground in it or touching it, is a dark vehicle (a
    /// black car on dark asphalt has a shadow's ratio; a shadow always touches the
    /// vehicle that casts it), m².
    pub dark_min_area_m2: f64,
    pub dark_max_fg_share: f64,
    /// Dark glass at a box's end away from the sun is taken in up to this far, and the
    /// hood beyond it up to `hood_max_m`, m (see `extend_over_glass`).
    pub glass_max_m: f64,
    pub hood_max_m: f64,
    /// The optics' and codec's blur widen a blob by this much on each side of the
    /// vehicle, px; boxes are shrunk by it.
    pub edge_spread_px: f64,
    /// A changed pixel this close to the local road colour, where the background is far
    /// from it, is the road coming back (a ghost), grey levels.
    pub ghost_levels: f32,
    /// Blobs smaller than this are noise, m².
    pub min_area_m2: f64,
    /// Boxes narrower than this are no vehicle of ours (a strip of a car under a tree, an
    /// edge of a shadow, a sliver along a lane line at the frame's border; motorcycles,
    /// about 0.8 m wide, need a trained detector), unless the frame's border cut them
    /// lengthwise, m.
    pub min_width_m: f64,
    /// A blob narrower than a truck and longer than this is split at its necks, m.
    pub split_length_m: f64,
    /// Pieces in line with a gap under this are one vehicle, m.
    pub join_gap_m: f64,
    /// A box cut by the frame's border is dropped when what shows is less than this
    /// share of its class's typical length (the truth scores a vehicle from half of it
    /// in view).
    pub min_truncated_share: f64,
    /// With a road mask, a frame is warped onto the canvas only within this distance of
    /// the road (what boxes are completed over beyond their blob lies on the road), m.
    pub warp_margin_m: f64,
    /// Look for the changed parts of a frame at half resolution first (every second
    /// pixel of every second row) and work at full resolution only in the tiles within
    /// 2 px of them ([`super::tiles`]) and where the boxes' refinements look. The masks are the
    /// same as over the whole canvas: a pixel that survives the masks' opening (3×3)
    /// lies in a 3×3 block of changed pixels, and every such block holds a pixel of
    /// the half-resolution grid. `false` works on the whole road in every frame.
    pub coarse_search: bool,
}

impl ClassicalConfig {
    pub fn new(m_per_px: f64) -> Self {
        ClassicalConfig {
            m_per_px,
            fg_levels: 20,
            shadow_ratio: (0.38, 0.64),
            shadow_spread: 0.12,
            dark_min_area_m2: 3.0,
            dark_max_fg_share: 0.5,
            glass_max_m: 1.0,
            hood_max_m: 0.5,
            edge_spread_px: 1.2,
            ghost_levels: 12.0,
            min_area_m2: 1.2,
            min_width_m: 1.2,
            split_length_m: 6.6,
            join_gap_m: 1.0,
            min_truncated_share: 0.5,
            warp_margin_m: 2.0,
            coarse_search: true,
        }
    }
}

/// Detects vehicles in stabilized frames of one recording.
pub struct ClassicalDetector {
    cfg: ClassicalConfig,
    background: Vec<u8>,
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
    /// The road's runs of pixels in each row, `start..end` in row-major pixel indices
    /// (every row whole without a road mask): the foreground is tested there only...
    road_runs: Vec<(usize, usize)>,
    /// ...those of row `y` being `road_runs[road_rows[y]..road_rows[y + 1]]`.
    road_rows: Vec<usize>,
    /// The columns `x0..x1` a frame is warped into in each band of [`TILE_PX`] rows:
    /// those covering the road and its margin, or all of them without a road mask.
    warp_bands: Vec<Vec<(usize, usize)>>,
    /// The warp region at half resolution (coarse pixel `(i, j)` is canvas pixel
    /// `(2i, 2j)`).
    coarse_region: Vec<core::Rect>,
    /// The full-resolution canvas of the last frame, kept for the next one (a detector
    /// works on one frame at a time, on one thread).
    scratch: std::cell::RefCell<Option<WarpCanvas>>,
}

/// A canvas a frame was warped into, black but in `written`.
struct WarpCanvas {
    mat: Mat,
    written: Vec<core::Rect>,
}

impl WarpCanvas {
    /// The canvas all black again: only what was written is cleared, not the whole
    /// canvas (a frame's tiles are a few percent of it).
    fn cleared(mut self) -> opencv::Result<Mat> {
        for r in self.written.drain(..) {
            Mat::roi_mut(&mut self.mat, r)?.set_to_def(&Scalar::all(0.0))?;
        }
        Ok(self.mat)
    }
}

/// For each background level `b`, the frame levels `lo..=hi` that a channel may take and
/// still match the background (within `fg_levels` of `b` times the frame's `gain`, as
/// the foreground test has it); `(1, 0)` when none. Built per frame, by evaluating that
/// test, so that the table and the test agree to the last rounding.
fn unchanged_levels(gain: f32, fg_levels: f32) -> [(u8, u8); 256] {
    let mut table = [(1u8, 0u8); 256];
    for (b, entry) in table.iter_mut().enumerate() {
        let level = (b as f32 * gain).max(1.0);
        let near = |x: u8| (x as f32 - level).abs() <= fg_levels;
        if let Some(lo) = (0..=255u8).find(|&x| near(x)) {
            let hi = (lo..=255u8).take_while(|&x| near(x)).last().unwrap_or(lo);
            *entry = (lo, hi);
        }
    }
    table
}

/// One frame on the canvas as the box refinements see it.
struct FramePixels<'a> {
    /// The frame warped onto the canvas, BGR.
    warped: &'a [u8],
    /// 255 inside the frame.
    valid: &'a [u8],
    /// The foreground (vehicles) and what is darkened evenly besides.
    mask: &'a [u8],
    dark: &'a [u8],
    /// The frame's exposure relative to the background.
    gain: f32,
}

/// The shares of a slice across a box that are foreground (or darkened evenly) and, of
/// the rest, held by the background ([`ClassicalDetector::held_at`]).
#[derive(Debug, Clone, Copy, Default)]
struct SliceCensus {
    foreground: f64,
    held: f64,
    /// The share held over the pixels whose road colour is known (at least half the
    /// slice), the masks aside.
    held_known: Option<f64>,
}

impl SliceCensus {
    /// Foreground, dark or held: vehicle.
    fn vehicle(&self) -> f64 {
        self.foreground + self.held
    }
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

/// The line between two boxes that [`ClassicalDetector::join_one`] follows: from the
/// first's centre `along` to the second's `apart` px away, slices `half_w` either side
/// along `across`; the union spans `lo..hi` along it (from the first's centre) and is
/// `wide` across; `line` is the direction's angle.
struct JoinLine {
    along: Vec2,
    across: Vec2,
    line: f64,
    apart: f64,
    lo: f64,
    hi: f64,
    wide: f64,
    half_w: f64,
}

/// Where [`ClassicalDetector::complete_in_background`] looks: up to `max_len` px of
/// vehicle along `along`, slices `half_w` either side along `across`.
struct Completion {
    max_len: f64,
    along: Vec2,
    across: Vec2,
    half_w: f64,
}

/// The canvas pixels (rounded) of a slice across a box at `at`: a pixel apart from
/// `-half_w` to `half_w` along `across`.
fn slice_pixels(at: Vec2, across: Vec2, half_w: f64) -> impl Iterator<Item = (i64, i64)> {
    std::iter::successors(Some(-half_w), |u| Some(u + 1.0))
        .take_while(move |&u| u <= half_w)
        .map(move |u| {
            let q = at + across * u;
            (q.x.round() as i64, q.y.round() as i64)
        })
}

/// The dark vehicles among the shadow-like blobs (the runs of their pixels): a blob of
/// the union of `vehicles` and `shadow_like` holding at least `min_area_px` shadow-like
/// pixels and less than `max_fg_share` of vehicle pixels. A shadow touches the vehicle
/// that casts it, which is most of their union (a car's shadow adds a quarter to its
/// area, a truck's half); a black car on dark asphalt reads as a shadow, its own shadow
/// with it, and nothing else is there.
fn dark_vehicles(
    vehicles: &Mat,
    shadow_like: &Mat,
    min_area_px: usize,
    max_fg_share: f64,
) -> opencv::Result<Vec<Run>> {
    let (fg, dark) = (vehicles.data_bytes()?, shadow_like.data_bytes()?);
    let width = vehicles.cols() as usize;
    // The union is sparse: labelled by runs, not pixel by pixel.
    let (runs, roots) = components(fg, dark, width);
    let (mut n_fg, mut n_all) = (vec![0usize; runs.len()], vec![0usize; runs.len()]);
    for (r, &root) in runs.iter().zip(&roots) {
        let row = &fg[r.y * width + r.x0..r.y * width + r.x1];
        n_fg[root] += row.iter().filter(|&&x| x != 0).count();
        n_all[root] += row.len();
    }
    Ok(runs
        .iter()
        .zip(&roots)
        .filter(|&(_, &root)| {
            let n_dark = n_all[root] - n_fg[root];
            n_dark >= min_area_px && (n_fg[root] as f64) < max_fg_share * n_all[root] as f64
        })
        .map(|(r, _)| *r)
        .collect())
}

/// A run of set pixels in one row of a mask: columns `x0..x1`.
#[derive(Debug, Clone, Copy)]
struct Run {
    y: usize,
    x0: usize,
    x1: usize,
}

/// The runs of non-zero bytes in `row` where `a` or `b` is set, appended to `out` with
/// row index `y`; runs of zeros are skipped eight bytes at a time.
fn row_runs(a: &[u8], b: &[u8], y: usize, out: &mut Vec<Run>) {
    let n = a.len();
    let set = |x: usize| a[x] != 0 || b[x] != 0;
    let mut x = 0;
    while x < n {
        if x + 8 <= n {
            let wa = u64::from_ne_bytes(a[x..x + 8].try_into().expect("8 bytes"));
            let wb = u64::from_ne_bytes(b[x..x + 8].try_into().expect("8 bytes"));
            if wa | wb == 0 {
                x += 8;
                continue;
            }
        }
        if !set(x) {
            x += 1;
            continue;
        }
        let x0 = x;
        while x < n && set(x) {
            x += 1;
        }
        out.push(Run { y, x0, x1: x });
    }
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// The 8-connected components of the set pixels of `a` or `b` (`width` wide), as runs
/// and the component (root run index) of each.
fn components(a: &[u8], b: &[u8], width: usize) -> (Vec<Run>, Vec<usize>) {
    let height = a.len() / width.max(1);
    let mut runs = Vec::new();
    let mut parent: Vec<usize> = Vec::new();
    let mut prev = 0..0;
    for y in 0..height {
        let start = runs.len();
        row_runs(
            &a[y * width..(y + 1) * width],
            &b[y * width..(y + 1) * width],
            y,
            &mut runs,
        );
        parent.extend(start..runs.len());
        // Runs of the previous row touching (8-connected) each run of this one.
        let mut j = prev.start;
        for i in start..runs.len() {
            let r = runs[i];
            while j < prev.end && runs[j].x1 < r.x0 {
                j += 1;
            }
            let mut k = j;
            while k < prev.end && runs[k].x0 <= r.x1 {
                let (ri, rk) = (find(&mut parent, i), find(&mut parent, k));
                if ri != rk {
                    parent[ri.max(rk)] = ri.min(rk);
                }
                k += 1;
            }
        }
        prev = start..runs.len();
    }
    let roots = (0..runs.len()).map(|i| find(&mut parent, i)).collect();
    (runs, roots)
}

/// The direction (unit, canvas pixels) in which the vehicles' shadows fall in one
/// frame: the mean offset from each whole box's centre of the `dark` pixels in a band
/// 1 m around it, `None` when too few show (a frame without sun, or without traffic).
fn shadow_side(found: &[Detection], dark: &[u8], width: usize) -> Option<Vec2> {
    let height = dark.len() / width.max(1);
    let (mut sum, mut n) = (Vec2::zeros(), 0usize);
    for d in found.iter().filter(|d| !d.truncated) {
        let along = unit(d.axis_ref_rad);
        let across = Vec2::new(-along.y, along.x);
        let c = d.center();
        let (hl, hw) = (d.length_px / 2.0 + 10.0, d.width_px / 2.0 + 10.0);
        let mut a = -hl;
        while a <= hl {
            let mut b = -hw;
            while b <= hw {
                let q = c + along * a + across * b;
                let (x, y) = (q.x.round() as i64, q.y.round() as i64);
                if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                    let p = y as usize * width + x as usize;
                    if dark[p] != 0 {
                        sum += along * a + across * b;
                        n += 1;
                    }
                }
                b += 2.0;
            }
            a += 2.0;
        }
    }
    (n >= 200 && sum.norm() > 0.0).then(|| sum / sum.norm())
}

/// A blob: its box, its border points, their convex hull, and its contour while it is
/// one piece.
struct Blob {
    rect: BlobBox,
    points: Vec<Vec2>,
    hull: Vector<Point>,
    contour: Option<Vector<Point>>,
}

/// A blob's box before classification.
struct BlobBox {
    center: Vec2,
    axis: f64,
    length: f64,
    width: f64,
    fill: f64,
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
        let mut gain_grid: Vec<usize> = background
            .canvas
            .reference_grid(29)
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
            for r in mask_cover(near, width, TILE_PX, 32) {
                let band = r.y as usize / TILE_PX;
                warp_bands[band].push((r.x as usize, (r.x + r.width) as usize));
            }
        }
        let mut road_runs = Vec::new();
        let mut road_rows = vec![0];
        for y in 0..height {
            match &road {
                Some(r) => {
                    let row = &r[y * width..(y + 1) * width];
                    let mut runs = Vec::new();
                    row_runs(row, row, y, &mut runs);
                    road_runs.extend(runs.iter().map(|r| (y * width + r.x0, y * width + r.x1)));
                }
                None => road_runs.push((y * width, (y + 1) * width)),
            }
            road_rows.push(road_runs.len());
        }
        let mut detector = ClassicalDetector {
            road_runs,
            road_rows,
            cfg,
            background: background.image.clone(),
            road_colour: background.road_colour.clone(),
            road_typical: background.road_typical.clone(),
            canvas: background.canvas,
            gain_grid,
            size,
            road,
            warp_bands,
            coarse_region: Vec::new(),
            scratch: std::cell::RefCell::new(None),
        };
        detector.coarse_region = detector
            .warp_rects(&Tiles::all(width, height))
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
            .collect();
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
        let valid = frame_footprint(frame_bgr.size()?, &canvas_from_frame, self.size, 1)?;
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
        let refined = self.road_typical.len() == v.len() * 3;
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

    /// The tiles within 2 px of a pixel where the frame, warped at half resolution
    /// (every second pixel of every second row of the canvas), differs from the
    /// background on the road as the foreground test has it (any channel beyond
    /// `fg_levels` of the background times the gain), and that gain, measured on the
    /// same grid. A pixel left after the masks' opening lies in a 3×3 block of changed
    /// pixels, which holds such a grid pixel: the block lies in these tiles.
    fn changed_tiles(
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
        let is_unchanged = |px: &[u8], bp: &[u8]| {
            (0..3).all(|k| {
                let (lo, hi) = unchanged[bp[k] as usize];
                (lo..=hi).contains(&px[k])
            })
        };
        for y in (0..height).step_by(2) {
            let (row, coarse_row) = (y * width, (y / 2) * cw);
            for &(s, e) in &self.road_runs[self.road_rows[y]..self.road_rows[y + 1]] {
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
                    if ok == 0 || is_unchanged(px, bp) {
                        continue;
                    }
                    let x = x0 + 2 * j;
                    // The 5×5 square around it (what the opening reaches): the
                    // tiles of its corners, within the canvas.
                    for (dx, dy) in [(-2, -2), (2, -2), (-2, 2), (2, 2)] {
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
    fn warp_rects(&self, tiles: &Tiles) -> Vec<core::Rect> {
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

    /// The tiles that the joins of `found` may read ([`Self::join_one`]).
    fn join_reach(&self, found: &[Detection]) -> Tiles {
        let mut reach = Tiles::none(self.size.width as usize, self.size.height as usize);
        for (i, a) in found.iter().enumerate() {
            for b in &found[i + 1..] {
                if let Some(line) = self.join_line(a, b) {
                    let mut t = 0.0;
                    while t <= line.apart {
                        for (x, y) in
                            slice_pixels(a.center() + line.along * t, line.across, line.half_w)
                        {
                            reach.mark(x, y);
                        }
                        t += 1.0;
                    }
                }
            }
        }
        reach
    }

    /// The tiles that the completions of `found` may read ([`Self::complete_in_background`]).
    fn completion_reach(&self, found: &[Detection]) -> Tiles {
        let mut reach = Tiles::none(self.size.width as usize, self.size.height as usize);
        for d in found.iter().filter(|d| !d.truncated) {
            let c = self.completion_geometry(d);
            let room = c.max_len - d.length_px;
            for sign in [1.0f64, -1.0] {
                let end = d.center() + c.along * (sign * d.length_px / 2.0);
                let mut t = 1.0;
                while t <= room + 1.0 {
                    for (x, y) in slice_pixels(end + c.along * (sign * t), c.across, c.half_w) {
                        reach.mark(x, y);
                    }
                    t += 1.0;
                }
            }
        }
        reach
    }

    /// Lengthens a box over dark glass at its end away from the sun: a van's or a
    /// truck's windscreen sits at its front and reads as a shadow, and the short hood
    /// beyond it is lost to the morphology, so the box stops a metre short. A shadow
    /// falls on the sun's side (`sun`: the unit direction, canvas pixels, in which
    /// shadows fall), so what is darkened evenly at the other end is the vehicle: slices
    /// across the box beyond that end, mostly `dark`, up to `glass_max_m`, then up to
    /// `hood_max_m` of slices mostly `fg` (the hood, where it survived).
    fn extend_over_glass(
        &self,
        d: &mut Detection,
        dark: &[u8],
        fg: &[u8],
        sun: Vec2,
        others: &[Detection],
    ) {
        let k = self.cfg.m_per_px;
        let along = unit(d.axis_ref_rad);
        let sign = if along.dot(&sun) < 0.0 { 1.0 } else { -1.0 };
        if (along * sign).dot(&sun) > -0.5 {
            return;
        }
        let dir = along * sign;
        let across = Vec2::new(-along.y, along.x);
        let (width, height) = (self.size.width as i64, self.size.height as i64);
        let half_w = (d.width_px / 2.0 - 2.0).max(1.0);
        let share = |mask: &[u8], at: Vec2| -> f64 {
            let (mut n, mut yes) = (0usize, 0usize);
            let mut u = -half_w;
            while u <= half_w {
                let q = at + across * u;
                let (x, y) = (q.x.round() as i64, q.y.round() as i64);
                if x >= 0 && y >= 0 && x < width && y < height {
                    n += 1;
                    yes += usize::from(mask[(y * width + x) as usize] != 0);
                }
                u += 1.0;
            }
            if n == 0 { 0.0 } else { yes as f64 / n as f64 }
        };
        let end = d.center() + dir * (d.length_px / 2.0);
        // The glass may start a little beyond the box (the blur between it and the
        // body), and must end within `glass_max_m` (a shadow of the vehicle ahead in a
        // queue runs on into that vehicle).
        let limit = (self.cfg.glass_max_m / k).round();
        let is_dark = |t: f64| share(dark, end + dir * t) >= 0.6;
        let Some(first) = (1..=(0.6 / k).round() as usize)
            .map(|t| t as f64)
            .find(|&t| is_dark(t))
        else {
            return;
        };
        let mut t = first;
        while t <= limit && is_dark(t) {
            t += 1.0;
        }
        let glass = t - 1.0;
        if t > limit || (glass - first + 1.0) * k < 0.3 {
            return;
        }
        let mut hood = glass;
        while t <= (self.cfg.glass_max_m + self.cfg.hood_max_m) / k
            && share(fg, end + dir * t) >= 0.6
        {
            hood = t;
            t += 1.0;
        }
        // A vehicle just ahead is what cast that shadow (a tall one, queued ahead).
        let probe = end + dir * (hood + 0.8 / k);
        let ahead = others.iter().any(|o| {
            let rel = probe - o.center();
            let u = unit(o.axis_ref_rad);
            rel.dot(&u).abs() <= o.length_px / 2.0 + 0.3 / k
                && (rel.x * u.y - rel.y * u.x).abs() <= o.width_px / 2.0 + 0.3 / k
                && (o.center() - d.center()).norm() > 1.0
        });
        if ahead {
            return;
        }
        d.x_ref_px += dir.x * hood / 2.0;
        d.y_ref_px += dir.y * hood / 2.0;
        d.length_px += hood;
        d.class = class_from_size(d.length_px * k, d.width_px * k);
    }

    /// Whether canvas pixel `p` shows what the background holds there while the background
    /// is not the road (far from its typical colour): part of a vehicle the background
    /// took in. `None` outside the frame or where the road's colour is unknown.
    fn held_at(&self, p: usize, w: &[u8], v: &[u8], gain: f32) -> Option<bool> {
        let rt = &self.road_typical[p * 3..p * 3 + 3];
        if v[p] == 0 || rt[0] == 0 {
            return None;
        }
        let levels = self.cfg.fg_levels as f32;
        let (mut frame_gap, mut road_gap) = (0.0f32, 0.0f32);
        for c in 0..3 {
            let b = self.background[p * 3 + c] as f32 * gain;
            frame_gap = frame_gap.max((w[p * 3 + c] as f32 - b).abs());
            road_gap = road_gap.max((b - rt[c] as f32 * gain).abs());
        }
        Some(frame_gap <= levels && road_gap > 2.0 * levels)
    }

    /// What the slice across a box at `at` (`half_w` either side along `across`, canvas
    /// pixels) is made of, over its pixels inside the frame; `None` when under half of
    /// it is.
    fn slice_census(
        &self,
        at: Vec2,
        across: Vec2,
        half_w: f64,
        px: &FramePixels,
    ) -> Option<SliceCensus> {
        let FramePixels {
            warped: w,
            valid: v,
            mask,
            dark,
            gain,
        } = *px;
        let (width, height) = (self.size.width as i64, self.size.height as i64);
        let (mut n, mut fg, mut held) = (0usize, 0usize, 0usize);
        // Over the pixels whose road colour is known, held whatever the masks say.
        let (mut known, mut held_any) = (0usize, 0usize);
        for (x, y) in slice_pixels(at, across, half_w) {
            if x < 0 || y < 0 || x >= width || y >= height {
                continue;
            }
            let p = (y * width + x) as usize;
            if v[p] == 0 {
                continue;
            }
            n += 1;
            let h = self.held_at(p, w, v, gain);
            if let Some(h) = h {
                known += 1;
                held_any += usize::from(h);
            }
            if mask[p] != 0 || dark[p] != 0 {
                fg += 1;
            } else if h == Some(true) {
                held += 1;
            }
        }
        (n as f64 >= half_w && n > 0).then(|| SliceCensus {
            foreground: fg as f64 / n as f64,
            held: held as f64 / n as f64,
            held_known: (known as f64 >= half_w).then(|| held_any as f64 / known as f64),
        })
    }

    /// Joins two boxes in line when the background holds what lies between them: a
    /// vehicle that stood long enough to be taken into the background and then crept
    /// forward by less than its length shows as foreground only at its front (on the road
    /// it moved onto) and where its own markings moved against the background's (a bus's
    /// roof units), and a partly restored background leaves holes in a waiting one; in
    /// between, the frame matches the background. From one centre to the other every
    /// slice across must be vehicle — half of it foreground (`mask`) or darkened evenly
    /// (`dark`: a black vehicle on the road reads so), or 70% of it either or held by the
    /// background (two misses in a row allowed, as in completion) — and at least three
    /// slices 30% held: road between them (a queue's gap), or markings with road between
    /// (a crosswalk), is no vehicle. The boxes must lie along the line through their
    /// centres (side by side they lie across it), and their union be no longer than a bus.
    /// One pair at a time: `false` when no pair is joined.
    fn join_one(&self, found: &mut Vec<Detection>, px: &FramePixels) -> bool {
        if self.road_typical.len() != px.valid.len() * 3 {
            return false;
        }
        let mut joined = None;
        'search: for i in 0..found.len() {
            for j in i + 1..found.len() {
                let a = &found[i];
                let Some(l) = self.join_line(a, &found[j]) else {
                    continue;
                };
                let (mut t, mut misses, mut held, mut one) = (0.0, 0, 0, true);
                while t <= l.apart && one {
                    let at = a.center() + l.along * t;
                    let census = self
                        .slice_census(at, l.across, l.half_w, px)
                        .unwrap_or_default();
                    if census.foreground >= 0.5 || census.vehicle() >= 0.7 {
                        misses = 0;
                        if census.held >= 0.3 {
                            held += 1;
                        }
                    } else {
                        misses += 1;
                        one = misses < 3;
                    }
                    t += 1.0;
                }
                if one && held >= 3 {
                    let centre = a.center() + l.along * ((l.lo + l.hi) / 2.0);
                    joined = Some((i, j, centre, l.line, l.hi - l.lo, l.wide));
                    break 'search;
                }
            }
        }
        let Some((i, j, centre, axis, length, wide)) = joined else {
            return false;
        };
        let k = self.cfg.m_per_px;
        let b = found.swap_remove(j);
        let a = &mut found[i];
        a.x_ref_px = centre.x;
        a.y_ref_px = centre.y;
        a.axis_ref_rad = fold_axis(axis);
        a.length_px = length;
        a.width_px = wide;
        a.score = a.score.max(b.score);
        a.class = class_from_size(length * k, wide * k);
        true
    }

    /// The line along which two boxes may be one vehicle ([`Self::join_one`]): neither
    /// cut by the border, centres at most 13 m apart, both within 20° of the line through
    /// them, their union no longer than a bus nor wider than any vehicle.
    fn join_line(&self, a: &Detection, b: &Detection) -> Option<JoinLine> {
        let k = self.cfg.m_per_px;
        let max_turn = 20f64.to_radians();
        if a.truncated || b.truncated {
            return None;
        }
        let offset = b.center() - a.center();
        let apart = offset.norm();
        if apart < 1.0 || apart * k > 13.0 {
            return None;
        }
        let along = offset / apart;
        let line = along.y.atan2(along.x);
        if fold_axis(a.axis_ref_rad - line).abs() > max_turn
            || fold_axis(b.axis_ref_rad - line).abs() > max_turn
        {
            return None;
        }
        // Along the line from a's centre: a's back end to b's front end.
        let (lo, hi) = (-a.length_px / 2.0, apart + b.length_px / 2.0);
        let wide = a.width_px.max(b.width_px);
        if (hi - lo) * k > 13.0 || wide * k > MAX_VEHICLE_WIDTH_M {
            return None;
        }
        Some(JoinLine {
            along,
            across: Vec2::new(-along.y, along.x),
            line,
            apart,
            lo,
            hi,
            wide,
            half_w: (a.width_px.min(b.width_px) / 2.0 - 1.0).max(1.0),
        })
    }

    /// Lengthens a box over the part of its vehicle that the background holds: a vehicle
    /// that waited long enough to be partly taken into the background shows as
    /// foreground only where the road was put back under it. Beyond each end of the box,
    /// slices across it where the frame matches the background and the background is
    /// not the road (far from its typical colour: held) are that vehicle, up to the first
    /// slice that is not (70% held). An end whose run does not stop within the longest
    /// vehicle of the box's width (another vehicle standing in the background, a queue)
    /// is left alone.
    fn complete_in_background(&self, d: &mut Detection, px: &FramePixels) {
        if self.road_typical.len() != px.valid.len() * 3 {
            return;
        }
        let k = self.cfg.m_per_px;
        let Completion {
            max_len,
            along,
            across,
            half_w,
        } = self.completion_geometry(d);
        let slice_held = |at: Vec2| {
            self.slice_census(at, across, half_w, px)
                .and_then(|c| c.held_known)
                .is_some_and(|h| h >= 0.7)
        };
        let mut grown = [0.0f64; 2];
        for (i, sign) in [1.0f64, -1.0].into_iter().enumerate() {
            let room = max_len - d.length_px - grown[0];
            let end = d.center() + along * (sign * d.length_px / 2.0);
            // Up to two slices in a row may fail (a windscreen, the codec's noise).
            let (mut t, mut run, mut misses) = (1.0, 0.0, 0);
            while t <= room + 1.0 && misses < 3 {
                if slice_held(end + along * (sign * t)) {
                    run = t;
                    misses = 0;
                } else {
                    misses += 1;
                }
                t += 1.0;
            }
            if run >= 3.0 && run <= room {
                grown[i] = run;
            }
        }
        if grown[0] + grown[1] > 0.0 {
            let shift = (grown[0] - grown[1]) / 2.0;
            d.x_ref_px += along.x * shift;
            d.y_ref_px += along.y * shift;
            d.length_px += grown[0] + grown[1];
            d.class = class_from_size(d.length_px * k, d.width_px * k);
        }
    }

    /// Where [`Self::complete_in_background`] looks beyond a box's ends.
    fn completion_geometry(&self, d: &Detection) -> Completion {
        let k = self.cfg.m_per_px;
        let along = unit(d.axis_ref_rad);
        Completion {
            max_len: if d.width_px * k < 2.3 { 6.2 } else { 13.0 } / k,
            along,
            across: Vec2::new(-along.y, along.x),
            half_w: (d.width_px / 2.0 - 1.0).max(1.0),
        }
    }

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
    fn masks_within(
        &self,
        warped: &Mat,
        valid: &Mat,
        gain: f32,
        tiles: &Tiles,
    ) -> opencv::Result<(Mat, Mat)> {
        let w = warped.data_bytes()?;
        let v = valid.data_bytes()?;
        let width = self.size.width as usize;
        // The road's runs within the tiles, row by row.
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
                    self.road_runs[self.road_rows[y]..self.road_rows[y + 1]]
                        .iter()
                        .map(|&(s, e)| (s - y * width, e - y * width)),
                );
                tested.extend(
                    intersect_runs(&road, &columns)
                        .into_iter()
                        .map(|(s, e)| (y * width + s, y * width + e)),
                );
            }
        }
        // Set in `vehicles_raw`: foreground; in `shadow_raw`: darkened evenly, a shadow or
        // a dark vehicle.
        let height = self.size.height as usize;
        let mut vehicles_raw = BitMask::new(width, height);
        let mut shadow_raw = BitMask::new(width, height);
        let cfg = &self.cfg;
        let bg = &self.background;
        let road_colour = &self.road_colour;
        let road_typical = &self.road_typical;
        // On this thread alone: the frames keep both cores busy already.
        let stride = vehicles_raw.stride;
        let fg_levels = cfg.fg_levels as f32;
        let unchanged = unchanged_levels(gain, fg_levels);
        {
            let (vehicle_out, shadow_out) = (&mut vehicles_raw.words, &mut shadow_raw.words);
            let set = |out: &mut [u64], i: usize| {
                out[(i / width) * stride + (i % width) / 64] |= 1 << (i % width % 64);
            };
            for p in tested.iter().flat_map(|&(s, e)| s..e) {
                if v[p] == 0 {
                    continue;
                }
                let (px, bp) = (&w[p * 3..p * 3 + 3], &bg[p * 3..p * 3 + 3]);
                // Most pixels are the background (every channel within `fg_levels` of it
                // times the gain, by the table): the ratios only where it changed.
                if (0..3).all(|c| {
                    let (lo, hi) = unchanged[bp[c] as usize];
                    (lo..=hi).contains(&px[c])
                }) {
                    continue;
                }
                let b = [
                    (bp[0] as f32 * gain).max(1.0),
                    (bp[1] as f32 * gain).max(1.0),
                    (bp[2] as f32 * gain).max(1.0),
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
                let shadow = r >= cfg.shadow_ratio.0
                    && r <= cfg.shadow_ratio.1
                    && rmax - rmin <= cfg.shadow_spread;
                // A ghost: the road showing where the background holds a vehicle no
                // road was seen under (it has left), by the local road colour or the
                // typical one (which markings and stains around do not pull).
                let ghost_by = |colours: &[u8], bg_far: f32| {
                    let rc = colours.get(p * 3..p * 3 + 3).filter(|rc| rc[0] != 0);
                    rc.is_some_and(|rc| {
                        let (mut to_road, mut bg_to_road) = (0.0f32, 0.0f32);
                        for c in 0..3 {
                            let road = rc[c] as f32 * gain;
                            to_road = to_road.max((px[c] as f32 - road).abs());
                            bg_to_road = bg_to_road.max((bp[c] as f32 * gain - road).abs());
                        }
                        to_road <= cfg.ghost_levels && bg_to_road > bg_far
                    })
                };
                if shadow {
                    // Darker than the road itself, too (not the road coming back where
                    // the background holds something brighter): its typical colour, which
                    // a vehicle standing beside does not pull, else the local one.
                    let at = p * 3..p * 3 + 3;
                    let on_road = road_typical
                        .get(at.clone())
                        .filter(|rc| rc[0] != 0)
                        .or_else(|| road_colour.get(at).filter(|rc| rc[0] != 0));
                    if on_road.is_none_or(|rc| {
                        (0..3).all(|c| px[c] as f32 <= cfg.shadow_ratio.1 * rc[c] as f32 * gain)
                    }) {
                        set(shadow_out, p);
                    }
                    continue;
                }
                let far = cfg.fg_levels as f32;
                if ghost_by(road_colour, 2.0 * far) || ghost_by(road_typical, 3.0 * far) {
                    continue;
                }
                set(vehicle_out, p);
            }
        }
        // Opened by a 3×3 square (specks go), closed by a 5×5 ellipse (gaps close).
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

    /// Oriented boxes of the blobs of a foreground mask, in the mask's (canvas) pixels.
    pub fn boxes(&self, frame: u32, mask: &Mat, valid: &Mat) -> opencv::Result<Vec<Detection>> {
        let mut contours = Vector::<Vector<Point>>::new();
        imgproc::find_contours(
            mask,
            &mut contours,
            imgproc::RETR_EXTERNAL,
            imgproc::CHAIN_APPROX_NONE,
            Point::new(0, 0),
        )?;
        let k = self.cfg.m_per_px;
        let min_area_px = self.cfg.min_area_m2 / (k * k);
        let min_width_px = self.cfg.min_width_m / k;
        // Pieces down to a fifth of the minimum: a hood cut off by a windscreen that
        // looked like a shadow is one.
        let mut blobs: Vec<Blob> = Vec::new();
        for contour in contours.iter() {
            if imgproc::contour_area(&contour, false)? < min_area_px / 5.0 {
                continue;
            }
            let points: Vec<Vec2> = contour
                .iter()
                .map(|p| Vec2::new(p.x as f64, p.y as f64))
                .collect();
            let mut hull = Vector::<Point>::new();
            imgproc::convex_hull(&contour, &mut hull, false, true)?;
            blobs.push(Blob {
                rect: blob_box(&contour)?,
                points,
                hull,
                contour: Some(contour),
            });
        }
        self.merge_pieces(&mut blobs)?;
        let mut out = Vec::new();
        for blob in blobs {
            if blob.rect.length * blob.rect.width * blob.rect.fill < min_area_px {
                continue;
            }
            let pieces = match &blob.contour {
                Some(c) => self.split(c, mask)?,
                None => vec![(blob.rect, blob.points)],
            };
            for mut piece in pieces {
                let shrink = 2.0 * self.cfg.edge_spread_px;
                piece.0.length = (piece.0.length - shrink).max(1.0);
                piece.0.width = (piece.0.width - shrink).max(1.0);
                let contact = border_contact(&piece.1, valid)?;
                let truncated = !contact.is_empty();
                // Narrower than any vehicle: only what the border cut lengthwise.
                if piece.0.width < min_width_px && !cut_lengthwise(&contact, piece.0.axis) {
                    continue;
                }
                if let Some(d) = self.detection(frame, piece.0, &piece.1, truncated) {
                    out.push(d);
                }
            }
        }
        Ok(out)
    }

    /// Joins pieces of one vehicle: two blobs whose union is no wider than the wider of
    /// them across its axis, with a gap along it under `join_gap_m`, and no longer than
    /// a bus. Vehicles queued in a lane keep gaps of 1.8 m or more; vehicles side by
    /// side make a union wider than either.
    fn merge_pieces(&self, blobs: &mut Vec<Blob>) -> opencv::Result<()> {
        let k = self.cfg.m_per_px;
        let gap_px = self.cfg.join_gap_m / k;
        loop {
            let mut joined = None;
            'search: for i in 0..blobs.len() {
                for j in i + 1..blobs.len() {
                    let (a, b) = (&blobs[i], &blobs[j]);
                    let reach = (a.rect.length + b.rect.length) / 2.0 + gap_px;
                    if (a.rect.center - b.rect.center).norm() > reach {
                        continue;
                    }
                    // The union's rectangle and extents are those of its hull: the
                    // hull of the two hulls.
                    let both: Vector<Point> = a.hull.iter().chain(b.hull.iter()).collect();
                    let u = min_rect(&both)?;
                    if u.length * k > 13.0 || u.width * k > MAX_VEHICLE_WIDTH_M {
                        continue;
                    }
                    let along = unit(u.axis);
                    let across = Vec2::new(-along.y, along.x);
                    let extent = |pts: &Vector<Point>, d: Vec2| {
                        let (lo, hi) = pts
                            .iter()
                            .map(|p| Vec2::new(p.x as f64, p.y as f64).dot(&d))
                            .fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(v), h.max(v)));
                        hi - lo + 1.0
                    };
                    let wide = extent(&a.hull, across).max(extent(&b.hull, across));
                    let long = extent(&a.hull, along) + extent(&b.hull, along);
                    if u.width <= wide + 2.0 && u.length - long <= gap_px {
                        joined = Some((i, j, u));
                        break 'search;
                    }
                }
            }
            let Some((i, j, u)) = joined else {
                return Ok(());
            };
            let b = blobs.swap_remove(j);
            let a = &mut blobs[i];
            a.points.extend(b.points);
            let both: Vector<Point> = a.hull.iter().chain(b.hull.iter()).collect();
            imgproc::convex_hull(&both, &mut a.hull, false, true)?;
            let area = a.rect.length * a.rect.width * a.rect.fill
                + b.rect.length * b.rect.width * b.rect.fill;
            a.rect = BlobBox {
                fill: (area / (u.length * u.width)).min(1.0),
                ..u
            };
            a.contour = None;
        }
    }

    fn detection(
        &self,
        frame: u32,
        mut b: BlobBox,
        border_points: &[Vec2],
        truncated: bool,
    ) -> Option<Detection> {
        let k = self.cfg.m_per_px;
        let (l_m, w_m) = (b.length * k, b.width * k);
        let mut class = class_from_size(l_m, w_m);
        if truncated {
            // The visible part only: the width tells big from small, the length is
            // completed away from the border to the class's typical one.
            class = if w_m >= 2.3 {
                if l_m > 9.5 {
                    VehicleClass::Bus
                } else {
                    VehicleClass::Truck
                }
            } else if l_m > 5.2 {
                VehicleClass::Van
            } else {
                VehicleClass::Car
            };
            let typical = typical_size_m(class).0 / k;
            if b.length < self.cfg.min_truncated_share * typical {
                // Mostly outside the frame: not yet (or no longer) a vehicle to place.
                return None;
            }
            if b.length < typical {
                let dir = unit(b.axis);
                let side: f64 = border_points
                    .iter()
                    .map(|p| (p - b.center).dot(&dir))
                    .sum::<f64>();
                let away = if side > 0.0 { -1.0 } else { 1.0 };
                b.center += dir * (away * (typical - b.length) / 2.0);
                b.length = typical;
            }
        }
        if let Some(road) = &self.road {
            let (x, y) = (b.center.x.round() as i64, b.center.y.round() as i64);
            let (w, h) = (self.size.width as i64, self.size.height as i64);
            if x < 0 || y < 0 || x >= w || y >= h || road[(y * w + x) as usize] == 0 {
                return None;
            }
        }
        Some(Detection {
            frame,
            x_ref_px: b.center.x,
            y_ref_px: b.center.y,
            axis_ref_rad: fold_axis(b.axis),
            length_px: b.length,
            width_px: b.width,
            score: b.fill.clamp(0.0, 1.0) as f32,
            class,
            truncated,
            axis_aligned: false,
        })
    }

    /// The blob as one box, or several when it is too long for its width and narrows
    /// between vehicles (a queue whose gaps closed up); with each piece's border points.
    fn split(
        &self,
        contour: &Vector<Point>,
        mask: &Mat,
    ) -> opencv::Result<Vec<(BlobBox, Vec<Vec2>)>> {
        let whole = blob_box(contour)?;
        let pts: Vec<Vec2> = contour
            .iter()
            .map(|p| Vec2::new(p.x as f64, p.y as f64))
            .collect();
        let k = self.cfg.m_per_px;
        let too_long = (whole.width * k < 2.25 && whole.length * k > self.cfg.split_length_m)
            || whole.length * k > 13.5;
        // Wider than any vehicle: two side by side, joined by a shadow on one of them.
        let too_wide = whole.width * k > 2.9;
        if !too_long && !too_wide {
            return Ok(vec![(whole, pts)]);
        }
        // Cut across the axis (side by side: a blob wider than any vehicle) or along it
        // (queues); when both apply, across first, along where that finds no neck.
        let along_axis = (unit(whole.axis), whole.length, 2.8);
        let across_axis = (
            unit(whole.axis + std::f64::consts::FRAC_PI_2),
            whole.width,
            1.4,
        );
        let mut tries = Vec::new();
        if too_wide {
            tries.push(across_axis);
        }
        if too_long {
            tries.push(along_axis);
        }
        // The blob's pixels.
        let rect = imgproc::bounding_rect(contour)?;
        let mut blob = Mat::new_size_with_default(rect.size(), core::CV_8UC1, Scalar::all(0.0))?;
        let mut one = Vector::<Vector<Point>>::new();
        one.push(contour.clone());
        imgproc::draw_contours(
            &mut blob,
            &one,
            0,
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            &core::no_array(),
            i32::MAX,
            Point::new(-rect.x, -rect.y),
        )?;
        let mut and = Mat::default();
        core::bitwise_and(&blob, &Mat::roi(mask, rect)?, &mut and, &core::no_array())?;
        let mut pixels: Vec<Vec2> = Vec::new();
        for y in 0..rect.height {
            let row = and.at_row::<u8>(y)?;
            for (x, &v) in row.iter().enumerate() {
                if v != 0 {
                    pixels.push(Vec2::new((rect.x + x as i32) as f64, (rect.y + y) as f64));
                }
            }
        }
        // The width profile in the direction of a cut, and its necks.
        let found = tries.into_iter().find_map(|(dir, extent, min_piece_m)| {
            let half = extent / 2.0;
            let n_bins = extent.ceil() as usize + 1;
            let mut profile = vec![0u32; n_bins];
            for p in &pixels {
                let t = ((p - whole.center).dot(&dir) + half).clamp(0.0, n_bins as f64 - 1.0);
                profile[t as usize] += 1;
            }
            let cuts = necks(&profile, (min_piece_m / k) as usize);
            (!cuts.is_empty()).then_some((dir, half, cuts))
        });
        let Some((dir, half, cuts)) = found else {
            return Ok(vec![(whole, pts)]);
        };
        let mut bounds = vec![f64::MIN];
        bounds.extend(cuts.iter().map(|&c| c as f64 - half));
        bounds.push(f64::MAX);
        let mut out = Vec::new();
        for w in bounds.windows(2) {
            let part: Vector<Point> = pixels
                .iter()
                .filter(|p| {
                    let t = (*p - whole.center).dot(&dir);
                    t >= w[0] && t < w[1]
                })
                .map(|p| Point::new(p.x as i32, p.y as i32))
                .collect();
            let min_px = (self.cfg.min_area_m2 / (k * k)) as usize;
            if part.len() < min_px.max(5) {
                continue;
            }
            let b = blob_box(&part)?;
            let border: Vec<Vec2> = pts
                .iter()
                .filter(|p| {
                    let t = (*p - whole.center).dot(&dir);
                    t >= w[0] && t < w[1]
                })
                .copied()
                .collect();
            out.push((b, border));
        }
        Ok(out)
    }
}

/// The minimum-area rectangle of a set of pixel centres, grown by one pixel (half a
/// pixel on each side: the centres lie inside the blob's edge).
fn blob_box(points: &Vector<Point>) -> opencv::Result<BlobBox> {
    let area = imgproc::contour_area(points, false)?.max(points.len() as f64);
    let r = min_rect(points)?;
    Ok(BlobBox {
        fill: (area / (r.length * r.width)).min(1.0),
        ..r
    })
}

/// The minimum-area rectangle of a set of pixel centres, grown by one pixel, with no
/// fill (1).
fn min_rect(points: &Vector<Point>) -> opencv::Result<BlobBox> {
    let r = imgproc::min_area_rect(points)?;
    let (sw, sh) = (r.size.width as f64 + 1.0, r.size.height as f64 + 1.0);
    let a = (r.angle as f64).to_radians();
    let (length, width, axis) = if sw >= sh {
        (sw, sh, a)
    } else {
        (sh, sw, a + std::f64::consts::FRAC_PI_2)
    };
    Ok(BlobBox {
        center: Vec2::new(r.center.x as f64, r.center.y as f64),
        axis,
        length,
        width,
        fill: 1.0,
    })
}

/// Where a width profile narrows to a neck between two vehicles: bins whose width is
/// under 55% of the smaller of the widest parts on either side, at least `min_piece`
/// bins from either end and from each other.
fn necks(profile: &[u32], min_piece: usize) -> Vec<usize> {
    let n = profile.len();
    if n < 2 * min_piece + 1 {
        return Vec::new();
    }
    let mut cuts = Vec::new();
    let mut last = 0usize;
    let mut i = min_piece;
    while i + min_piece < n {
        let left = *profile[last..i].iter().max().unwrap_or(&0);
        let right = *profile[i + 1..].iter().max().unwrap_or(&0);
        let v = profile[i];
        // The local minimum of a small window, to cut at the narrowest point.
        let window = &profile[i.saturating_sub(3)..(i + 4).min(n)];
        let is_min = window.iter().all(|&w| w >= v);
        if is_min && (v as f64) < 0.55 * left.min(right) as f64 && i - last >= min_piece {
            cuts.push(i);
            last = i;
            i += min_piece;
            continue;
        }
        i += 1;
    }
    cuts
}

/// Whether a blob reaches the edge of what the frame shows.
/// The border points of a blob that lie within 2 px of the frame's border (of `valid`).
fn border_contact(points: &[Vec2], valid: &Mat) -> opencv::Result<Vec<Vec2>> {
    let (w, h) = (valid.cols(), valid.rows());
    let v = valid.data_bytes()?;
    let mut out = Vec::new();
    for p in points {
        let (x, y) = (p.x as i32, p.y as i32);
        for (dx, dy) in [(-2, 0), (2, 0), (0, -2), (0, 2)] {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= w || ny >= h || v[(ny * w + nx) as usize] == 0 {
                out.push(*p);
                break;
            }
        }
    }
    Ok(out)
}

/// Whether the frame's border cuts a box along its length (the contact points spread
/// farther along its axis than across it): what shows of a vehicle driving beside the
/// border is narrower than the vehicle, what shows of one crossing it is not.
fn cut_lengthwise(contact: &[Vec2], axis_rad: f64) -> bool {
    let along = unit(axis_rad);
    let across = Vec2::new(-along.y, along.x);
    let spread = |d: Vec2| {
        let (lo, hi) = contact
            .iter()
            .map(|p| p.dot(&d))
            .fold((f64::MAX, f64::MIN), |(l, h), t| (l.min(t), h.max(t)));
        hi - lo
    };
    !contact.is_empty() && spread(along) > spread(across)
}

/// The frame's exposure relative to the background: the median luminance ratio over a
/// sparse grid of pixels (vehicles are a minority of them).
fn frame_gain<'a>(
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
            (b > 40.0 && a > 0.0).then(|| a / b)
        })
        .collect();
    median_ratio(&mut ratios).unwrap_or(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cvmat::mat_from_slice;
    use opencv::core::Rect;

    const W: i32 = 200;
    const H: i32 = 120;

    fn background(image: Vec<u8>, road_colour: Vec<u8>) -> Background {
        Background {
            image,
            width: W as usize,
            height: H as usize,
            canvas: crate::detect::canvas::Canvas::reference(W as usize, H as usize),
            n_samples: 0,
            pixels_restored: 0,
            foreground_counts: vec![0; (W * H) as usize],
            valid_counts: vec![0; (W * H) as usize],
            road_colour,
            road_typical: Vec::new(),
        }
    }

    fn detector() -> ClassicalDetector {
        let bg = background(
            vec![90; (W * H * 3) as usize],
            vec![0; (W * H * 3) as usize],
        );
        ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap()
    }

    fn mask(rects: &[(i32, i32, i32, i32)]) -> Mat {
        let mut m =
            Mat::new_size_with_default(Size::new(W, H), core::CV_8UC1, Scalar::all(0.0)).unwrap();
        for &(x, y, w, h) in rects {
            imgproc::rectangle(
                &mut m,
                Rect::new(x, y, w, h),
                Scalar::all(255.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        m
    }

    fn all_valid() -> Mat {
        Mat::new_size_with_default(Size::new(W, H), core::CV_8UC1, Scalar::all(255.0)).unwrap()
    }

    /// A frame of six light vans on asphalt (100), their shadows (50) to the lower
    /// right, each with dark glass (42, a shadow's ratio) across its front end: the top
    /// row drives west (the glass away from the sun), the others east.
    fn vans_in_the_sun() -> Mat {
        let mut frame =
            Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(100.0)).unwrap();
        let mut rect = |x: i32, y: i32, w: i32, h: i32, c: f64| {
            imgproc::rectangle(
                &mut frame,
                Rect::new(x, y, w, h),
                Scalar::all(c),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        };
        for (row, y) in [10, 48, 86].into_iter().enumerate() {
            for x in [20, 120] {
                rect(x + 5, y + 4, 52, 20, 50.0);
                rect(x, y, 52, 20, 200.0);
                let glass_x = if row == 0 { x + 2 } else { x + 42 };
                rect(glass_x, y + 2, 8, 16, 42.0);
            }
        }
        frame
    }

    #[test]
    fn a_vans_windscreen_away_from_the_sun_belongs_to_the_van() {
        let road = vec![100u8; (W * H * 3) as usize];
        let bg = background(road.clone(), road);
        let frame = vans_in_the_sun();
        let found_with = |cfg: ClassicalConfig| {
            let d = ClassicalDetector::new(&bg, None, cfg).unwrap();
            let mut found = d.detect(0, &frame, &Homography::identity()).unwrap();
            found.sort_by(|a, b| {
                (a.y_ref_px, a.x_ref_px)
                    .partial_cmp(&(b.y_ref_px, b.x_ref_px))
                    .unwrap()
            });
            found
        };
        let found = found_with(ClassicalConfig::new(0.1));
        assert_eq!(found.len(), 6, "{found:?}");
        // The west-bound vans (glass on the side away from the shadows) are whole...
        for (d, x) in found[..2].iter().zip([46.0, 146.0]) {
            assert!((d.x_ref_px - x).abs() < 2.0, "{d:?}");
            assert!((d.length_px - 52.0).abs() < 3.5, "{d:?}");
        }
        // ...the east-bound keep their glass with their shadow (not taken in).
        for d in &found[2..] {
            assert!(d.length_px < 46.0, "{d:?}");
        }
        // Without the rule the west-bound vans lose their front too.
        let mut cfg = ClassicalConfig::new(0.1);
        cfg.glass_max_m = 0.0;
        let found = found_with(cfg);
        assert!(found[..2].iter().all(|d| d.length_px < 46.0), "{found:?}");
    }

    #[test]
    fn shadows_fall_the_same_way_for_every_vehicle() {
        let road = vec![100u8; (W * H * 3) as usize];
        let d = ClassicalDetector::new(
            &background(road.clone(), road),
            None,
            ClassicalConfig::new(0.1),
        )
        .unwrap();
        let (mask, dark) = d
            .masks_within(
                &vans_in_the_sun(),
                &all_valid(),
                1.0,
                &Tiles::all(W as usize, H as usize),
            )
            .unwrap();
        let found = d.boxes(0, &mask, &all_valid()).unwrap();
        let sun = shadow_side(&found, dark.data_bytes().unwrap(), W as usize).unwrap();
        // Offsets (5, 4) px: down and to the right.
        assert!(sun.x > 0.5 && sun.y > 0.3, "{sun:?}");
        assert!(shadow_side(&[], dark.data_bytes().unwrap(), W as usize).is_none());
    }

    #[test]
    fn a_black_car_that_reads_as_a_shadow_is_a_vehicle_and_a_shadow_is_not() {
        // Dark asphalt (80); a black car (32: 0.4 of the road, a shadow's ratio) and a
        // white one, each with its shadow (40: the road halved) towards the lower right.
        let bg = background(
            vec![80; (W * H * 3) as usize],
            vec![80; (W * H * 3) as usize],
        );
        let mut frame =
            Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(80.0)).unwrap();
        for (x, colour) in [(20, 32.0), (120, 235.0)] {
            for (dx, dy, c) in [(5, 4, 40.0), (0, 0, colour)] {
                imgproc::rectangle(
                    &mut frame,
                    Rect::new(x + dx, 40 + dy, 46, 18),
                    Scalar::all(c),
                    -1,
                    imgproc::LINE_8,
                    0,
                )
                .unwrap();
            }
        }
        let found_with = |cfg: ClassicalConfig| {
            let d = ClassicalDetector::new(&bg, None, cfg).unwrap();
            let fg = d.foreground(&frame, &all_valid()).unwrap();
            let mut found = d.boxes(0, &fg, &all_valid()).unwrap();
            found.sort_by(|a, b| a.x_ref_px.total_cmp(&b.x_ref_px));
            found
        };
        let found = found_with(ClassicalConfig::new(0.1));
        assert_eq!(found.len(), 2, "{found:?}");
        // The black car's box holds its shadow (it is as dark); the white car's does not.
        assert!((found[0].x_ref_px - 45.5).abs() < 3.5, "{:?}", found[0]);
        assert!(found[0].length_px < 53.0, "{:?}", found[0]);
        assert!((found[1].x_ref_px - 143.0).abs() < 1.5, "{:?}", found[1]);
        assert!((found[1].length_px - 46.0).abs() < 2.5, "{:?}", found[1]);
        // Without the rule the black car is lost as a shadow.
        let mut cfg = ClassicalConfig::new(0.1);
        cfg.dark_min_area_m2 = 1e9;
        let found = found_with(cfg);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].x_ref_px > 100.0, "{found:?}");
    }

    #[test]
    fn a_sliver_at_the_border_is_no_vehicle_but_a_vehicle_cut_lengthwise_is() {
        // The frame covers x >= 10 and y >= 10 of the canvas.
        let mut valid = all_valid();
        imgproc::rectangle(
            &mut valid,
            Rect::new(0, 0, W, 10),
            Scalar::all(0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        imgproc::rectangle(
            &mut valid,
            Rect::new(0, 0, 10, H),
            Scalar::all(0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        // A strip 0.4 m wide along a lane, out of the left border; a car beside the top
        // border with 1 m of its width in view.
        let m = mask(&[(10, 60, 40, 4), (100, 10, 45, 10)]);
        let found = detector().boxes(0, &m, &valid).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(
            found[0].truncated && (found[0].x_ref_px - 122.0).abs() < 2.0,
            "{found:?}"
        );
    }

    /// Paints `colour` (BGR) over x in `xs`, rows 50..75 (a bus's 2.5 m), of a W x H image.
    fn paint(img: &mut [u8], xs: std::ops::Range<i32>, colour: [u8; 3]) {
        for y in 50..75 {
            for x in xs.clone() {
                let p = ((y * W + x) * 3) as usize;
                img[p..p + 3].copy_from_slice(&colour);
            }
        }
    }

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

    #[test]
    fn a_bus_that_crept_forward_out_of_the_background_is_one_box() {
        const BODY: [u8; 3] = [30, 30, 150];
        const ROOF: [u8; 3] = [235, 235, 235];
        let road = vec![100u8; (W * H * 3) as usize];
        // The background holds the bus where it waited (x 30..140); it then moved 3 m on.
        let mut image = road.clone();
        paint(&mut image, 30..140, BODY);
        let mut frame = road.clone();
        paint(&mut frame, 60..170, BODY);
        // Its roof units where the background shows plain roof.
        paint(&mut frame, 70..100, ROOF);
        let detect = |image: &[u8], frame: &[u8]| {
            let mut bg = background(image.to_vec(), vec![0; (W * H * 3) as usize]);
            bg.road_typical = road.clone();
            let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
            let frame = mat_from_slice(frame, 3, H as usize).unwrap();
            d.detect(0, &frame, &Homography::identity()).unwrap()
        };
        // Foreground at the roof unit and the front only; the background between them.
        let found = detect(&image, &frame);
        assert_eq!(found.len(), 1, "{found:?}");
        // From the roof units' back to the front (x 70..170), less the blur's spread.
        let bus = &found[0];
        assert!((bus.length_px - 98.0).abs() < 2.0, "{bus:?}");
        assert!((bus.x_ref_px - 120.0).abs() < 2.0, "{bus:?}");
        // Two vehicles with the road between them stay two.
        let mut two = road.clone();
        paint(&mut two, 70..100, ROOF);
        paint(&mut two, 140..170, BODY);
        assert_eq!(detect(&road, &two).len(), 2);
        // So do two over a crosswalk (stripes of 0.5 m the background holds too).
        let mut crossing = road.clone();
        for x in (100..140).step_by(10) {
            paint(&mut crossing, x..x + 5, ROOF);
        }
        let mut two = crossing.clone();
        paint(&mut two, 70..100, ROOF);
        paint(&mut two, 140..170, BODY);
        assert_eq!(detect(&crossing, &two).len(), 2);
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
        let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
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
        let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
        let fg = d.foreground(&frame, &all_valid()).unwrap();
        let found = d.boxes(0, &fg, &all_valid()).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
    }

    #[test]
    fn a_vehicle_half_in_the_background_is_completed_but_not_into_a_queue() {
        // The background holds the front of a white car (x 50..74; the road was put
        // back under its rear); the frame shows the whole car, x 50..96.
        let with_white = |x0: i32, x1: i32| {
            let mut image = vec![90u8; (W * H * 3) as usize];
            for y in 40..58 {
                for x in x0..x1 {
                    let p = ((y * W + x) * 3) as usize;
                    image[p..p + 3].fill(230);
                }
            }
            image
        };
        let frame_with = |x0: i32| {
            let mut frame =
                Mat::new_size_with_default(Size::new(W, H), core::CV_8UC3, Scalar::all(90.0))
                    .unwrap();
            imgproc::rectangle(
                &mut frame,
                Rect::new(x0, 40, 96 - x0, 18),
                Scalar::all(230.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
            frame
        };
        let found_with = |image: Vec<u8>, frame: Mat| {
            let mut bg = background(image, vec![90; (W * H * 3) as usize]);
            bg.road_typical = vec![90; (W * H * 3) as usize];
            let d = ClassicalDetector::new(&bg, None, ClassicalConfig::new(0.1)).unwrap();
            d.detect(0, &frame, &Homography::identity()).unwrap()
        };
        let found = found_with(with_white(50, 74), frame_with(50));
        assert_eq!(found.len(), 1, "{found:?}");
        let b = &found[0];
        assert!((b.length_px - 45.0).abs() < 3.0, "{b:?}");
        assert!((b.x_ref_px - 72.5).abs() < 2.0, "{b:?}");
        // A white vehicle standing right in front of it, in the background and in the
        // frame: the run is longer than any car, so the box keeps to what it sees.
        let found = found_with(with_white(10, 74), frame_with(10));
        assert_eq!(found.len(), 1, "{found:?}");
        assert!(found[0].length_px < 25.0, "{:?}", found[0]);
    }

    #[test]
    fn a_blob_becomes_a_box_of_its_size() {
        let d = detector();
        // A car 4.6 x 1.8 m at 0.1 m/px, blurred by the edge spread on each side.
        let e: f64 = 1.2;
        let (l, w) = (46.0 + 2.0 * e, 18.0 + 2.0 * e);
        let found = d
            .boxes(
                0,
                &mask(&[(50, 40, l.round() as i32, w.round() as i32)]),
                &all_valid(),
            )
            .unwrap();
        assert_eq!(found.len(), 1);
        let b = &found[0];
        assert!(
            (b.length_px - 46.0).abs() < 1.0 && (b.width_px - 18.0).abs() < 1.0,
            "{b:?}"
        );
        assert!(b.axis_ref_rad.abs() < 1e-6 && !b.truncated);
        assert_eq!(b.class, VehicleClass::Car);
        // A strip 0.9 m wide (a car's edge showing beside a tree) is no vehicle.
        let strip = mask(&[(50, 40, l.round() as i32, (9.0 + 2.0 * e).round() as i32)]);
        assert!(d.boxes(0, &strip, &all_valid()).unwrap().is_empty());
    }

    #[test]
    fn a_vehicle_cut_by_the_frame_border_is_completed_and_flagged() {
        let d = detector();
        // 30 px of a car visible at the right border.
        let found = d
            .boxes(0, &mask(&[(W - 30, 50, 30, 20)]), &all_valid())
            .unwrap();
        assert_eq!(found.len(), 1);
        let b = &found[0];
        assert!(b.truncated);
        assert!((b.length_px - 46.0).abs() < 1e-6, "{b:?}");
        // Completed away from the border: its end stays at the border.
        assert!(
            (b.x_ref_px + b.length_px / 2.0 - W as f64).abs() < 2.0,
            "{b:?}"
        );
        // Less than half of it in view: not placed yet.
        let mostly_out = mask(&[(W - 20, 50, 20, 20)]);
        assert!(d.boxes(0, &mostly_out, &all_valid()).unwrap().is_empty());
    }

    #[test]
    fn touching_vehicles_are_split_and_pieces_of_one_are_joined() {
        let d = detector();
        // Two cars nose to tail joined by a thin bridge (a shadow that was not dropped).
        let queue = mask(&[(10, 50, 48, 20), (58, 58, 4, 4), (62, 50, 48, 20)]);
        assert_eq!(d.boxes(0, &queue, &all_valid()).unwrap().len(), 2);
        // One car whose windscreen (6 px) cut it in two: one box.
        let cut = mask(&[(10, 50, 15, 20), (31, 50, 27, 20)]);
        let found = d.boxes(0, &cut, &all_valid()).unwrap();
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0].length_px - 45.6).abs() < 1.5, "{:?}", found[0]);
        // Two cars 2 m apart in one lane stay two.
        let apart = mask(&[(10, 50, 48, 20), (78, 50, 48, 20)]);
        assert_eq!(d.boxes(0, &apart, &all_valid()).unwrap().len(), 2);
        // A bus and a truck side by side, joined by a shadow: the blob is too long for a
        // vehicle as well as too wide, and is cut across.
        let side = mask(&[(10, 20, 122, 27), (70, 47, 30, 10), (70, 57, 82, 27)]);
        let mut found = d.boxes(0, &side, &all_valid()).unwrap();
        found.sort_by(|a, b| b.length_px.total_cmp(&a.length_px));
        assert_eq!(found.len(), 2, "{found:?}");
        assert!((found[0].length_px - 120.0).abs() < 3.0, "{found:?}");
        assert!((found[1].length_px - 80.0).abs() < 3.0, "{found:?}");
    }

    #[test]
    fn the_table_of_unchanged_levels_is_the_foreground_test() {
        for gain in [0.7f32, 0.93, 1.0, 1.0137, 1.41] {
            let table = unchanged_levels(gain, 25.0);
            for b in 0..=255u8 {
                let level = (b as f32 * gain).max(1.0);
                let (lo, hi) = table[b as usize];
                for x in 0..=255u8 {
                    let near = (x as f32 - level).abs() <= 25.0;
                    assert_eq!((lo..=hi).contains(&x), near, "gain {gain}, b {b}, x {x}");
                }
            }
        }
    }

    #[test]
    fn components_by_runs_are_the_8_connected_components() {
        let (w, h) = (97usize, 61usize);
        let mut rng = urbanflow::rng::SimRng::new(4);
        // Sparse blobs and single pixels, split over two masks.
        let (mut a, mut b) = (vec![0u8; w * h], vec![0u8; w * h]);
        for _ in 0..40 {
            let (x, y) = (
                rng.uniform(0.0, w as f64) as usize,
                rng.uniform(0.0, h as f64) as usize,
            );
            let (bw, bh) = (
                1 + rng.uniform(0.0, 9.0) as usize,
                1 + rng.uniform(0.0, 5.0) as usize,
            );
            let m = if rng.uniform(0.0, 1.0) < 0.5 {
                &mut a
            } else {
                &mut b
            };
            for yy in y..(y + bh).min(h) {
                for xx in x..(x + bw).min(w) {
                    m[yy * w + xx] = 255;
                }
            }
        }
        // Two pixels touching only at a corner are one component.
        a[10 * w + 90] = 255;
        b[11 * w + 91] = 255;
        let (runs, roots) = components(&a, &b, w);
        let mut ours = vec![usize::MAX; w * h];
        for (r, &root) in runs.iter().zip(&roots) {
            ours[r.y * w + r.x0..r.y * w + r.x1].fill(root);
        }
        let union: Vec<u8> = a.iter().zip(&b).map(|(x, y)| x | y).collect();
        let union = mat_from_slice(&union, 1, h).unwrap();
        let mut labels = Mat::default();
        imgproc::connected_components(&union, &mut labels, 8, core::CV_32S).unwrap();
        let theirs: &[i32] = labels.data_typed().unwrap();
        // The same partition: one label of theirs for each of ours, and back.
        let (mut to_theirs, mut to_ours) = (
            std::collections::HashMap::new(),
            std::collections::HashMap::new(),
        );
        for p in 0..w * h {
            assert_eq!(ours[p] == usize::MAX, theirs[p] == 0, "at {p}");
            if theirs[p] != 0 {
                assert_eq!(*to_theirs.entry(ours[p]).or_insert(theirs[p]), theirs[p]);
                assert_eq!(*to_ours.entry(theirs[p]).or_insert(ours[p]), ours[p]);
            }
        }
        assert_eq!(ours[10 * w + 90], ours[11 * w + 91]);
        assert!(to_ours.len() > 10, "{} components", to_ours.len());
    }

    #[test]
    fn necks_split_two_touching_blobs() {
        // Two vehicles 46 bins long, 18 wide, joined by a 4-wide bridge.
        let mut p = vec![18u32; 46];
        p.extend([4, 4, 4]);
        p.extend(vec![18u32; 46]);
        let cuts = necks(&p, 28);
        assert_eq!(cuts.len(), 1);
        assert!((46..49).contains(&cuts[0]), "{cuts:?}");
        // One long bus has no neck.
        assert!(necks(&[25u32; 120], 28).is_empty());
    }
}
