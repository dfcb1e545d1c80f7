//! The empty-road background of a recording, from stabilized samples spread over the
//! whole video, on the canvas that covers every frame ([`super::canvas`]; the reference
//! frame itself when built with [`BackgroundBuilder::build`]).
//!
//! A per-pixel temporal median is the start: anything moving is gone from it. A vehicle
//! that waits most of the recording at a red light is not, so every pixel also looks for
//! a second stable value among the samples that disagree with the median (the road seen
//! before the vehicle came or after it left). Where such second values form a region,
//! the one that continues the surrounding background across the region's border is the
//! road: a vehicle (or its shadow) breaks that continuity, the road does not. Where the
//! road shows only in the gaps of a queue, a value seen on separate visits close to the
//! road's colour around replaces one seen in one stretch of time; the road's colour is
//! the one seen most often around over all the samples, which no waiting vehicle pulls.
//! Around a vehicle so removed, its rim (its outline, its shadow on a marking) goes with
//! it where that came and went in the same stretch of time.
//!
//! Samples are kept as the frames were decoded until the canvas is known (the end of
//! the stabilization pass), then warped onto it one by one (BGR, `(0, 0, 0)` = outside
//! the frame at that moment), so memory is about `samples × width × height × 3` bytes:
//! 60 samples of 1080p are 370 MB.

use super::canvas::Canvas;
use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::{Homography, Vec2};

/// Tuning of the background model.
#[derive(Debug, Clone, PartialEq)]
pub struct BackgroundConfig {
    /// Frames sampled over the recording (at most)...
    pub samples: usize,
    /// ...and at least this far apart, s: three consecutive samples that agree are then
    /// a second or more of standstill, which a vehicle driving by never shows.
    pub min_interval_s: f64,
    /// A sample differs from a value when a channel differs by more than this, grey levels.
    pub differ_levels: u8,
    /// Three consecutive samples are a stable run when no channel spans more, levels.
    pub stable_levels: u8,
    /// A second state needs this many stable runs.
    pub min_runs: usize,
    /// The second-state mask is opened by a disk this wide, px.
    pub ambiguity_open_px: i32,
    /// The square over which the local road colour is averaged, px.
    pub road_window_px: i32,
    /// Bright structures narrower than this are markings: what waited on them does not
    /// replace them (a square's side, px).
    pub marking_max_px: i32,
    /// The samples together hold at most this many bytes (4K frames: 30 samples).
    pub max_sample_bytes: usize,
    /// The road recurring between the vehicles of a queue.
    pub recur: RecurConfig,
}

/// Tuning of the repair where the road shows only between the vehicles of a queue
/// (`restore_recurring`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecurConfig {
    /// The road's value must be seen in at least this many samples...
    pub min_samples: usize,
    /// ...in at least this many separate visits (a vehicle waiting is one visit).
    pub min_visits: usize,
    /// ...and be within this many levels (any channel) of the typical colour around.
    pub road_levels: f32,
    /// The value replaced must have at least this share of its samples in one stretch
    /// (samples at most one apart: one vehicle's wait, not a marking seen between
    /// passing vehicles; a vehicle of its colour driving by later is a sample or two)...
    pub one_stretch: f32,
    /// ...and that stretch span at most this share of the samples (not the whole
    /// recording).
    pub max_stretch: f32,
    /// The square over which the typical colour around (medians) is taken, px.
    pub window_px: i32,
}

impl Default for RecurConfig {
    fn default() -> Self {
        RecurConfig {
            min_samples: 3,
            min_visits: 2,
            road_levels: 30.0,
            one_stretch: 0.75,
            max_stretch: 0.9,
            window_px: 113,
        }
    }
}

impl Default for BackgroundConfig {
    fn default() -> Self {
        BackgroundConfig {
            samples: 60,
            min_interval_s: 0.4,
            differ_levels: 20,
            stable_levels: 15,
            min_runs: 2,
            ambiguity_open_px: 7,
            road_window_px: 41,
            marking_max_px: 7,
            max_sample_bytes: 768 << 20,
            recur: RecurConfig::default(),
        }
    }
}

/// Collects stabilized samples of a recording.
pub struct BackgroundBuilder {
    cfg: BackgroundConfig,
    width: usize,
    height: usize,
    samples: Vec<Sample>,
    /// The frame each sample was taken from.
    frames: Vec<u32>,
}

/// A sample as it was handed over: the canvas it goes onto is known only at the end of
/// the stabilization pass.
enum Sample {
    /// A frame (BGR, its own pixels) and where it lies in the reference frame.
    Frame(Mat, Homography),
    /// Reference-frame pixels (BGR, `(0, 0, 0)` = no data).
    Reference(Vec<u8>),
}

/// What the builder made.
pub struct Background {
    /// The empty road, BGR, canvas pixels.
    pub image: Vec<u8>,
    /// The canvas's size.
    pub width: usize,
    pub height: usize,
    /// Where the canvas lies in the reference frame; every per-pixel field is on it.
    pub canvas: Canvas,
    /// Samples whose pixels went into it.
    pub n_samples: usize,
    /// Pixels where a waiting vehicle was in the median and the road was put back.
    pub pixels_restored: usize,
    /// Per pixel, the samples in which it differed from the background (a vehicle was there).
    pub foreground_counts: Vec<u16>,
    /// Per pixel, the samples in which it was inside the frame.
    pub valid_counts: Vec<u16>,
    /// The local road colour (BGR; 0 where unknown): the mean of the unambiguous pixels
    /// around. Where the background is far from it (a vehicle no road was ever seen
    /// under), a frame showing this colour shows the road, not a vehicle.
    pub road_colour: Vec<u8>,
    /// The typical road colour around each pixel (BGR; 0 where unknown): medians of the
    /// unambiguous pixels over about 11 m, which the markings, kerbs and waiting vehicles
    /// beside a lane do not pull.
    pub road_typical: Vec<u8>,
}

impl BackgroundBuilder {
    pub fn new(width: usize, height: usize, cfg: BackgroundConfig) -> Self {
        BackgroundBuilder {
            cfg,
            width,
            height,
            samples: Vec::new(),
            frames: Vec::new(),
        }
    }

    /// How many samples to take of a recording of `n_frames` frames at `fps`.
    pub fn sample_count(
        cfg: &BackgroundConfig,
        n_frames: u64,
        fps: f64,
        width: usize,
        height: usize,
    ) -> usize {
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            30.0
        };
        let spaced = (n_frames as f64 / (fps * cfg.min_interval_s)).floor() as usize;
        let fit = cfg.max_sample_bytes / (3 * width * height).max(1);
        cfg.samples.min(spaced).min(fit).max(3)
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Adds frame `frame` (BGR, its own pixels) that `ref_from_frame` places in the
    /// reference frame; it is warped onto the canvas when the background is built.
    pub fn add(
        &mut self,
        frame: u32,
        frame_bgr: &Mat,
        ref_from_frame: &Homography,
    ) -> opencv::Result<()> {
        self.samples
            .push(Sample::Frame(frame_bgr.try_clone()?, *ref_from_frame));
        self.frames.push(frame);
        Ok(())
    }

    /// Adds a sample already in the reference frame (BGR, `(0, 0, 0)` = no data); the
    /// samples so added are frames 0, 1, 2… in their order.
    pub fn add_reference_pixels(&mut self, bgr: Vec<u8>) {
        assert_eq!(bgr.len(), self.width * self.height * 3);
        self.frames.push(self.samples.len() as u32);
        self.samples.push(Sample::Reference(bgr));
    }

    /// The background on the reference frame itself.
    pub fn build(self) -> opencv::Result<Background> {
        let canvas = Canvas::reference(self.width, self.height);
        self.build_on(canvas)
    }

    /// The background on `canvas` (grown from this builder's reference frame).
    pub fn build_on(self, canvas: Canvas) -> opencv::Result<Background> {
        Ok(self.build_keeping(canvas, false)?.0)
    }

    /// The background on `canvas`, and its samples on the canvas when `keep` (to build
    /// it again with the vehicles found in them left out: [`KeptSamples::rebuild`]).
    pub fn build_keeping(
        mut self,
        canvas: Canvas,
        keep: bool,
    ) -> opencv::Result<(Background, Option<KeptSamples>)> {
        assert_eq!(
            (canvas.ref_width, canvas.ref_height),
            (self.width, self.height),
            "the canvas grows this reference frame"
        );
        // Each sample onto the canvas, two at a time.
        let mut samples: Vec<Option<Sample>> = std::mem::take(&mut self.samples)
            .into_iter()
            .map(Some)
            .collect();
        let half = samples.len().div_ceil(2);
        let (a, b) = samples.split_at_mut(half);
        let on_canvas = |part: &mut [Option<Sample>]| -> opencv::Result<Vec<Vec<u8>>> {
            part.iter_mut()
                .filter_map(Option::take)
                .map(|s| canvas_pixels(s, &canvas))
                .collect()
        };
        let (first, second) = std::thread::scope(|sc| {
            let first = sc.spawn(|| on_canvas(a));
            let second = on_canvas(b);
            (first.join().expect("a sample warp thread panicked"), second)
        });
        let mut samples = first?;
        samples.extend(second?);
        let background = build_from(&self.cfg, &mut samples, canvas, None)?;
        let kept = keep.then(|| KeptSamples {
            frames: std::mem::take(&mut self.frames),
            pixels: samples,
            canvas,
            cfg: self.cfg.clone(),
        });
        Ok((background, kept))
    }
}

/// A background's samples on its canvas (BGR, `(0, 0, 0)` = no data), kept for a
/// second look.
pub struct KeptSamples {
    /// The frame each sample was taken from.
    pub frames: Vec<u32>,
    pixels: Vec<Vec<u8>>,
    canvas: Canvas,
    cfg: BackgroundConfig,
}

/// Which pixels of a background built again without the vehicles replace the first
/// background's ([`KeptSamples::rebuild`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RebuildConfig {
    /// Seen in fewer samples than this (once the vehicles are out), a pixel keeps the
    /// first background's value...
    pub min_seen: u16,
    /// ...and in fewer than this, it takes the new value only where that is the road
    /// (within `road_levels` of the typical road colour, any channel) and the first
    /// one was not: a few samples show the road that a queue hid, or the shadows and
    /// edges of what drove by untracked.
    pub sure_seen: u16,
    pub road_levels: f32,
}

impl Default for RebuildConfig {
    fn default() -> Self {
        RebuildConfig {
            min_seen: 3,
            sure_seen: 8,
            road_levels: 30.0,
        }
    }
}

