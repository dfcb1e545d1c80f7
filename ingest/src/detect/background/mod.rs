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
//! the stabilization pass), then warped onto it one by one (BGR, `pixels::NO_DATA` outside
//! the frame at that moment), so memory is about `samples × width × height × 3` bytes:
//! 60 samples of 1080p are 370 MB.
//!
//! The steps, one module each: `states` (the exposure normalised, the stable states
//! of each pixel), `colours` (the local and typical road colours, the traffic
//! counts), `restore` (the second state put back where it is the road, shadows on a
//! colour, thin bright details), `waits` (the stretches of time a value lasted, the
//! rims of vehicles that came and went), `recurring` (the road recurring between the
//! vehicles of a queue), `rebuild` (the second look without the vehicles found);
//! `warp` puts frames on the canvas, `pixels` holds the samples' pixel convention
//! and `parts` cuts work over threads.

mod colours;
mod parts;
mod pixels;
mod rebuild;
mod recurring;
mod restore;
mod states;
#[cfg(test)]
mod test_scenes;
mod waits;
mod warp;

pub(super) use pixels::lum;
pub use rebuild::{KeptSamples, RebuildConfig};
pub(super) use states::median_ratio;
pub use warp::{
    frame_footprint, mask_cover, warp_into, warp_to_reference, warp_to_reference_within,
};

use super::canvas::Canvas;
use colours::{counts, local_mean, local_median, local_road_mode};
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use parts::in_parts_mut;
use pixels::{as_data, clear, no_data};
use recurring::restore_recurring;
use restore::restore;
use states::{normalise_gains, open_mask, stable_states};
use urbanflow::geometry::Homography;

/// The frame rate taken when the video gives none (or one that is not a positive
/// number), frames per s: the usual rate of drone footage.
const FALLBACK_FPS: f64 = 30.0;

/// The fewest samples a background is built from, however short the recording or
/// large its frames: one stable run.
const FEWEST_SAMPLES: usize = states::RUN_SAMPLES;

/// The step between the pixels of the reference frame (in reading order) on which each
/// sample's exposure is measured, px: one pixel in 37, about 56,000 of a 1080p frame,
/// far more than a median of ratios needs (`states::RATIO_MIN_PX`).
const GAIN_GRID_STEP_PX: usize = 37;

/// A pixel is where traffic drove when it differed from the background in at least
/// this many samples (trees, roofs, kerbs and grass around a lane never do; one sample
/// that differs can be noise).
const DRIVEN_MIN_SAMPLES: u16 = 2;

/// The typical road colour of a cell needs this many driven, unambiguous pixels of its
/// 256 (`colours::CELL_PX` squared): a sixteenth of the cell.
const TYPICAL_MIN_PX: usize = 16;

/// Where no traffic drove near, the typical colour of a cell from its unambiguous
/// pixels needs this many of them: a quarter of the cell.
const TYPICAL_FALLBACK_MIN_PX: usize = 64;

/// The colour seen most often in a cell needs this many sample pixels (a pixel in one
/// sample) of the most common brightness, over the cell's driven pixels.
const MODE_MIN_SAMPLE_PX: usize = 16;

