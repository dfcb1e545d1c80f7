//! Per pixel, the stable states of the samples (the main one and a second one), after
//! the samples' exposure is normalised; the mask of the pixels with a second state.

use super::BackgroundConfig;
use super::parts::{in_parts, in_parts_mut, ranges, run_all, split_mut};
use super::pixels::{as_data, data_at, data_level, differs, has_data, lum, no_data, pixel};
use opencv::imgproc;
use opencv::prelude::*;

/// A stable run is this many consecutive samples that agree: with `min_interval_s`
/// between samples, a standstill that a vehicle driving by never shows.
pub(super) const RUN_SAMPLES: usize = 3;

/// Grid pixels whose median brightness (the sum of the channels) is this or less give
/// no exposure ratio, levels: in the dark, a level of noise is a large ratio.
const GAIN_MIN_LUM_LEVELS: f32 = 40.0;

/// A sample's gain this close to 1 is left alone (a share of the brightness: under a
/// level at 200).
const GAIN_TOLERANCE_SHARE: f32 = 0.005;

/// A median of exposure ratios needs at least this many of them, px (one per grid
/// pixel that shows the frame and is bright enough).
const RATIO_MIN_PX: usize = 50;

/// Scales each sample so that its typical ratio to the samples' median is 1 (the
/// drone's exposure drifts), from a sparse grid of pixels (canvas indices), on
/// `threads` threads.
pub(super) fn normalise_gains(samples: &mut [Vec<u8>], grid: &[usize], threads: usize) {
    let reference: Vec<f32> = {
        let samples = &*samples;
        in_parts(grid.len(), threads, |range| {
            let mut column = Vec::with_capacity(samples.len());
            grid[range]
                .iter()
                .map(|&p| {
                    column.clear();
                    column.extend(data_at(samples, p).map(|q| lum(&q)));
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
                let a = pixel(s, p)?;
                (r > GAIN_MIN_LUM_LEVELS).then(|| lum(&a) / r)
            })
            .filter(|r| *r > 0.0)
            .collect();
        let Some(gain) = median_ratio(&mut ratios) else {
            return;
        };
        if (gain - 1.0).abs() < GAIN_TOLERANCE_SHARE {
            return;
        }
        let lut: Vec<u8> = (0..256).map(|v| data_level(v as f32 / gain)).collect();
        for px in s.chunks_exact_mut(3) {
            if has_data(px) {
                for c in px {
                    *c = lut[*c as usize];
                }
            }
        }
    };
    // Each sample's gain on its own.
    in_parts_mut(samples, threads, |_, part| {
        part.iter_mut().for_each(normalise)
    });
}

/// The median of exposure ratios taken on a sparse grid; `None` with too few of them.
pub(in crate::detect) fn median_ratio(ratios: &mut [f32]) -> Option<f32> {
    if ratios.len() < RATIO_MIN_PX {
        return None;
    }
    let m = ratios.len() / 2;
    Some(*ratios.select_nth_unstable_by(m, f32::total_cmp).1)
}

/// Per pixel, its stable states: means of runs of `RUN_SAMPLES` consecutive samples
/// that agree (a vehicle driving by never makes one; the road does, and so does a
/// vehicle waiting). The main state is the median of the stable runs that agree with
/// their median (the plain median where no run is stable); a second state is the median
/// of the other stable runs when there are `min_runs` of them. Returns the main states
/// (BGR, `NO_DATA` where no sample holds data) and the second ones.
pub(super) fn stable_states(
    samples: &[Vec<u8>],
    n_px: usize,
    cfg: &BackgroundConfig,
) -> (Vec<u8>, Vec<Option<[u8; 3]>>) {
    let mut main = no_data(n_px);
    let mut second = vec![None; n_px];
    // The image in parts, one per thread; each owns its slices of both outputs.
    let parts = ranges(n_px, cfg.threads);
    let mains = split_mut(main.as_chunks_mut::<3>().0, &parts);
    let seconds = split_mut(&mut second, &parts);
    let jobs = parts
        .iter()
        .zip(mains.into_iter().zip(seconds))
        .map(|(range, (outs, alts))| {
            let p0 = range.start;
            move || {
                let mut scratch = StateScratch::with_capacity(samples.len());
                for (i, (out, alt)) in outs.iter_mut().zip(alts).enumerate() {
                    *alt = pixel_states(samples, p0 + i, cfg, out, &mut scratch);
                }
            }
        })
        .collect();
    run_all(jobs);
    (main, second)
}

/// What `pixel_states` reuses from one pixel to the next.
struct StateScratch {
    vals: Vec<[u8; 3]>,
    runs: Vec<[u8; 3]>,
    chan: Vec<u8>,
}

impl StateScratch {
    fn with_capacity(n: usize) -> StateScratch {
        StateScratch {
            vals: Vec::with_capacity(n),
            runs: Vec::with_capacity(n),
            chan: Vec::with_capacity(n),
        }
    }
}

/// The stable states of pixel `p` (`stable_states`): the main one written to `out`
/// (left as it is where no sample holds data), the second one returned.
#[inline]
fn pixel_states(
    samples: &[Vec<u8>],
    p: usize,
    cfg: &BackgroundConfig,
    out: &mut [u8],
    scratch: &mut StateScratch,
) -> Option<[u8; 3]> {
    let StateScratch { vals, runs, chan } = scratch;
    let stable = cfg.stable_levels;
    vals.clear();
    vals.extend(data_at(samples, p));
    if vals.is_empty() {
        return None;
    }
    // A pixel that never changes (most of the scene) is its mean.
    let (mut lo, mut hi) = ([255u8; 3], [0u8; 3]);
    for v in vals.iter() {
        for c in 0..3 {
            lo[c] = lo[c].min(v[c]);
            hi[c] = hi[c].max(v[c]);
        }
    }
    if (0..3).all(|c| hi[c] - lo[c] <= stable) {
        for c in 0..3 {
            let sum: u32 = vals.iter().map(|v| v[c] as u32).sum();
            // At least 1 in every channel: data.
            out[c] = ((sum + vals.len() as u32 / 2) / vals.len() as u32).max(1) as u8;
        }
        return None;
    }
    runs.clear();
    runs.extend(
        vals.windows(RUN_SAMPLES)
            .filter_map(|t| stable_run(t.try_into().expect("a window of RUN_SAMPLES"), stable)),
    );
    let source: &[[u8; 3]] = if runs.is_empty() { vals } else { runs };
    let m = channel_median(source, chan);
    out.copy_from_slice(&m);
    as_data(out);
    if runs.len() < cfg.min_runs {
        return None;
    }
    runs.retain(|r| differs(r, &m, cfg.differ_levels));
    if runs.len() < cfg.min_runs {
        return None;
    }
    let mut m2 = channel_median(runs, chan);
    as_data(&mut m2);
    Some(m2)
}

/// The mean of the samples `run` (rounded) when no channel spans more than `stable`
/// levels in it.
#[inline]
fn stable_run(run: &[[u8; 3]; RUN_SAMPLES], stable: u8) -> Option<[u8; 3]> {
    let agree = (0..3).all(|c| {
        let lo = run.iter().map(|v| v[c]).fold(u8::MAX, u8::min);
        let hi = run.iter().map(|v| v[c]).fold(u8::MIN, u8::max);
        hi - lo <= stable
    });
    let n = RUN_SAMPLES as u16;
    agree.then(|| {
        [0, 1, 2].map(|c| ((run.iter().map(|v| v[c] as u16).sum::<u16>() + n / 2) / n) as u8)
    })
}

/// The median of each channel of `values` (the upper one of an even count).
pub(super) fn channel_median(values: &[[u8; 3]], scratch: &mut Vec<u8>) -> [u8; 3] {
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
pub(super) fn open_mask(
    second: &[Option<[u8; 3]>],
    w: usize,
    h: usize,
    d: i32,
) -> opencv::Result<Vec<u8>> {
    let m: Vec<u8> = second
        .iter()
        .map(|a| if a.is_some() { 255 } else { 0 })
        .collect();
    let m = crate::cvmat::mat_from_slice(&m, 1, h)?;
    let out = crate::cvmat::morph(&m, imgproc::MORPH_OPEN, &crate::cvmat::disk(d)?)?;
    debug_assert_eq!(out.total(), w * h);
    Ok(out.data_bytes()?.to_vec())
}