impl KeptSamples {
    /// The background built again with the vehicles of each sample left out:
    /// `vehicles(frame)` gives the polygons (canvas pixels, convex) where vehicles stood
    /// in that frame; their pixels count as not seen. A vehicle that waited in the
    /// first background's samples for most of the recording is then gone from it
    /// wherever the road was seen around it. Where too few samples are left (`cfg`),
    /// `first`'s pixel stays (and its local road colour); its typical road colour and
    /// traffic counts stay everywhere (where traffic drove is what the samples showed
    /// before their vehicles were left out; the road mask is built from it).
    pub fn rebuild(
        mut self,
        vehicles: &dyn Fn(u32) -> Vec<Vec<Vec2>>,
        first: &Background,
        cfg: &RebuildConfig,
    ) -> opencv::Result<Background> {
        let (w, h) = (self.canvas.width, self.canvas.height);
        assert_eq!((first.width, first.height), (w, h), "the same canvas");
        let size = Size::new(w as i32, h as i32);
        for (pixels, &frame) in self.pixels.iter_mut().zip(&self.frames) {
            let polys = vehicles(frame);
            if polys.is_empty() {
                continue;
            }
            let mut mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
            for poly in polys {
                let pts: Vector<Point> = poly
                    .iter()
                    .map(|p| Point::new(p.x.round() as i32, p.y.round() as i32))
                    .collect();
                imgproc::fill_convex_poly(&mut mask, &pts, Scalar::all(255.0), imgproc::LINE_8, 0)?;
            }
            for (px, &m) in pixels.chunks_exact_mut(3).zip(mask.data_bytes()?) {
                if m != 0 {
                    px.fill(0);
                }
            }
        }
        let mut b = build_from(
            &self.cfg,
            &mut self.pixels,
            self.canvas,
            Some(&first.foreground_counts),
        )?;
        let road = |px: &[u8], t: &[u8]| {
            t != [0, 0, 0]
                && px
                    .iter()
                    .zip(t)
                    .all(|(&a, &b)| (a as f32 - b as f32).abs() <= cfg.road_levels)
        };
        for p in 0..w * h {
            let at = p * 3..p * 3 + 3;
            let seen = b.valid_counts[p];
            let typical = &first.road_typical[at.clone()];
            // Few samples left: the new value only where it shows the road the first
            // one did not.
            let reveals_road =
                road(&b.image[at.clone()], typical) && !road(&first.image[at.clone()], typical);
            let keep_first = seen < cfg.min_seen || (seen < cfg.sure_seen && !reveals_road);
            if keep_first {
                b.image[at.clone()].copy_from_slice(&first.image[at.clone()]);
                b.road_colour[at.clone()].copy_from_slice(&first.road_colour[at]);
            }
        }
        // The typical road colour is a median over metres around, which what waited in
        // the first background did not pull.
        b.road_typical.clone_from(&first.road_typical);
        b.foreground_counts.clone_from(&first.foreground_counts);
        b.valid_counts.clone_from(&first.valid_counts);
        Ok(b)
    }
}

/// The background of samples on `canvas` (their exposure normalised in place); where
/// traffic drove from `driven` (per pixel, the samples in which a vehicle was there)
/// when the samples no longer show it (their vehicles left out), else from them.
fn build_from(
    cfg: &BackgroundConfig,
    samples: &mut [Vec<u8>],
    canvas: Canvas,
    driven: Option<&[u16]>,
) -> opencv::Result<Background> {
    let (w, h) = (canvas.width, canvas.height);
    normalise_gains(samples, &canvas.reference_grid(37));
    let (mut image, alt) = stable_states(samples, w * h, cfg);
    let ambiguous = open_mask(&alt, w, h, cfg.ambiguity_open_px)?;
    let local = local_mean(&image, &ambiguous, w, h, cfg.road_window_px)?;
    // The typical road colour from where traffic drove (pixels that changed in two
    // samples or more): trees, roofs, kerbs and grass around a lane never change.
    let changed = match driven {
        Some(d) => d.to_vec(),
        None => counts(samples, &image, cfg.differ_levels).0,
    };
    let never_driven: Vec<u8> = changed
        .iter()
        .map(|&n| if n < 2 { 255 } else { 0 })
        .collect();
    drop(changed);
    let not_road: Vec<u8> = ambiguous
        .iter()
        .zip(&never_driven)
        .map(|(&a, &n)| a | n)
        .collect();
    let window = cfg.recur.window_px;
    let mut typical = local_median(&image, &not_road, w, h, window, 16);
    drop(not_road);
    // Where no traffic drove near, the unambiguous pixels around.
    if typical.cells.iter().any(Option::is_none) {
        let all = local_median(&image, &ambiguous, w, h, window, 64);
        for (t, a) in typical.cells.iter_mut().zip(all.cells) {
            if t.is_none() {
                *t = a;
            }
        }
    }
    // The road's colour for the repair, from the samples themselves: a vehicle that
    // stood long enough to be in the background around a pixel pulls the typical
    // colour above (medians of the background), but not the colour seen most often
    // there (the typical one where too little was driven around to tell). The
    // detector keeps the typical one: its standing vehicles are found where the
    // background is far from it.
    let mut road_mode = local_road_mode(samples, &never_driven, w, h, window, 16);
    drop(never_driven);
    for (m, t) in road_mode.cells.iter_mut().zip(&typical.cells) {
        if m.is_none() {
            *m = *t;
        }
    }
    let pixels_restored = restore(
        &mut image, &alt, &ambiguous, &local, &road_mode, samples, cfg, h,
    )? + restore_recurring(&mut image, samples, &road_mode, cfg)?;
    drop(road_mode);
    let road_typical = typical.to_pixels(h);
    drop(typical);
    // Each intermediate goes as soon as it is used: on a 4K canvas one f32 colour
    // per pixel is over 100 MB.
    drop((alt, local));
    // The road colour the detector sees ghosts by, from the repaired background.
    let local = local_mean(&image, &ambiguous, w, h, cfg.road_window_px)?;
    drop(ambiguous);
    let road_colour: Vec<u8> = local
        .chunks_exact(3)
        .flat_map(|r| {
            let known = r[0] >= 0.0;
            r.iter().map(move |&v| {
                if known {
                    v.round().clamp(1.0, 255.0) as u8
                } else {
                    0
                }
            })
        })
        .collect();
    drop(local);
    let (foreground_counts, valid_counts) = counts(samples, &image, cfg.differ_levels);
    Ok(Background {
        image,
        width: w,
        height: h,
        canvas,
        n_samples: samples.len(),
        pixels_restored,
        foreground_counts,
        valid_counts,
        road_colour,
        road_typical,
    })
}

/// A sample's pixels on the canvas (BGR, `(0, 0, 0)` = no data).
fn canvas_pixels(sample: Sample, canvas: &Canvas) -> opencv::Result<Vec<u8>> {
    let size = Size::new(canvas.width as i32, canvas.height as i32);
    match sample {
        Sample::Frame(frame_bgr, ref_from_frame) => {
            let canvas_from_frame = canvas.canvas_from_ref().compose(&ref_from_frame);
            let warped = warp_to_reference(&frame_bgr, &canvas_from_frame, size)?;
            let valid = frame_footprint(frame_bgr.size()?, &canvas_from_frame, size, 2)?;
            drop(frame_bgr);
            let mut buf = warped.data_bytes()?.to_vec();
            let mask = valid.data_bytes()?;
            for (px, &m) in buf.chunks_exact_mut(3).zip(mask) {
                if m == 0 {
                    px.fill(0);
                } else if px == [0, 0, 0] {
                    px[0] = 1; // a real black pixel is not "outside"
                }
            }
            Ok(buf)
        }
        Sample::Reference(bgr) => {
            if canvas.width == canvas.ref_width && canvas.height == canvas.ref_height {
                return Ok(bgr);
            }
            let mut buf = vec![0u8; canvas.width * canvas.height * 3];
            canvas.paste_reference(&mut buf, &bgr, 3);
            Ok(buf)
        }
    }
}

impl Background {
    /// Uses the image at `path` (BGR, the reference frame's size) as the background.
    pub fn replace_image(&mut self, path: &std::path::Path) -> anyhow::Result<()> {
        use anyhow::Context;
        let m = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR)
            .with_context(|| format!("reading {}", path.display()))?;
        let c = self.canvas;
        anyhow::ensure!(
            m.cols() as usize == c.ref_width && m.rows() as usize == c.ref_height,
            "background {} is {}x{}, the reference frame is {}x{}",
            path.display(),
            m.cols(),
            m.rows(),
            c.ref_width,
            c.ref_height
        );
        // Inside the reference frame the image; beyond it, what the samples built.
        c.paste_reference(&mut self.image, m.data_bytes()?, 3);
        Ok(())
    }

    /// The whole canvas as an OpenCV BGR matrix.
    pub fn canvas_mat(&self) -> opencv::Result<Mat> {
        crate::cvmat::mat_from_slice(&self.image, 3, self.height)
    }

    /// The reference frame's part as an OpenCV BGR matrix (what is saved and shown).
    pub fn to_mat(&self) -> opencv::Result<Mat> {
        self.canvas.crop(&self.canvas_mat()?)
    }
}

/// `frame` warped into the reference frame (outside = black). Only the box around the
/// frame's footprint is interpolated (a canvas is larger than any one frame); the rest
/// is black as it would be.
pub fn warp_to_reference(
    frame: &Mat,
    ref_from_frame: &Homography,
    size: Size,
) -> opencv::Result<Mat> {
    warp_to_reference_within(frame, ref_from_frame, size, None)
}

/// [`warp_to_reference`] filling only the rectangles of `region` (all of the output when
/// `None`); the rest of the output is black, as outside the frame.
pub fn warp_to_reference_within(
    frame: &Mat,
    ref_from_frame: &Homography,
    size: Size,
    region: Option<&[core::Rect]>,
) -> opencv::Result<Mat> {
    let mut out = Mat::new_size_with_default(size, frame.typ(), Scalar::all(0.0))?;
    let whole = core::Rect::new(0, 0, size.width, size.height);
    warp_into(frame, ref_from_frame, &mut out, region.unwrap_or(&[whole]))?;
    Ok(out)
}