/// A sample's pixels count from this far inside its frame's border, px: the warp's
/// bilinear interpolation blends the pixels at the border with the black outside.
const SAMPLE_INSET_PX: i32 = 2;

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
    /// Threads the work over pixels and samples is cut over ([`super::DEFAULT_THREADS`];
    /// 0 counts as 1). Each thread takes a contiguous part and the parts are joined in order, so
    /// the background is the same whatever the number.
    pub threads: usize,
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
            threads: super::DEFAULT_THREADS,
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
    /// Reference-frame pixels (BGR, `NO_DATA` where there is none).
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
            FALLBACK_FPS
        };
        let spaced = (n_frames as f64 / (fps * cfg.min_interval_s)).floor() as usize;
        let fit = cfg.max_sample_bytes / (3 * width * height).max(1);
        cfg.samples.min(spaced).min(fit).max(FEWEST_SAMPLES)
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
        // Each sample onto the canvas, one part of them per thread; each goes once
        // warped.
        let mut frames: Vec<Option<Sample>> = std::mem::take(&mut self.samples)
            .into_iter()
            .map(Some)
            .collect();
        let parts = in_parts_mut(&mut frames, self.cfg.threads, |_, part| {
            part.iter_mut()
                .filter_map(Option::take)
                .map(|s| canvas_pixels(s, &canvas))
                .collect::<opencv::Result<Vec<Vec<u8>>>>()
        });
        let mut samples = Vec::with_capacity(frames.len());
        for part in parts {
            samples.extend(part?);
        }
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
    normalise_gains(
        samples,
        &canvas.reference_grid(GAIN_GRID_STEP_PX),
        cfg.threads,
    );
    let (mut image, alt) = stable_states(samples, w * h, cfg);
    let ambiguous = open_mask(&alt, w, h, cfg.ambiguity_open_px)?;
    let local = local_mean(&image, &ambiguous, w, h, cfg.road_window_px)?;
    // The typical road colour from where traffic drove (pixels that changed in
    // `DRIVEN_MIN_SAMPLES` samples or more): trees, roofs, kerbs and grass around a
    // lane never change.
    let changed = match driven {
        Some(d) => d.to_vec(),
        None => counts(samples, &image, cfg.differ_levels, cfg.threads).0,
    };
    let never_driven: Vec<u8> = changed
        .iter()
        .map(|&n| if n < DRIVEN_MIN_SAMPLES { 255 } else { 0 })
        .collect();
    drop(changed);
    let not_road: Vec<u8> = ambiguous
        .iter()
        .zip(&never_driven)
        .map(|(&a, &n)| a | n)
        .collect();
    let window = cfg.recur.window_px;
    let mut typical = local_median(&image, &not_road, w, h, window, TYPICAL_MIN_PX, cfg.threads);
    drop(not_road);
    // Where no traffic drove near, the unambiguous pixels around.
    if typical.cells.iter().any(Option::is_none) {
        let all = local_median(
            &image,
            &ambiguous,
            w,
            h,
            window,
            TYPICAL_FALLBACK_MIN_PX,
            cfg.threads,
        );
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
    let mut road_mode = local_road_mode(
        samples,
        &never_driven,
        w,
        h,
        window,
        MODE_MIN_SAMPLE_PX,
        cfg.threads,
    );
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
    let road_colour = local.to_pixels();
    drop(local);
    let (foreground_counts, valid_counts) = counts(samples, &image, cfg.differ_levels, cfg.threads);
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

/// A sample's pixels on the canvas (BGR, `NO_DATA` outside its frame).
fn canvas_pixels(sample: Sample, canvas: &Canvas) -> opencv::Result<Vec<u8>> {
    let size = Size::new(canvas.width as i32, canvas.height as i32);
    match sample {
        Sample::Frame(frame_bgr, ref_from_frame) => {
            let canvas_from_frame = canvas.canvas_from_ref().compose(&ref_from_frame);
            let warped = warp_to_reference(&frame_bgr, &canvas_from_frame, size)?;
            let valid =
                frame_footprint(frame_bgr.size()?, &canvas_from_frame, size, SAMPLE_INSET_PX)?;
            drop(frame_bgr);
            let mut buf = warped.data_bytes()?.to_vec();
            let mask = valid.data_bytes()?;
            for (px, &m) in buf.chunks_exact_mut(3).zip(mask) {
                if m == 0 {
                    clear(px);
                } else {
                    as_data(px); // a real black pixel is not "outside"
                }
            }
            Ok(buf)
        }
        Sample::Reference(bgr) => {
            if canvas.width == canvas.ref_width && canvas.height == canvas.ref_height {
                return Ok(bgr);
            }
            let mut buf = no_data(canvas.width * canvas.height);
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

#[cfg(test)]
mod tests {
    use super::pixels::{NO_DATA, differs};
    use super::*;
    use crate::detect::background::test_scenes::*;
    use urbanflow::rng::SimRng;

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
                paint(&mut f, 50, 0, W, H, NO_DATA);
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

    #[test]
    fn the_background_is_the_same_whatever_the_number_of_threads() {
        // A vehicle waits most of the recording (its second state put back), a queue
        // moves up (the road recurs between its vehicles), traffic drives by, the
        // exposure drifts and part of the frame is outside now and then.
        let build = |threads: usize| {
            let mut rng = SimRng::new(21);
            let empty = road(&mut rng);
            let cfg = BackgroundConfig {
                threads,
                ..BackgroundConfig::default()
            };
            let mut b = BackgroundBuilder::new(W, H, cfg);
            for k in 0..40 {
                let mut f = empty.clone();
                if k >= 8 {
                    paint(&mut f, 10, 15, 30, 25, [200, 40, 40]);
                }
                match k {
                    0..15 => paint(&mut f, 34, 4, 54, 12, [236, 238, 240]),
                    15..25 if k % 3 != 1 => paint(&mut f, 34, 4, 54, 12, passing(k)),
                    15..25 => {}
                    _ => paint(&mut f, 34, 4, 54, 12, [40, 40, 160]),
                }
                let x = (k * 3) % (W - 8);
                paint(&mut f, x, 30, x + 8, 35, passing(k));
                if k % 7 == 0 {
                    paint(&mut f, 52, 0, W, H, NO_DATA);
                }
                let gain = 1.0 + 0.05 * ((k as f64) * 0.7).sin();
                b.add_reference_pixels(noisy(&f, &mut rng, gain));
            }
            b.build().unwrap()
        };
        let two = build(2);
        assert!(two.pixels_restored > 100, "{}", two.pixels_restored);
        for threads in [1, 3] {
            let other = build(threads);
            assert!(other.image == two.image, "the image with {threads} threads");
            assert!(other.road_colour == two.road_colour, "{threads} threads");
            assert!(other.road_typical == two.road_typical, "{threads} threads");
            assert!(
                other.foreground_counts == two.foreground_counts,
                "{threads} threads"
            );
            assert!(other.valid_counts == two.valid_counts, "{threads} threads");
            assert_eq!(
                other.pixels_restored, two.pixels_restored,
                "{threads} threads"
            );
        }
    }
}
