//! Synthetic scenes the background's tests share: a textured road with a lane line,
//! samples of it with vehicles painted in, and their background.

use super::pixels::differs;
use super::states::channel_median;
use super::{Background, BackgroundBuilder, BackgroundConfig};
use urbanflow::rng::SimRng;

pub(super) const W: usize = 60;
pub(super) const H: usize = 40;

/// A textured grey road, with a lane line.
pub(super) fn road(rng: &mut SimRng) -> Vec<u8> {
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

pub(super) fn paint(img: &mut [u8], x0: usize, y0: usize, x1: usize, y1: usize, c: [u8; 3]) {
    for y in y0..y1 {
        for x in x0..x1 {
            img[(y * W + x) * 3..(y * W + x) * 3 + 3].copy_from_slice(&c);
        }
    }
}

/// Pixels of the rectangle `xs` × `ys` where `image` is not `empty` (12 levels).
pub(super) fn wrong_in(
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
pub(super) fn per_channel_medians(samples: &[Vec<u8>]) -> Vec<u8> {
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
pub(super) fn samples_of(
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
pub(super) fn samples_on(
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
pub(super) fn background_of(samples: Vec<Vec<u8>>) -> Background {
    let mut b = BackgroundBuilder::new(W, H, BackgroundConfig::default());
    for s in samples {
        b.add_reference_pixels(s);
    }
    b.build().unwrap()
}

pub(super) fn noisy(img: &[u8], rng: &mut SimRng, gain: f64) -> Vec<u8> {
    img.iter()
        .map(|&v| match v {
            0 => 0, // outside the frame stays outside
            _ => (v as f64 * gain + rng.gauss(0.0, 2.0)).clamp(1.0, 255.0) as u8,
        })
        .collect()
}

/// A colour that differs from sample to sample: what traffic driving by shows.
pub(super) fn passing(k: usize) -> [u8; 3] {
    [
        (40 + 53 * k % 200) as u8,
        (230 - 37 * k % 190) as u8,
        (60 + 71 * k % 180) as u8,
    ]
}