/// Warps `frame` by `ref_from_frame` into the rectangles `region` of `out` (bilinear, as
/// [`warp_to_reference_within`]); the rest of `out` is left as it is.
pub fn warp_into(
    frame: &Mat,
    ref_from_frame: &Homography,
    out: &mut Mat,
    region: &[core::Rect],
) -> opencv::Result<()> {
    let size = out.size()?;
    let (fw, fh) = (frame.cols() as f64, frame.rows() as f64);
    let corners: Option<Vec<Vec2>> = [(0.0, 0.0), (fw, 0.0), (fw, fh), (0.0, fh)]
        .iter()
        .map(|&(x, y)| ref_from_frame.apply(Vec2::new(x - 0.5, y - 0.5)))
        .collect();
    let whole = core::Rect::new(0, 0, size.width, size.height);
    // Interpolation reaches a pixel beyond the footprint's edge.
    let footprint = match corners {
        Some(c) => {
            let lo = |f: fn(&Vec2) -> f64| c.iter().map(f).fold(f64::MAX, f64::min).floor() - 2.0;
            let hi = |f: fn(&Vec2) -> f64| c.iter().map(f).fold(f64::MIN, f64::max).ceil() + 2.0;
            let clamp = |v: f64, max: i32| v.clamp(0.0, max as f64) as i32;
            let (x0, y0) = (
                clamp(lo(|p| p.x), size.width),
                clamp(lo(|p| p.y), size.height),
            );
            let (x1, y1) = (
                clamp(hi(|p| p.x), size.width),
                clamp(hi(|p| p.y), size.height),
            );
            core::Rect::new(x0, y0, x1 - x0, y1 - y0)
        }
        // A horizon crosses the frame: no bounding box, the whole output.
        None => whole,
    };
    for r in region {
        let rect = *r & footprint;
        if rect.width <= 0 || rect.height <= 0 {
            continue;
        }
        let shifted =
            Homography::translation(-rect.x as f64, -rect.y as f64).compose(ref_from_frame);
        let shifted = crate::cvmat::mat_from_homography(&shifted)?;
        let mut roi = Mat::roi_mut(out, rect)?;
        imgproc::warp_perspective(
            frame,
            &mut roi,
            &shifted,
            rect.size(),
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
    }
    Ok(())
}

/// The rectangles that cover the set pixels of `mask` (one byte per pixel, `width`
/// wide): bands of `band_rows` rows, each covered by the column runs holding a set
/// pixel, runs less than `merge_px` apart joined (a warp call has a cost of its own).
pub fn mask_cover(mask: &[u8], width: usize, band_rows: usize, merge_px: usize) -> Vec<core::Rect> {
    let height = mask.len() / width.max(1);
    let mut rects = Vec::new();
    for y0 in (0..height).step_by(band_rows.max(1)) {
        let y1 = (y0 + band_rows).min(height);
        let mut cols = vec![false; width];
        for y in y0..y1 {
            for (c, &m) in cols.iter_mut().zip(&mask[y * width..(y + 1) * width]) {
                *c |= m != 0;
            }
        }
        let mut run: Option<(usize, usize)> = None;
        for x in (0..width).filter(|&x| cols[x]) {
            run = match run {
                Some((a, b)) if x - b <= merge_px => Some((a, x + 1)),
                Some((a, b)) => {
                    rects.push(core::Rect::new(
                        a as i32,
                        y0 as i32,
                        (b - a) as i32,
                        (y1 - y0) as i32,
                    ));
                    Some((x, x + 1))
                }
                None => Some((x, x + 1)),
            };
        }
        if let Some((a, b)) = run {
            rects.push(core::Rect::new(
                a as i32,
                y0 as i32,
                (b - a) as i32,
                (y1 - y0) as i32,
            ));
        }
    }
    rects
}

/// 255 where the frame's pixels land in the reference frame, `inset_px` inside its border.
pub fn frame_footprint(
    frame_size: Size,
    ref_from_frame: &Homography,
    size: Size,
    inset_px: i32,
) -> opencv::Result<Mat> {
    let (fw, fh) = (frame_size.width as f64, frame_size.height as f64);
    let i = inset_px as f64;
    let corners = [
        (i, i),
        (fw - 1.0 - i, i),
        (fw - 1.0 - i, fh - 1.0 - i),
        (i, fh - 1.0 - i),
    ];
    let pts: Vector<Point> = corners
        .iter()
        .filter_map(|&(x, y)| ref_from_frame.apply(Vec2::new(x, y)))
        .map(|p| Point::new(p.x.round() as i32, p.y.round() as i32))
        .collect();
    let mut mask = Mat::new_size_with_default(size, core::CV_8UC1, Scalar::all(0.0))?;
    if pts.len() == 4 {
        imgproc::fill_convex_poly(&mut mask, &pts, Scalar::all(255.0), imgproc::LINE_8, 0)?;
    }
    Ok(mask)
}

fn is_valid(px: &[u8]) -> bool {
    px != [0, 0, 0]
}

fn differs(a: &[u8], b: &[u8], levels: u8) -> bool {
    a.iter().zip(b).any(|(&x, &y)| x.abs_diff(y) > levels)
}

/// Scales each sample so that its typical ratio to the samples' median is 1 (the
/// drone's exposure drifts), from a sparse grid of pixels (canvas indices).
fn normalise_gains(samples: &mut [Vec<u8>], grid: &[usize]) {
    let reference: Vec<f32> = {
        let samples = &*samples;
        in_two_halves(grid.len(), |range| {
            let mut column = Vec::with_capacity(samples.len());
            grid[range]
                .iter()
                .map(|&p| {
                    column.clear();
                    column.extend(
                        samples
                            .iter()
                            .map(|s| &s[p * 3..p * 3 + 3])
                            .filter(|q| is_valid(q))
                            .map(lum),
                    );
                    if column.is_empty() {
                        return 0.0;
                    }
                    let m = column.len() / 2;
                    *column.select_nth_unstable_by(m, f32::total_cmp).1
                })
                .collect()
        })
    };
    let normalise = |s: &mut Vec<u8>| {
        let mut ratios: Vec<f32> = grid
            .iter()
            .zip(&reference)
            .filter_map(|(&p, &r)| {
                let a = &s[p * 3..p * 3 + 3];
                (is_valid(a) && r > 40.0).then(|| lum(a) / r)
            })
            .filter(|r| *r > 0.0)
            .collect();
        let Some(gain) = median_ratio(&mut ratios) else {
            return;
        };
        if (gain - 1.0).abs() < 0.005 {
            return;
        }
        let lut: Vec<u8> = (0..256)
            .map(|v| ((v as f32 / gain).round().clamp(1.0, 255.0)) as u8)
            .collect();
        for px in s.chunks_exact_mut(3) {
            if is_valid(px) {
                for c in px {
                    *c = lut[*c as usize];
                }
            }
        }
    };
    // Each sample's gain on its own: half of them on a second thread.
    let (a, b) = samples.split_at_mut(samples.len() / 2);
    std::thread::scope(|sc| {
        sc.spawn(|| a.iter_mut().for_each(normalise));
        b.iter_mut().for_each(normalise);
    });
}

/// `f` over `0..n` cut in two halves, the first on a second thread, the results joined
/// in order: what `f(0..n)` gives, on both cores.
fn in_two_halves<T: Send>(n: usize, f: impl Fn(std::ops::Range<usize>) -> Vec<T> + Sync) -> Vec<T> {
    let half = n / 2;
    let (mut first, second) = std::thread::scope(|sc| {
        let first = sc.spawn(|| f(0..half));
        let second = f(half..n);
        (first.join().expect("a worker thread panicked"), second)
    });
    first.extend(second);
    first
}

/// The median of exposure ratios taken on a sparse grid; `None` with too few of them.
pub(super) fn median_ratio(ratios: &mut [f32]) -> Option<f32> {
    if ratios.len() < 50 {
        return None;
    }
    let m = ratios.len() / 2;
    Some(*ratios.select_nth_unstable_by(m, f32::total_cmp).1)
}

/// The sum of a BGR pixel's channels.
pub(super) fn lum(px: &[u8]) -> f32 {
    px[0] as f32 + px[1] as f32 + px[2] as f32
}

/// Per pixel, its stable states: means of runs of three consecutive samples that agree
/// (a vehicle driving by never makes one; the road does, and so does a vehicle waiting).
/// The main state is the median of the stable runs that agree with their median (the
/// plain median where no run is stable); a second state is the median of the other
/// stable runs when there are `min_runs` of them. Returns the main states (BGR) and the
/// second ones (BGR + a fourth byte, 1 where there is one).
fn stable_states(samples: &[Vec<u8>], n_px: usize, cfg: &BackgroundConfig) -> (Vec<u8>, Vec<u8>) {
    let mut main = vec![0u8; n_px * 3];
    let mut second = vec![0u8; n_px * 4];
    let stable = cfg.stable_levels;
    let near = cfg.differ_levels;
    // Both halves of the image in parallel; each thread owns its slices of both outputs.
    let half = n_px.div_ceil(2);
    let (m_a, m_b) = main.split_at_mut(half * 3);
    let (s_a, s_b) = second.split_at_mut(half * 4);
    let work = |p0: usize, main: &mut [u8], second: &mut [u8]| {
        let mut vals: Vec<[u8; 3]> = Vec::with_capacity(samples.len());
        let mut runs: Vec<[u8; 3]> = Vec::with_capacity(samples.len());
        let mut chan: Vec<u8> = Vec::with_capacity(samples.len());
        for (i, (out, alt)) in main
            .chunks_exact_mut(3)
            .zip(second.chunks_exact_mut(4))
            .enumerate()
        {
            let p = (p0 + i) * 3;
            vals.clear();
            vals.extend(
                samples
                    .iter()
                    .map(|s| [s[p], s[p + 1], s[p + 2]])
                    .filter(|q| is_valid(q)),
            );
            if vals.is_empty() {
                continue;
            }
            // A pixel that never changes (most of the scene) is its mean.
            let (mut lo, mut hi) = ([255u8; 3], [0u8; 3]);
            for v in &vals {
                for c in 0..3 {
                    lo[c] = lo[c].min(v[c]);
                    hi[c] = hi[c].max(v[c]);
                }
            }
            if (0..3).all(|c| hi[c] - lo[c] <= stable) {
                for c in 0..3 {
                    let sum: u32 = vals.iter().map(|v| v[c] as u32).sum();
                    out[c] = ((sum + vals.len() as u32 / 2) / vals.len() as u32).max(1) as u8;
                }
                continue;
            }
            runs.clear();
            for t in vals.windows(3) {
                let ok = (0..3).all(|c| {
                    let (lo, hi) = (
                        t[0][c].min(t[1][c]).min(t[2][c]),
                        t[0][c].max(t[1][c]).max(t[2][c]),
                    );
                    hi - lo <= stable
                });
                if ok {
                    runs.push([0, 1, 2].map(|c| {
                        ((t[0][c] as u16 + t[1][c] as u16 + t[2][c] as u16 + 1) / 3) as u8
                    }));
                }
            }
            let source: &[[u8; 3]] = if runs.is_empty() { &vals } else { &runs };
            let m = channel_median(source, &mut chan);
            out.copy_from_slice(&m);
            if out == [0, 0, 0] {
                out[0] = 1;
            }
            if runs.len() < cfg.min_runs {
                continue;
            }
            runs.retain(|r| differs(r, &m, near));
            if runs.len() < cfg.min_runs {
                continue;
            }
            let m2 = channel_median(&runs, &mut chan);
            alt[..3].copy_from_slice(&m2);
            if alt[..3] == [0, 0, 0] {
                alt[0] = 1;
            }
            alt[3] = 1;
        }
    };
    std::thread::scope(|sc| {
        sc.spawn(|| work(0, m_a, s_a));
        work(half, m_b, s_b);
    });
    (main, second)
}

fn channel_median(values: &[[u8; 3]], scratch: &mut Vec<u8>) -> [u8; 3] {
    [0, 1, 2].map(|c| {
        scratch.clear();
        scratch.extend(values.iter().map(|v| v[c]));
        let m = scratch.len() / 2;
        *scratch.select_nth_unstable(m).1
    })
}

/// 255 where a pixel has a second state, opened by a disk of `d` px: what is left are
/// the areas a vehicle waited on, not the edges of lane markings that the drone's
/// sub-pixel jitter makes flicker.
fn open_mask(second: &[u8], w: usize, h: usize, d: i32) -> opencv::Result<Vec<u8>> {
    let m: Vec<u8> = second.chunks_exact(4).map(|a| a[3] * 255).collect();
    let m = crate::cvmat::mat_from_slice(&m, 1, h)?;
    let out = crate::cvmat::morph(&m, imgproc::MORPH_OPEN, &crate::cvmat::disk(d)?)?;
    debug_assert_eq!(out.total(), w * h);
    Ok(out.data_bytes()?.to_vec())
}

/// The largest difference between two colours over their channels, levels.
fn max_channel_gap(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Chooses, where a pixel has two states, the second one when it is clearly closer to
/// the local road colour (the mean of the unambiguous pixels around). A waiting vehicle
/// or its shadow is not the colour of the road around it; the road is. But a main state
/// brighter than the second one and seen both before and after every sample of it was
/// there all along: a lane marking that a vehicle darker than it waited on for a while.
/// It stays. (The other way round, a dark main state seen before and after the road is
/// what a queue shows: the shadows and dark cars of one vehicle after another.)
///
/// Around what this puts back, the rim of the vehicle that waited there (its outline,
/// its shadow on a marking) is neither state closer to the road: a marking's edge or a
/// yellow centre line is as far from the asphalt as the vehicle's dark outline or its
/// shadow on them. There the second state is taken when the main one came and went in
/// the same stretch of time as the main state of a pixel put back nearby (within
/// `RIM_PX`): the same vehicle, and what the place shows without it, unless the main
/// state is the colour seen most often around (`road_mode`). Returns the pixels given
/// their second state.
#[allow(clippy::too_many_arguments)]
fn restore(
    image: &mut [u8],
    second: &[u8],
    ambiguous: &[u8],
    local: &[f32],
    road_mode: &CellColours,
    samples: &[Vec<u8>],
    cfg: &BackgroundConfig,
    height: usize,
) -> opencv::Result<usize> {
    let thin = thin_bright(image, height, cfg.marking_max_px, cfg.differ_levels)?;
    let margin = cfg.differ_levels as f32 / 2.0;
    let mut swap = vec![0u8; ambiguous.len()];
    for p in 0..ambiguous.len() {
        if ambiguous[p] == 0 || second[p * 4 + 3] == 0 {
            continue;
        }
        let r = &local[p * 3..p * 3 + 3];
        if r[0] < 0.0 {
            continue;
        }
        let dist = |v: &[u8]| max_channel_gap(&[v[0] as f32, v[1] as f32, v[2] as f32], r);
        let alt = &second[p * 4..p * 4 + 3];
        let main = &image[p * 3..p * 3 + 3];
        if ((dist(alt) < dist(main) - margin
            && !(lum(main) > lum(alt) && encloses(samples, p, main, alt, cfg.differ_levels)))
            || shadow_on_colour(main, alt))
            && !shadow_on_colour(alt, main)
        {
            swap[p] = 255;
        }
    }
    // A lane marking that a vehicle close to the road's colour waited on (from the
    // start of the recording, so no sample shows the marking before it) has two states
    // on the marking only: a thin bright main state swapped alone is the marking, and
    // stays. Inside a wide region that swaps (a vehicle that waited), thin bright
    // details (a roof's edges) swap with it when they came and went with it: a marking
    // beside a waiting vehicle, covered at other times by another one, stays.
    let side = cfg.marking_max_px;
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_RECT,
        Size::new(side, side),
        Point::new(-1, -1),
    )?;
    let swap_mat = crate::cvmat::mat_from_slice(&swap, 1, height)?;
    let solid = crate::cvmat::morph(&swap_mat, imgproc::MORPH_CLOSE, &kernel)?;
    let wide = crate::cvmat::morph(&solid, imgproc::MORPH_OPEN, &kernel)?;
    let wide = wide.data_bytes()?;
    let body: Vec<usize> = (0..swap.len())
        .filter(|&p| swap[p] != 0 && thin[p] == 0)
        .collect();
    let body = Waits::of(image, second, samples, body, cfg, height);
    let details: Vec<(usize, Option<(usize, usize)>)> = (0..swap.len())
        .filter(|&p| swap[p] != 0 && thin[p] != 0 && wide[p] != 0)
        .filter_map(|p| {
            let (alt, main) = (&second[p * 4..p * 4 + 3], &image[p * 3..p * 3 + 3]);
            let wait = waiting_stretch(samples, p, alt, main, cfg)?;
            body.one_near(p, wait).then_some((p, Some(wait)))
        })
        .collect();
    let put_back = body.with(details);
    let rim = rim_came_and_went(image, second, road_mode, samples, &put_back, cfg, height);
    for &p in put_back.pixels.iter().chain(&rim) {
        image[p * 3..p * 3 + 3].copy_from_slice(&second[p * 4..p * 4 + 3]);
    }
    Ok(put_back.pixels.len() + rim.len())
}

/// Whether `dark` is `bright` in a shadow, `bright` being a colour (a yellow centre
/// line, not grey asphalt or a white marking): darker by one ratio in every channel
/// that holds enough of the colour to tell. A vehicle waiting in a queue casts its
/// shadow on the same marking cycle after cycle, so the shadowed marking can be the
/// median; a shadow is never the empty road, and no vehicle is a marking's colour
/// darkened evenly. (On grey the same test cannot tell a white vehicle from the asphalt
/// under it.)
fn shadow_on_colour(dark: &[u8], bright: &[u8]) -> bool {
    let (lo, hi) = (
        bright.iter().copied().min().unwrap_or(0),
        bright.iter().copied().max().unwrap_or(0),
    );
    if hi - lo < SHADOW_MIN_CHROMA {
        return false;
    }
    let r = lum(dark) / lum(bright).max(1.0);
    (SHADOW_RATIO.0..=SHADOW_RATIO.1).contains(&r)
        && dark.iter().zip(bright).all(|(&d, &b)| {
            d <= b
                && (b < SHADOW_MIN_CHANNEL
                    || (d as f32 / b as f32 - r).abs() <= SHADOW_RATIO_SPREAD)
        })
}

/// What `shadow_on_colour` takes for a coloured marking (channel spread, levels), a
/// shadow's darkening (the share of the brightness left), how far one channel's share
/// may stray from the whole colour's, and the channels too dark to measure it on
/// (levels; they must only not be brighter in the shadow).
const SHADOW_MIN_CHROMA: u8 = 60;
const SHADOW_MIN_CHANNEL: u8 = 60;
const SHADOW_RATIO: (f32, f32) = (0.3, 0.75);
const SHADOW_RATIO_SPREAD: f32 = 0.12;

/// How far around a pixel put back `restore` looks for the rim of its vehicle, px.
const RIM_PX: usize = 6;

/// Pixels a repair replaced (ascending), each with the stretch of samples (first, last)
/// in which the value it replaced lasted (none when that was not one wait), looked up
/// around a pixel by binary search: a detail beside them goes with them when its value
/// lasted the same stretch, as the same vehicle's.
struct Waits {
    pixels: Vec<usize>,
    stretches: Vec<Option<(usize, usize)>>,
    width: usize,
    height: usize,
}

impl Waits {
    fn of(
        image: &[u8],
        second: &[u8],
        samples: &[Vec<u8>],
        pixels: Vec<usize>,
        cfg: &BackgroundConfig,
        height: usize,
    ) -> Waits {
        debug_assert!(pixels.is_sorted());
        let stretches = pixels
            .iter()
            .map(|&p| {
                waiting_stretch(
                    samples,
                    p,
                    &second[p * 4..p * 4 + 3],
                    &image[p * 3..p * 3 + 3],
                    cfg,
                )
            })
            .collect();
        Waits {
            pixels,
            stretches,
            width: image.len() / 3 / height.max(1),
            height,
        }
    }

    /// These and `more` (pixels not among these, with their stretches), in order.
    fn with(self, more: Vec<(usize, Option<(usize, usize)>)>) -> Waits {
        let mut all: Vec<(usize, Option<(usize, usize)>)> = self
            .pixels
            .into_iter()
            .zip(self.stretches)
            .chain(more)
            .collect();
        all.sort_unstable_by_key(|&(p, _)| p);
        let (pixels, stretches) = all.into_iter().unzip();
        Waits {
            pixels,
            stretches,
            ..self
        }
    }

    /// The pixels within `RIM_PX` of `p` (a square), in the image.
    fn window(&self, p: usize) -> impl Iterator<Item = usize> + use<> {
        let (w, h) = (self.width, self.height);
        let (x, y) = (p % w, p / w);
        let ys = y.saturating_sub(RIM_PX)..(y + RIM_PX + 1).min(h);
        let xs = x.saturating_sub(RIM_PX)..(x + RIM_PX + 1).min(w);
        ys.flat_map(move |yy| xs.clone().map(move |xx| yy * w + xx))
    }

    /// Whether one of these within `RIM_PX` of `p` waited in `(first, last)`, give or
    /// take a sample.
    fn one_near(&self, p: usize, (first, last): (usize, usize)) -> bool {
        self.window(p).any(|q| {
            self.pixels
                .binary_search(&q)
                .ok()
                .and_then(|i| self.stretches[i])
                .is_some_and(|(f, l)| f.abs_diff(first) <= 1 && l.abs_diff(last) <= 1)
        })
    }
}

/// The pixels within `RIM_PX` of `put_back` (not in it) whose main state, not of the
/// road's colour around (`road`: the colour seen most often there), came and went
/// (`came_and_went`) in the stretch of time, give or take a sample, that the main state
/// of one of those within `RIM_PX` of them lasted.
fn rim_came_and_went(
    image: &[u8],
    second: &[u8],
    road: &CellColours,
    samples: &[Vec<u8>],
    put_back: &Waits,
    cfg: &BackgroundConfig,
    height: usize,
) -> Vec<usize> {
    let n_px = image.len() / 3;
    debug_assert_eq!(put_back.height, height);
    let mut near = vec![false; n_px];
    for &p in &put_back.pixels {
        for q in put_back.window(p) {
            near[q] = second[q * 4 + 3] != 0;
        }
    }
    for &p in &put_back.pixels {
        near[p] = false;
    }
    (0..n_px)
        .filter(|&p| near[p])
        .filter(|&p| {
            let (alt, main) = (&second[p * 4..p * 4 + 3], &image[p * 3..p * 3 + 3]);
            // A main state of the road's colour is the road, whatever stood there
            // before and after it (the vehicles of a queue move up together).
            let main_f = [main[0] as f32, main[1] as f32, main[2] as f32];
            if road
                .at(p)
                .is_none_or(|r| max_channel_gap(&main_f, r) <= cfg.differ_levels as f32)
            {
                return false;
            }
            came_and_went(samples, p, alt, main, cfg).is_some_and(|s| put_back.one_near(p, s))
        })
        .collect()
}

/// The longest stretch of samples in which pixel `p` shows `inner` (within
/// `differ_levels`), its samples at most three apart and no `outer` between them, when
/// it is one vehicle's wait: at least `one_stretch` of the samples showing `inner`, and
/// at least `MIN_WAIT_SHARE` of all samples, as a waiting vehicle must be to be in the
/// median. Its first and last sample.
fn waiting_stretch(
    samples: &[Vec<u8>],
    p: usize,
    outer: &[u8],
    inner: &[u8],
    cfg: &BackgroundConfig,
) -> Option<(usize, usize)> {
    let levels = cfg.differ_levels;
    let (mut best, mut best_n) = ((0usize, 0usize), 0usize);
    let (mut start, mut n, mut prev) = (0usize, 0usize, None::<usize>);
    let (mut n_inner, mut n_valid) = (0usize, 0usize);
    for (j, s) in samples.iter().enumerate() {
        let px = &s[p * 3..p * 3 + 3];
        if !is_valid(px) {
            continue;
        }
        n_valid += 1;
        if !differs(px, outer, levels) {
            prev = None;
        } else if !differs(px, inner, levels) {
            n_inner += 1;
            if prev.is_none_or(|q| j > q + 3) {
                (start, n) = (j, 0);
            }
            n += 1;
            prev = Some(j);
            if n > best_n {
                (best, best_n) = ((start, j), n);
            }
        }
    }
    let enough = best_n > 0
        && best_n as f32 >= cfg.recur.one_stretch * n_inner as f32
        && best_n as f32 >= MIN_WAIT_SHARE * n_valid as f32;
    enough.then_some(best)
}

/// What `waiting_stretch` takes for a wait in the median: this share of the samples.
const MIN_WAIT_SHARE: f32 = 0.4;

/// Whether pixel `p` shows `inner` in one vehicle's wait (`waiting_stretch`) and `outer`
/// in at least `min_samples` samples before it and as many after it: something stood
/// there once, came and went, and `outer` is what the place shows without it. Its
/// stretch. (The time pattern alone does not say which state is the road: a queue's
/// spot shows a vehicle leaving at the start, the road, and a vehicle arriving at the
/// end. `restore` asks the same stretch of a put-back pixel nearby.)
fn came_and_went(
    samples: &[Vec<u8>],
    p: usize,
    outer: &[u8],
    inner: &[u8],
    cfg: &BackgroundConfig,
) -> Option<(usize, usize)> {
    let (first, last) = waiting_stretch(samples, p, outer, inner, cfg)?;
    let seen = |part: &[Vec<u8>]| {
        part.iter()
            .filter(|s| shows(s, p, outer, cfg.differ_levels))
            .count()
    };
    let min = cfg.recur.min_samples;
    (seen(&samples[..first]) >= min && seen(&samples[last + 1..]) >= min).then_some((first, last))
}

/// 255 where the image is a bright structure narrower than `max_px` (its white top-hat
/// over a square of that side exceeds `levels`): a lane marking. A vehicle is wider; a
/// bright vehicle and the road both have no top-hat inside them.
fn thin_bright(image: &[u8], height: usize, max_px: i32, levels: u8) -> opencv::Result<Vec<u8>> {
    let grey: Vec<u8> = image
        .chunks_exact(3)
        .map(|c| ((c[0] as u16 + c[1] as u16 + c[2] as u16) / 3) as u8)
        .collect();
    let grey = crate::cvmat::mat_from_slice(&grey, 1, height)?;
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_RECT,
        Size::new(max_px, max_px),
        Point::new(-1, -1),
    )?;
    let top = crate::cvmat::morph(&grey, imgproc::MORPH_TOPHAT, &kernel)?;
    let mut thin = Mat::default();
    imgproc::threshold(
        &top,
        &mut thin,
        levels as f64,
        255.0,
        imgproc::THRESH_BINARY,
    )?;
    // Lines only: pieces at least three times as long as the square is wide.
    let mut contours = Vector::<Vector<Point>>::new();
    imgproc::find_contours(
        &thin,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_NONE,
        Point::new(0, 0),
    )?;
    let mut lines = Mat::new_size_with_default(thin.size()?, core::CV_8UC1, Scalar::all(0.0))?;
    for (i, c) in contours.iter().enumerate() {
        let r = imgproc::min_area_rect(&c)?;
        let (long, short) = (
            r.size.width.max(r.size.height),
            r.size.width.min(r.size.height),
        );
        if long >= 3.0 * max_px as f32 && short <= max_px as f32 {
            imgproc::draw_contours(
                &mut lines,
                &contours,
                i as i32,
                Scalar::all(255.0),
                -1,
                imgproc::LINE_8,
                &core::no_array(),
                i32::MAX,
                Point::new(0, 0),
            )?;
        }
    }
    let mut out = Mat::default();
    core::bitwise_and(&thin, &lines, &mut out, &core::no_array())?;
    Ok(out.data_bytes()?.to_vec())
}

/// Whether pixel `p` shows `outer` in samples before the first and after the last sample
/// in which it shows `inner` (each within `levels`), `inner` being seen at all.
fn encloses(samples: &[Vec<u8>], p: usize, outer: &[u8], inner: &[u8], levels: u8) -> bool {
    let (Some(first), Some(last)) = (
        samples.iter().position(|s| shows(s, p, inner, levels)),
        samples.iter().rposition(|s| shows(s, p, inner, levels)),
    ) else {
        return false;
    };
    samples[..first].iter().any(|s| shows(s, p, outer, levels))
        && samples[last + 1..]
            .iter()
            .any(|s| shows(s, p, outer, levels))
}

/// Whether `sample` shows `colour` at pixel `p` (inside its frame, within `levels` in
/// every channel).
fn shows(sample: &[u8], p: usize, colour: &[u8], levels: u8) -> bool {
    let px = &sample[p * 3..p * 3 + 3];
    is_valid(px) && !differs(px, colour, levels)
}

/// Where the background is still far from the typical colour around, looks among all
/// the samples (not only stable runs) for a recurring value close to it. In a queue that
/// moves up now and then, the road under it shows only in the gaps that pass by, a
/// sample here and there, seldom three in a row; but it is the same colour each time,
/// while each vehicle that waited there shows in one stretch of samples. So the
/// background value is replaced when it came from one stretch of time (a vehicle
/// waiting) and another value, seen in several samples on separate visits, is clearly
/// closer to the road colour around. A lane marking, seen between passing vehicles all
/// along, keeps its value; so does one that a queue covered for a while, since the
/// waiting vehicle that could replace it is a single visit. A background value that no
/// sample showed is a blend of the states seen there (the per-channel median of a road
/// seen less than half the time and of vehicles that waited in turn): it is replaced by
/// the value seen most often, on separate visits, when that is close to the road's
/// colour. The colour around
/// (`local_road_mode`) is the one seen most often there over the samples, and then a
/// median over the cells around, so neither a vehicle that stood in the background nor
/// a marking or a kerb next to a lane pulls it. Returns the pixels replaced.
fn restore_recurring(
    image: &mut [u8],
    samples: &[Vec<u8>],
    typical: &CellColours,
    cfg: &BackgroundConfig,
) -> opencv::Result<usize> {
    let width = typical.w;
    let height = image.len() / 3 / width.max(1);
    // Thin bright details (a marking, a roof's edge) go only with a replaced region
    // beside them whose value lasted the same stretch of time (the vehicle they belong
    // to): a marking that a vehicle of the road's colour covered twice at the end of
    // the recording stays.
    let thin = thin_bright(image, height, cfg.marking_max_px, cfg.differ_levels)?;
    // Both halves of the image in parallel, each thread with its own slice.
    let half = (image.len() / 3).div_ceil(2);
    let (a, b) = image.split_at_mut(half * 3);
    // (pixel, the stretch of the valid samples its value lasted)
    let regions_in = |p0: usize, part: &mut [u8]| -> Vec<(usize, Option<(usize, usize)>)> {
        let mut scratch = RecurScratch::default();
        let mut replaced = Vec::new();
        for i in 0..part.len() / 3 {
            let p = p0 + i;
            if thin[p] != 0 {
                continue;
            }
            let bg = [part[i * 3], part[i * 3 + 1], part[i * 3 + 2]];
            if let Some((c, stretch)) = recurring_road(p, bg, samples, typical, cfg, &mut scratch) {
                part[i * 3..i * 3 + 3].copy_from_slice(&c);
                replaced.push((p, Some(stretch)));
            }
        }
        replaced
    };
    let replaced = std::thread::scope(|sc| {
        let first = sc.spawn(|| regions_in(0, a));
        let second = regions_in(half, b);
        let mut all = first.join().expect("background thread");
        all.extend(second);
        all
    });
    let (pixels, stretches) = replaced.into_iter().unzip();
    let regions = Waits {
        pixels,
        stretches,
        width,
        height,
    };
    let mut scratch = RecurScratch::default();
    let details: Vec<(usize, [u8; 3])> = (0..thin.len())
        .filter(|&p| thin[p] != 0)
        .filter_map(|p| {
            let bg = [image[p * 3], image[p * 3 + 1], image[p * 3 + 2]];
            let (c, stretch) = recurring_road(p, bg, samples, typical, cfg, &mut scratch)?;
            regions.one_near(p, stretch).then_some((p, c))
        })
        .collect();
    for &(p, c) in &details {
        image[p * 3..p * 3 + 3].copy_from_slice(&c);
    }
    Ok(regions.pixels.len() + details.len())
}

/// What `recurring_road` reuses from one pixel to the next.
#[derive(Default)]
struct RecurScratch {
    vals: Vec<[u8; 3]>,
    /// (sum of BGR, count, first index, last index), centre = sum / count.
    clusters: Vec<([u32; 3], usize, usize, usize)>,
    member: Vec<usize>,
}

/// `restore_recurring`'s test at pixel `p` of background value `bg`: the recurring
/// value that replaces it, and the stretch of the valid samples (first, last) in which
/// `bg`'s value lasted.
fn recurring_road(
    p: usize,
    bg: [u8; 3],
    samples: &[Vec<u8>],
    typical: &CellColours,
    cfg: &BackgroundConfig,
    scratch: &mut RecurScratch,
) -> Option<([u8; 3], (usize, usize))> {
    let RecurConfig {
        min_samples,
        min_visits,
        road_levels,
        one_stretch,
        max_stretch,
        ..
    } = cfg.recur;
    let margin = cfg.differ_levels as f32;
    let tol = cfg.stable_levels as i32;
    let dist = max_channel_gap;
    let RecurScratch {
        vals,
        clusters,
        member,
    } = scratch;
    let bg = bg.map(|v| v as f32);
    let r = typical.at(p)?;
    let d_bg = dist(&bg, r);
    if d_bg <= margin {
        return None;
    }
    vals.clear();
    vals.extend(
        samples
            .iter()
            .map(|s| [s[p * 3], s[p * 3 + 1], s[p * 3 + 2]])
            .filter(|q| is_valid(q)),
    );
    if vals.len() < 2 * min_samples {
        return None;
    }
    clusters.clear();
    member.clear();
    for (j, v) in vals.iter().enumerate() {
        let near = clusters.iter().position(|(sum, n, _, _)| {
            (0..3).all(|c| ((sum[c] / *n as u32) as i32 - v[c] as i32).abs() <= tol)
        });
        let k = match near {
            Some(k) => {
                let cl = &mut clusters[k];
                for (sum, &x) in cl.0.iter_mut().zip(v) {
                    *sum += x as u32;
                }
                cl.1 += 1;
                cl.3 = j;
                k
            }
            None => {
                clusters.push(([v[0] as u32, v[1] as u32, v[2] as u32], 1, j, j));
                clusters.len() - 1
            }
        };
        member.push(k);
    }
    let centre = |k: usize| -> [f32; 3] {
        let (sum, n, _, _) = clusters[k];
        [0, 1, 2].map(|c| sum[c] as f32 / n as f32)
    };
    // The background's own cluster: the one nearest its value.
    let own = (0..clusters.len())
        .min_by(|&a, &b| dist(&centre(a), &bg).total_cmp(&dist(&centre(b), &bg)))?;
    // Its longest stretch: members at most one sample apart.
    let n_own = clusters[own].1;
    let (mut best, mut best_start, mut best_span) = (0usize, 0usize, 0usize);
    let (mut run, mut start, mut prev) = (0usize, 0usize, None::<usize>);
    for (j, _) in member.iter().enumerate().filter(|&(_, &m)| m == own) {
        if prev.is_none_or(|q| j > q + 2) {
            (run, start) = (0, j);
        }
        run += 1;
        prev = Some(j);
        if run > best {
            (best, best_start, best_span) = (run, start, j - start + 1);
        }
    }
    // Seen from the first samples to the last ones, it was there all along. Seen
    // again after its stretch (a vehicle of its colour driving by, or a marking the
    // shadows of passing vehicles cross), the road must show in one more visit.
    let (_, _, first, last) = clusters[own];
    let all_along = first <= 1 && last + 2 >= vals.len();
    let dense = n_own as f32 >= one_stretch * (last - first + 1) as f32;
    let need_visits = if dense { min_visits } else { min_visits + 1 };
    // A value no sample showed is a blend of several states (the per-channel median
    // of a road seen less than half the time and of vehicles that waited there in
    // turn): never the background.
    let blend = dist(&centre(own), &bg) > tol as f32;
    if !blend
        && (all_along
            || (best as f32) < one_stretch * n_own as f32
            || best_span as f32 > max_stretch * vals.len() as f32)
    {
        return None; // not one stretch of time: what the scene shows between vehicles
    }
    let need_visits = if blend { min_visits } else { need_visits };
    // Visits of each cluster: stretches of its members with other values between.
    let visits = |k: usize| -> usize {
        let mut n = 0;
        let mut prev: Option<usize> = None;
        for (i, &m) in member.iter().enumerate() {
            if m == k {
                if prev.is_none_or(|q| i > q + 1) {
                    n += 1;
                }
                prev = Some(i);
            }
        }
        n
    };
    let road = (0..clusters.len())
        .filter(|&k| {
            let most_seen = (0..clusters.len()).all(|j| clusters[j].1 <= clusters[k].1);
            (if blend { most_seen } else { k != own })
                && clusters[k].1 >= min_samples
                && visits(k) >= need_visits
        })
        .min_by(|&a, &b| dist(&centre(a), r).total_cmp(&dist(&centre(b), r)));
    let c = centre(road?);
    let d = dist(&c, r);
    (d <= road_levels && d < d_bg - margin).then(|| {
        (
            c.map(|v| v.round().clamp(1.0, 255.0) as u8),
            (best_start, best_start + best_span - 1),
        )
    })
}

/// The side of the cells that typical colours are taken over, px.
const CELL: usize = 16;

/// The typical colour around each pixel of the pixels not `excluded`: per cell of `CELL`
/// px the channel medians (of `min_px` pixels or more), then the medians of those over
/// the cells within about `window` px. Medians, not means: the
/// lane markings, kerbs and stains next to a lane are a minority of any neighbourhood
/// and do not pull the road's colour towards theirs.
fn local_median(
    image: &[u8],
    excluded: &[u8],
    w: usize,
    h: usize,
    window: i32,
    min_px: usize,
) -> CellColours {
    let (cw, ch) = (w.div_ceil(CELL), h.div_ceil(CELL));
    // Rows of cells in two halves, one per core.
    let cells: Vec<Option<[u8; 3]>> = in_two_halves(ch, |rows| {
        let mut cells = Vec::with_capacity(rows.len() * cw);
        let mut chan: Vec<u8> = Vec::with_capacity(CELL * CELL);
        let mut vals: Vec<[u8; 3]> = Vec::with_capacity(CELL * CELL);
        for cy in rows {
            for cx in 0..cw {
                vals.clear();
                for y in cy * CELL..((cy + 1) * CELL).min(h) {
                    for x in cx * CELL..((cx + 1) * CELL).min(w) {
                        let p = y * w + x;
                        let px = &image[p * 3..p * 3 + 3];
                        if excluded[p] == 0 && is_valid(px) {
                            vals.push([px[0], px[1], px[2]]);
                        }
                    }
                }
                cells.push((vals.len() >= min_px).then(|| channel_median(&vals, &mut chan)));
            }
        }
        cells
    });
    spread_cells(&cells, w, h, window, 1)
}

/// The cells of a road colour by `local_road_mode` must have this many cells with a
/// colour around them: the colour seen most often is the road's where the traffic drove
/// over a wide area, not where the only pixels that ever changed are those a vehicle
/// waited on.
const MODE_MIN_CELLS: usize = 9;

/// The typical road colour around each pixel from the samples themselves: per cell of
/// `CELL` px, over the pixels not `excluded` in every sample, the colours of the most
/// common brightness (the road: it shows in every gap between vehicles, in one colour,
/// while the vehicles that pass or wait there each have their own), at least `min_px`
/// of them; then the medians of those over the cells within about `window` px (of
/// `MODE_MIN_CELLS` at least). A cell
/// a vehicle waited on for most of the recording still gives the road, where the
/// background image there may not.
fn local_road_mode(
    samples: &[Vec<u8>],
    excluded: &[u8],
    w: usize,
    h: usize,
    window: i32,
    min_px: usize,
) -> CellColours {
    // Brightness (sum of the channels) in bins of 12 levels.
    const BIN: usize = 12;
    const BINS: usize = 3 * 256 / BIN;
    let (cw, ch) = (w.div_ceil(CELL), h.div_ceil(CELL));
    // Rows of cells in two halves, one per core.
    let cells: Vec<Option<[u8; 3]>> = in_two_halves(ch, |rows| {
        let mut cells = Vec::with_capacity(rows.len() * cw);
        let mut hist = [0usize; BINS];
        let mut chan: Vec<u8> = Vec::new();
        let mut vals: Vec<[u8; 3]> = Vec::new();
        for cy in rows {
            for cx in 0..cw {
                let pixels = || {
                    (cy * CELL..((cy + 1) * CELL).min(h))
                        .flat_map(move |y| {
                            (cx * CELL..((cx + 1) * CELL).min(w)).map(move |x| y * w + x)
                        })
                        .filter(|&p| excluded[p] == 0)
                };
                hist.fill(0);
                for p in pixels() {
                    for s in samples {
                        let px = &s[p * 3..p * 3 + 3];
                        if is_valid(px) {
                            hist[lum(px) as usize / BIN] += 1;
                        }
                    }
                }
                // The peak of the histogram summed over three neighbouring bins.
                let peak = (1..BINS - 1)
                    .max_by_key(|&b| hist[b - 1] + hist[b] + hist[b + 1])
                    .unwrap_or(1);
                vals.clear();
                for p in pixels() {
                    for s in samples {
                        let px = &s[p * 3..p * 3 + 3];
                        if is_valid(px) && (lum(px) as usize / BIN).abs_diff(peak) <= 1 {
                            vals.push([px[0], px[1], px[2]]);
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

/// A colour per cell of `CELL` px (BGR), unknown where `None`: the typical colours
/// around, kept per cell rather than per pixel (on a 4K canvas a colour per pixel is
/// 100 MB).
#[derive(Debug, Clone)]
struct CellColours {
    /// The canvas's width, px, and the grid's width, cells.
    w: usize,
    cw: usize,
    cells: Vec<Option<[f32; 3]>>,
}

impl CellColours {
    /// The colour at pixel `p` (`y × w + x`).
    fn at(&self, p: usize) -> Option<&[f32; 3]> {
        let (x, y) = (p % self.w, p / self.w);
        self.cells[(y / CELL) * self.cw + x / CELL].as_ref()
    }

    /// One colour everywhere on a `w` × `h` canvas.
    #[cfg(test)]
    fn uniform(w: usize, h: usize, c: [f32; 3]) -> CellColours {
        let cw = w.div_ceil(CELL);
        CellColours {
            w,
            cw,
            cells: vec![Some(c); cw * h.div_ceil(CELL)],
        }
    }

    /// Per pixel (BGR), 0 where unknown.
    fn to_pixels(&self, h: usize) -> Vec<u8> {
        let mut out = vec![0u8; self.w * h * 3];
        for (p, px) in out.chunks_exact_mut(3).enumerate() {
            if let Some(c) = self.at(p) {
                for i in 0..3 {
                    px[i] = c[i].round().clamp(1.0, 255.0) as u8;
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
    let (cw, ch) = (w.div_ceil(CELL), h.div_ceil(CELL));
    let mut chan: Vec<u8> = Vec::new();
    let mut vals: Vec<[u8; 3]> = Vec::new();
    let k = ((window as usize).div_ceil(CELL) / 2).max(1) as isize;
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

/// The mean colour of the pixels without a second value in a `window` square around each
/// pixel (normalised box filter); -1 where there is none.
fn local_mean(
    image: &[u8],
    has_alt: &[u8],
    w: usize,
    h: usize,
    window: i32,
) -> opencv::Result<Vec<f32>> {
    let mut weighted = vec![0f32; w * h * 3];
    let mut weight = vec![0f32; w * h];
    for p in 0..w * h {
        let px = &image[p * 3..p * 3 + 3];
        if has_alt[p] == 0 && is_valid(px) {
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
    let mut out = vec![-1f32; w * h * 3];
    for p in 0..w * h {
        if n[p] > 0.5 {
            for c in 0..3 {
                out[p * 3 + c] = sum[p * 3 + c] / n[p];
            }
        }
    }
    Ok(out)
}

/// Per pixel: samples differing from the background, and valid samples.
fn counts(samples: &[Vec<u8>], image: &[u8], levels: u8) -> (Vec<u16>, Vec<u16>) {
    let n_px = image.len() / 3;
    let (mut fg, mut valid) = (vec![0u16; n_px], vec![0u16; n_px]);
    // Two halves of the pixels on two threads.
    let half = n_px.div_ceil(2);
    let count = |p0: usize, fg: &mut [u16], valid: &mut [u16]| {
        let image = &image[p0 * 3..(p0 + fg.len()) * 3];
        for s in samples {
            let s = &s[p0 * 3..(p0 + fg.len()) * 3];
            for (i, (q, b)) in s.chunks_exact(3).zip(image.chunks_exact(3)).enumerate() {
                if is_valid(q) {
                    valid[i] += 1;
                    if differs(q, b, levels) {
                        fg[i] += 1;
                    }
                }
            }
        }
    };
    let ((fg_a, fg_b), (valid_a, valid_b)) = (fg.split_at_mut(half), valid.split_at_mut(half));
    std::thread::scope(|sc| {
        sc.spawn(|| count(0, fg_a, valid_a));
        count(half, fg_b, valid_b);
    });
    (fg, valid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use urbanflow::rng::SimRng;

    const W: usize = 60;
    const H: usize = 40;

    /// A 160x90 frame of noise (levels from `min`), the drone's drift into a larger
    /// canvas (shifted, turned a little, a slight tilt) and that canvas's size.
    fn drifted_frame(seed: u64, min: f64) -> (Mat, Homography, Size) {
        let mut rng = SimRng::new(seed);
        let pixels: Vec<u8> = (0..160 * 90 * 3)
            .map(|_| rng.gauss(120.0, 50.0).clamp(min, 255.0) as u8)
            .collect();
        let frame = crate::cvmat::mat_from_slice(&pixels, 3, 90).unwrap();
        let h = Homography(nalgebra::Matrix3::new(
            0.995, -0.03, 17.3, 0.028, 1.002, 9.6, 2e-5, -1e-5, 1.0,
        ));
        (frame, h, Size::new(200, 120))
    }

    #[test]
    fn in_two_halves_gives_what_one_pass_gives_in_order() {
        let f = |r: std::ops::Range<usize>| r.map(|i| i * i).collect::<Vec<_>>();
        for n in [0, 1, 2, 7, 100] {
            assert_eq!(in_two_halves(n, f), f(0..n), "n = {n}");
        }
    }

    #[test]
    fn a_frame_warped_within_its_footprint_is_the_whole_warp() {
        let (frame, h, size) = drifted_frame(5, 0.0);
        let (fw, fh) = (160usize, 90usize);
        let ours = warp_to_reference(&frame, &h, size).unwrap();
        let mut whole = Mat::default();
        imgproc::warp_perspective(
            &frame,
            &mut whole,
            &crate::cvmat::mat_from_homography(&h).unwrap(),
            size,
            imgproc::INTER_LINEAR,
            core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .unwrap();
        let (a, b) = (ours.data_bytes().unwrap(), whole.data_bytes().unwrap());
        let worst = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
        assert!(worst <= 1, "differs by {worst} levels");
        assert!(a.iter().filter(|&&x| x != 0).count() > fw * fh * 3 * 9 / 10);
        // A frame mapped off the canvas leaves it black.
        let away = Homography::translation(500.0, 0.0).compose(&h);
        let none = warp_to_reference(&frame, &away, size).unwrap();
        assert!(none.data_bytes().unwrap().iter().all(|&x| x == 0));
    }

    #[test]
    fn a_frame_warped_within_a_region_is_the_whole_warp_there_and_black_elsewhere() {
        let (frame, h, size) = drifted_frame(9, 30.0);
        // A road: a band across and a diagonal arm.
        let (w, ht) = (size.width as usize, size.height as usize);
        let mut road = vec![0u8; w * ht];
        for y in 0..ht {
            for x in 0..w {
                if (50..70).contains(&y) || (x as i64 - y as i64 - 40).abs() < 8 {
                    road[y * w + x] = 255;
                }
            }
        }
        let region = mask_cover(&road, w, 16, 32);
        // The cover holds every road pixel and far less than the canvas.
        let covered = |x: usize, y: usize| {
            region
                .iter()
                .any(|r| r.contains(Point::new(x as i32, y as i32)))
        };
        assert!((0..w * ht).all(|p| road[p] == 0 || covered(p % w, p / w)));
        let area: i32 = region.iter().map(|r| r.area()).sum();
        assert!(area < (w * ht) as i32 * 3 / 4, "cover of {area} px");
        let whole = warp_to_reference(&frame, &h, size).unwrap();
        let part = warp_to_reference_within(&frame, &h, size, Some(&region)).unwrap();
        let (a, b) = (whole.data_bytes().unwrap(), part.data_bytes().unwrap());
        for p in 0..w * ht {
            let (x, y) = (p % w, p / w);
            if covered(x, y) {
                for c in 0..3 {
                    assert!(a[p * 3 + c].abs_diff(b[p * 3 + c]) <= 1, "at ({x}, {y})");
                }
            } else {
                assert_eq!(&b[p * 3..p * 3 + 3], &[0, 0, 0], "at ({x}, {y})");
            }
        }
        assert!(b.iter().filter(|&&x| x != 0).count() > 3 * area as usize / 2);
    }

    #[test]
    fn a_mask_is_covered_by_the_runs_of_its_bands_joined_across_small_gaps() {
        let (w, h) = (100usize, 20usize);
        let mut mask = vec![0u8; w * h];
        // Band 0 (rows 0..10): columns 10..20 and 25..30 (joined: 5 apart), 80..90.
        for y in 2..5 {
            for x in (10..20).chain(25..30).chain(80..90) {
                mask[y * w + x] = 1;
            }
        }
        // Band 1 (rows 10..20): one pixel.
        mask[15 * w + 50] = 1;
        let rects = mask_cover(&mask, w, 10, 8);
        assert_eq!(
            rects,
            vec![
                core::Rect::new(10, 0, 20, 10),
                core::Rect::new(80, 0, 10, 10),
                core::Rect::new(50, 10, 1, 10),
            ]
        );
        assert!(mask_cover(&vec![0u8; w * h], w, 10, 8).is_empty());
    }

    /// A textured grey road, with a lane line.
    fn road(rng: &mut SimRng) -> Vec<u8> {
        let mut img = vec![0u8; W * H * 3];
        for y in 0..H {
            for x in 0..W {
                let v = if y == 20 {
                    220.0
                } else {
                    88.0 + rng.gauss(0.0, 3.0)
                };
                img[(y * W + x) * 3..(y * W + x) * 3 + 3].fill(v.clamp(1.0, 255.0) as u8);
            }
        }
        img
    }

    fn paint(img: &mut [u8], x0: usize, y0: usize, x1: usize, y1: usize, c: [u8; 3]) {
        for y in y0..y1 {
            for x in x0..x1 {
                img[(y * W + x) * 3..(y * W + x) * 3 + 3].copy_from_slice(&c);
            }
        }
    }

    /// Pixels of the rectangle `xs` × `ys` where `image` is not `empty` (12 levels).
    fn wrong_in(
        image: &[u8],
        empty: &[u8],
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
    ) -> usize {
        ys.flat_map(|y| xs.clone().map(move |x| y * W + x))
            .filter(|&p| differs(&image[p * 3..p * 3 + 3], &empty[p * 3..p * 3 + 3], 12))
            .count()
    }

    /// Per pixel, the channel medians of the samples.
    fn per_channel_medians(samples: &[Vec<u8>]) -> Vec<u8> {
        let mut out = vec![0u8; W * H * 3];
        let mut chan = Vec::new();
        for p in 0..W * H {
            let v: Vec<[u8; 3]> = samples
                .iter()
                .map(|s| [s[p * 3], s[p * 3 + 1], s[p * 3 + 2]])
                .collect();
            out[p * 3..p * 3 + 3].copy_from_slice(&channel_median(&v, &mut chan));
        }
        out
    }

    /// The empty road of `seed` and `n` noisy samples of it, sample `k` painted by
    /// `paint_k(k, pixels)`.
    fn samples_of(
        n: usize,
        seed: u64,
        paint_k: impl Fn(usize, &mut [u8]),
    ) -> (Vec<u8>, Vec<Vec<u8>>) {
        let mut rng = SimRng::new(seed);
        let empty = road(&mut rng);
        let samples = (0..n)
            .map(|k| {
                let mut f = empty.clone();
                paint_k(k, &mut f);
                noisy(&f, &mut rng, 1.0)
            })
            .collect();
        (empty, samples)
    }

    /// As `samples_of`, on the road with `scene` painted on it (what never changes).
    fn samples_on(
        n: usize,
        seed: u64,
        scene: impl Fn(&mut [u8]),
        paint_k: impl Fn(usize, &mut [u8]),
    ) -> (Vec<u8>, Vec<Vec<u8>>) {
        let (mut empty, samples) = samples_of(n, seed, |k, f| {
            scene(f);
            paint_k(k, f);
        });
        scene(&mut empty);
        (empty, samples)
    }

    /// The background of `samples` with the default tuning.
    fn background_of(samples: Vec<Vec<u8>>) -> Background {
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for s in samples {
            b.add_reference_pixels(s);
        }
        b.build().unwrap()
    }

    fn noisy(img: &[u8], rng: &mut SimRng, gain: f64) -> Vec<u8> {
        img.iter()
            .map(|&v| match v {
                0 => 0, // outside the frame stays outside
                _ => (v as f64 * gain + rng.gauss(0.0, 2.0)).clamp(1.0, 255.0) as u8,
            })
            .collect()
    }

    #[test]
    fn a_vehicle_waiting_most_of_the_recording_is_not_background() {
        let mut rng = SimRng::new(5);
        let empty = road(&mut rng);
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for k in 0..40 {
            let mut f = empty.clone();
            // Waits over the lane line for 32 of 40 samples (80%).
            if k >= 8 {
                paint(&mut f, 10, 15, 30, 25, [200, 40, 40]);
                paint(&mut f, 12, 25, 32, 27, [44, 44, 45]); // its shadow
            }
            // A vehicle driving through.
            let x = (k * 3) % (W - 8);
            paint(&mut f, x, 2, x + 8, 7, [30, 200, 220]);
            let gain = 1.0 + 0.05 * ((k as f64) * 0.7).sin();
            b.add_reference_pixels(noisy(&f, &mut rng, gain));
        }
        let bg = b.build().unwrap();
        assert!(bg.pixels_restored >= 200, "{}", bg.pixels_restored);
        let wrong = (0..W * H)
            .filter(|&p| differs(&bg.image[p * 3..p * 3 + 3], &empty[p * 3..p * 3 + 3], 12))
            .count();
        // The opening that keeps lane-marking edges out trims corners and overhangs of
        // what the vehicle covered (240 px with its shadow); its body is road again.
        assert!(wrong < 60, "{wrong} px of the background are not road");
        for y in (18..23).filter(|&y| y != 20) {
            // (the lane line under it keeps the vehicle's colour: neither is road-coloured)
            for x in 13..27 {
                let p = y * W + x;
                assert!(!differs(
                    &bg.image[p * 3..p * 3 + 3],
                    &empty[p * 3..p * 3 + 3],
                    12
                ));
            }
        }
        // The waiting vehicle counts as foreground in the samples where it was there.
        let p = 18 * W + 20;
        assert_eq!(bg.valid_counts[p], 40);
        assert!(bg.foreground_counts[p] >= 30, "{}", bg.foreground_counts[p]);
    }

    #[test]
    fn a_second_look_without_the_vehicles_found_puts_the_road_back_under_them() {
        // Two white vans wait on one spot in turn: the road shows there in 4 of 40
        // samples, and a car stands at another spot in all of them.
        let stands = |k: usize| (2..20).contains(&k) || (21..39).contains(&k);
        let (empty, samples) = samples_of(40, 9, |k, f| {
            if stands(k) {
                paint(f, 10, 4, 30, 12, [235, 235, 235]);
            }
            paint(f, 40, 26, 52, 32, [40, 40, 160]);
        });
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for s in samples {
            b.add_reference_pixels(s);
        }
        let (first, kept) = b.build_keeping(Canvas::reference(W, H), true).unwrap();
        let kept = kept.unwrap();
        assert_eq!(kept.frames, (0..40).collect::<Vec<u32>>());
        let vans = |bg: &Background| wrong_in(&bg.image, &empty, 10..30, 4..12);
        assert!(vans(&first) > 100, "the first background holds the vans");
        let rect = |x0: f64, y0: f64, x1: f64, y1: f64| {
            vec![
                Vec2::new(x0, y0),
                Vec2::new(x1, y0),
                Vec2::new(x1, y1),
                Vec2::new(x0, y1),
            ]
        };
        let second = kept
            .rebuild(
                &|f| {
                    let mut v = vec![rect(39.0, 25.0, 52.0, 32.0)];
                    if stands(f as usize) {
                        v.push(rect(9.0, 3.0, 30.0, 12.0));
                    }
                    v
                },
                &first,
                // Four samples are enough here.
                &RebuildConfig {
                    sure_seen: 3,
                    ..RebuildConfig::default()
                },
            )
            .unwrap();
        assert_eq!(vans(&second), 0);
        // Where no sample is left, the first background's pixel stays, as do the counts.
        for p in (26..32).flat_map(|y| (40..52).map(move |x| y * W + x)) {
            assert_eq!(
                second.image[p * 3..p * 3 + 3],
                first.image[p * 3..p * 3 + 3]
            );
        }
        assert_eq!(second.valid_counts, first.valid_counts);
        assert_eq!(second.foreground_counts, first.foreground_counts);
    }

    #[test]
    fn the_rim_of_a_vehicle_that_came_and_went_is_the_road_too() {
        // A white truck waits 24 of 40 samples in the middle of the recording; its
        // shadow falls on a yellow centre line beside it. The shadowed line is closer to
        // the asphalt's grey than the line is, so only when it goes with the truck's
        // stretch of time is the line put back.
        let yellow = [40, 165, 195];
        let shade = |c: [u8; 3]| c.map(|v| (v as f32 * 0.45) as u8);
        let on_road = |f: &mut [u8]| paint(f, 40, 0, 44, H, yellow);
        let (empty, samples) = samples_on(40, 12, on_road, |k, f| {
            if (8..32).contains(&k) {
                paint(f, 18, 6, 38, 34, [228, 230, 232]);
                paint(f, 38, 8, 48, 36, shade([88, 88, 88]));
                paint(f, 40, 8, 44, 36, shade(yellow));
            }
        });
        let bg = background_of(samples);
        // The truck's body and its shadow on the asphalt are road again...
        let body = wrong_in(&bg.image, &empty, 20..36, 8..32);
        assert!(body <= 8, "{body} of 384 px under the truck are not road");
        // ...and the yellow line under its shadow is yellow.
        let line = wrong_in(&bg.image, &empty, 40..44, 10..34);
        assert!(
            line <= 4,
            "{line} of 96 px of the shadowed line are not the line"
        );
    }

    #[test]
    fn what_stood_before_and_after_the_road_in_a_tree_shadow_stays_out() {
        // A spot in a tree's shadow where a white car stands for the first 6 samples and
        // another for the last 6: the shadowed asphalt came and went just as a waiting
        // vehicle does, but nothing put back around it waited in that stretch of time.
        let tree_shadow = |f: &mut [u8]| paint(f, 10, 4, 50, 36, [40, 42, 44]);
        let (empty, samples) = samples_on(40, 13, tree_shadow, |k, f| {
            if !(6..34).contains(&k) {
                paint(f, 20, 10, 40, 20, [226, 228, 230]);
            }
        });
        let bg = background_of(samples);
        let wrong = wrong_in(&bg.image, &empty, 20..40, 10..20);
        assert!(
            wrong <= 4,
            "{wrong} of 200 px of the shadowed spot are not the road"
        );
    }

    #[test]
    fn a_marking_a_car_covered_from_the_start_stays_a_marking() {
        // A light grey car, nearer the asphalt's colour than the line's, stands on the
        // lane line from the first sample to the 14th of 40, then leaves. On the line the
        // car is a second state closer to the road's colour than the line, as the road is
        // under a white vehicle that waited from the start; but what would swap is the
        // line alone, one pixel wide.
        let (empty, samples) = samples_of(40, 4, |k, f| {
            if k < 14 {
                paint(f, 10, 12, 34, 29, [114, 116, 118]);
            }
        });
        let bg = background_of(samples);
        for x in 12..32 {
            let p = 20 * W + x;
            let px = &bg.image[p * 3..p * 3 + 3];
            assert!(!differs(px, &empty[p * 3..p * 3 + 3], 12), "x {x}: {px:?}");
        }
    }

    #[test]
    fn a_marking_a_darker_vehicle_waited_on_for_a_while_stays_a_marking() {
        let mut rng = SimRng::new(9);
        let empty = road(&mut rng);
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for k in 0..40 {
            let mut f = empty.clone();
            // A dark grey car waits on the lane line for 8 samples in the middle.
            if (20..28).contains(&k) {
                paint(&mut f, 10, 15, 30, 25, [58, 60, 63]);
            }
            b.add_reference_pixels(noisy(&f, &mut rng, 1.0));
        }
        let bg = b.build().unwrap();
        for x in 13..27 {
            let p = 20 * W + x;
            let px = &bg.image[p * 3..p * 3 + 3];
            assert!(!differs(px, &empty[p * 3..p * 3 + 3], 12), "x {x}: {px:?}");
        }
    }

    #[test]
    fn a_marking_beside_a_vehicle_that_waited_keeps_what_covered_it_later_out() {
        // A dark van waits below the lane line (row 20) for most of the recording, so
        // the region beside the line is put back to the road; later a dark car stops
        // on the line twice (samples 30-33 and 37-39, the line seen between): the line's
        // own second state is that car, nearer the asphalt than the line, and the line
        // borders the van's wide region. It did not come and go with the van: it stays.
        let (empty, samples) = samples_of(40, 13, |k, f| {
            if (6..36).contains(&k) {
                paint(f, 10, 21, 40, 30, [40, 42, 45]);
            }
            if (30..34).contains(&k) || k >= 37 {
                paint(f, 16, 15, 30, 21, [60, 62, 64]);
            }
        });
        let bg = background_of(samples);
        let under_van = wrong_in(&bg.image, &empty, 12..38, 22..29);
        assert!(
            under_van <= 8,
            "{under_van} of 182 px under the van are not road"
        );
        let line = wrong_in(&bg.image, &empty, 16..30, 20..21);
        assert!(line <= 1, "{line} of 14 px of the line are not the line");
    }

    #[test]
    fn a_yellow_line_shadowed_by_queues_most_of_the_time_is_yellow() {
        // A queue's vehicles shade a yellow centre line (rows 18-22) and the asphalt
        // beside it in the first 15 and the last 10 of 40 samples: the shadowed line
        // is the median, nearer the asphalt's colour than the line, and the line shows
        // neither before nor after every shadow. A shadow is no marking's colour.
        let yellow = [40, 150, 180];
        let line = |f: &mut [u8]| paint(f, 0, 18, W, 23, yellow);
        let (empty, samples) = samples_on(40, 15, line, |k, f| {
            if !(15..30).contains(&k) {
                for y in 10..30 {
                    for x in 14..46 {
                        let px = &mut f[(y * W + x) * 3..(y * W + x) * 3 + 3];
                        px.iter_mut().for_each(|v| *v = (*v as f32 * 0.48) as u8);
                    }
                }
            }
        });
        let bg = background_of(samples);
        let wrong = wrong_in(&bg.image, &empty, 16..44, 18..23);
        assert!(wrong <= 6, "{wrong} of 140 px of the line are not yellow");
        let asphalt = wrong_in(&bg.image, &empty, 16..44, 11..17);
        assert!(
            asphalt <= 8,
            "{asphalt} of 168 px of the asphalt are not asphalt"
        );
    }

    #[test]
    fn a_shadow_on_a_colour_is_told_from_a_vehicle() {
        let yellow = [40, 150, 180];
        let shade = |c: [u8; 3], r: f32| c.map(|v| (v as f32 * r) as u8);
        assert!(shadow_on_colour(&shade(yellow, 0.5), &yellow));
        assert!(!shadow_on_colour(&yellow, &shade(yellow, 0.5)));
        // Grey says nothing: a white car over asphalt is asphalt "in a shadow" too.
        assert!(!shadow_on_colour(&[88, 88, 88], &[200, 200, 200]));
        // A dark car on the line is no even darkening of it.
        assert!(!shadow_on_colour(&[70, 40, 30], &yellow));
        assert!(!shadow_on_colour(&[60, 62, 64], &yellow));
        // Nor is the asphalt beside a yellow taxi.
        assert!(!shadow_on_colour(&[80, 80, 80], &[30, 200, 230]));
    }

    #[test]
    fn the_road_between_two_dark_vehicles_waiting_in_turn_is_the_background() {
        let mut rng = SimRng::new(10);
        let empty = road(&mut rng);
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for k in 0..40 {
            let mut f = empty.clone();
            // Two black cars wait there in turn; the road shows for 7 samples between.
            if !(16..23).contains(&k) {
                paint(&mut f, 10, 5, 30, 13, [30, 31, 33]);
            }
            b.add_reference_pixels(noisy(&f, &mut rng, 1.0));
        }
        let bg = b.build().unwrap();
        let wrong = wrong_in(&bg.image, &empty, 12..28, 6..12);
        assert!(wrong <= 4, "{wrong} of 96 px under the cars are not road");
    }

    #[test]
    fn the_typical_road_colour_comes_from_where_traffic_drove() {
        let mut rng = SimRng::new(11);
        let mut empty = road(&mut rng);
        // Grass over most of the picture (never changes); the road below it.
        paint(&mut empty, 0, 0, W, 26, [60, 140, 70]);
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for k in 0..30 {
            let mut f = empty.clone();
            let x = (k * 7) % (W - 10);
            paint(&mut f, x, 29, x + 10, 35, passing(k));
            b.add_reference_pixels(noisy(&f, &mut rng, 1.0));
        }
        let bg = b.build().unwrap();
        let p = (32 * W + 30) * 3;
        let t = &bg.road_typical[p..p + 3];
        assert!(!differs(t, &[88, 88, 88], 10), "typical road colour {t:?}");
    }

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
        let by_image = local_median(&medians, &nothing, W, H, 113, 16);
        let grey = by_image.at(p).unwrap();
        assert!(grey[0] > 110.0, "the medians hold the grey van: {grey:?}");
        let mode = local_road_mode(&samples, &nothing, W, H, 113, 16);
        let road = mode.at(p).unwrap();
        assert!(
            road.iter().all(|&c| (c - 88.0).abs() <= 6.0),
            "road colour {road:?}"
        );
        // Pixels left out (never driven) give nothing.
        let all = vec![255u8; W * H];
        let none = local_road_mode(&samples, &all, W, H, 113, 16);
        assert!(none.cells.iter().all(Option::is_none));
    }

    #[test]
    fn a_blend_of_the_states_seen_where_vehicles_waited_in_turn_is_replaced_by_the_road() {
        // `restore_recurring` alone: a yellow car waits (samples 0..8), the road shows
        // between passing vehicles (8..27), a grey van waits (27..40). The road is seen
        // most, but less than half the time: the per-channel median takes blue from
        // the road and green and red from the van, a colour no sample showed.
        let (empty, samples) = samples_of(40, 14, |k, f| match k {
            0..8 => paint(f, 10, 5, 30, 13, [40, 200, 230]),
            27.. => paint(f, 10, 5, 30, 13, [120, 118, 130]),
            _ if k % 5 == 0 => paint(f, 10, 5, 30, 13, passing(k)),
            _ => {}
        });
        let mut image = per_channel_medians(&samples);
        let p = (9 * W + 20) * 3;
        assert!(
            image[p] < 100 && image[p + 1] > 110,
            "a blend: {:?}",
            &image[p..p + 3]
        );
        let typical = CellColours::uniform(W, H, [88.0; 3]);
        restore_recurring(&mut image, &samples, &typical, &BackgroundConfig::default()).unwrap();
        let wrong = wrong_in(&image, &empty, 10..30, 5..13);
        assert!(
            wrong <= 8,
            "{wrong} of 160 px where they waited are not road"
        );
    }

    #[test]
    fn a_waiting_vehicle_is_replaced_though_one_of_its_colour_drives_by_later() {
        // `restore_recurring` alone: a white van waits (samples 0..20), the road shows
        // between the vehicles of the queue moving up, and a white car drives by once.
        let mut rng = SimRng::new(12);
        let empty = road(&mut rng);
        let typical = CellColours::uniform(W, H, [88.0; 3]);
        let cfg = BackgroundConfig::default();
        let van = [236, 238, 240];
        let samples: Vec<Vec<u8>> = (0..40)
            .map(|k| {
                let mut f = empty.clone();
                match k {
                    0..20 | 33 => paint(&mut f, 10, 5, 30, 13, van),
                    _ if k % 3 != 0 => paint(&mut f, 10, 5, 30, 13, passing(k)),
                    _ => {}
                }
                noisy(&f, &mut rng, 1.0)
            })
            .collect();
        let mut image = empty.clone();
        paint(&mut image, 10, 5, 30, 13, van);
        restore_recurring(&mut image, &samples, &typical, &cfg).unwrap();
        let wrong = wrong_in(&image, &empty, 10..30, 5..13);
        assert!(wrong <= 8, "{wrong} of 160 px under the van are not road");
    }

    /// A colour that differs from sample to sample: what traffic driving by shows.
    fn passing(k: usize) -> [u8; 3] {
        [
            (40 + 53 * k % 200) as u8,
            (230 - 37 * k % 190) as u8,
            (60 + 71 * k % 180) as u8,
        ]
    }

    #[test]
    fn the_road_seen_only_between_queued_vehicles_is_the_background() {
        let mut rng = SimRng::new(7);
        let empty = road(&mut rng);
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for k in 0..40 {
            let mut f = empty.clone();
            match k {
                // One vehicle waits, the queue creeps on (the road shows in single
                // samples between the vehicles rolling by), the next one waits.
                0..15 => paint(&mut f, 10, 5, 30, 13, [236, 238, 240]),
                15..25 if k % 3 != 1 => paint(&mut f, 10, 5, 30, 13, passing(k)),
                15..25 => {}
                _ => paint(&mut f, 10, 5, 30, 13, [40, 40, 160]),
            }
            b.add_reference_pixels(noisy(&f, &mut rng, 1.0));
        }
        let bg = b.build().unwrap();
        let wrong = wrong_in(&bg.image, &empty, 10..30, 5..13);
        assert!(wrong <= 8, "{wrong} of 160 px under the queue are not road");
    }

    #[test]
    fn a_marking_keeps_its_colour_when_vehicles_close_to_the_road_colour_covered_it() {
        // `restore_recurring` alone, on a background that is right: the lane line.
        let mut rng = SimRng::new(8);
        let empty = road(&mut rng);
        let typical = CellColours::uniform(W, H, [88.0; 3]);
        let cfg = BackgroundConfig::default();
        for waits_at_the_end in [false, true] {
            let samples: Vec<Vec<u8>> = (0..40)
                .map(|k| {
                    let mut f = empty.clone();
                    if waits_at_the_end && k >= 28 {
                        // A grey car, close to the road's colour, waits on the line.
                        paint(&mut f, 10, 17, 30, 24, [110, 112, 116]);
                    } else if k % 5 == 2 {
                        // Traffic drives over it now and then: grey cars all along,
                        // or cars of every colour.
                        let c = if waits_at_the_end {
                            passing(k)
                        } else {
                            [108, 110, 114]
                        };
                        paint(&mut f, 10, 17, 30, 24, c);
                    }
                    noisy(&f, &mut rng, 1.0)
                })
                .collect();
            let mut image = empty.clone();
            let n = restore_recurring(&mut image, &samples, &typical, &cfg).unwrap();
            assert_eq!(n, 0, "waits at the end: {waits_at_the_end}");
            assert_eq!(image, empty);
        }
    }

    #[test]
    fn a_vehicle_there_now_and_then_stays_out_of_the_background() {
        let mut rng = SimRng::new(6);
        let empty = road(&mut rng);
        let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
        for k in 0..30 {
            let mut f = empty.clone();
            if k % 4 == 0 {
                paint(&mut f, 10, 5, 30, 12, [230, 230, 232]); // 25% of the time
            }
            // Part of the frame is outside in some samples.
            if k % 3 == 0 {
                paint(&mut f, 50, 0, W, H, [0, 0, 0]);
            }
            b.add_reference_pixels(noisy(&f, &mut rng, 1.0));
        }
        let bg = b.build().unwrap();
        assert!(bg.pixels_restored < 10, "{}", bg.pixels_restored);
        let p = 8 * W + 20;
        assert!(!differs(
            &bg.image[p * 3..p * 3 + 3],
            &empty[p * 3..p * 3 + 3],
            12
        ));
        assert_eq!(bg.valid_counts[55], 20);
    }
}
