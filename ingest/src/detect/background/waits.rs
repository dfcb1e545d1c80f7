//! The stretches of time a pixel's value lasted (one vehicle's wait), the pixels a
//! repair replaced with theirs, and the rim of a vehicle that came and went with them.

use super::BackgroundConfig;
use super::colours::CellColours;
use super::pixels::{differs, max_channel_gap, pixel, shows};

/// How far around a pixel put back `restore` looks for the rim of its vehicle, px.
const RIM_PX: usize = 6;

/// Two stretches of time are one vehicle's wait when their first samples and their
/// last ones are each at most this many samples apart (give or take a sample).
const STRETCH_SLACK_SAMPLES: usize = 1;

/// The samples of one wait (`waiting_stretch`) are at most this many samples apart
/// (what the samples between show is neither of the two states).
const WAIT_MAX_STEP_SAMPLES: usize = 3;

/// What `waiting_stretch` takes for a wait in the median: this share of the samples.
const MIN_WAIT_SHARE: f32 = 0.4;

/// A stretch of time: the first and the last sample (indices, both in it) in which a
/// pixel showed a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Stretch {
    pub(super) first: usize,
    pub(super) last: usize,
}

impl Stretch {
    /// How many samples it spans, both ends included.
    pub(super) fn span(self) -> usize {
        self.last - self.first + 1
    }

    /// Whether `other` is this stretch, give or take `STRETCH_SLACK_SAMPLES` at each
    /// end: the same vehicle's wait.
    fn matches(self, other: Stretch) -> bool {
        self.first.abs_diff(other.first) <= STRETCH_SLACK_SAMPLES
            && self.last.abs_diff(other.last) <= STRETCH_SLACK_SAMPLES
    }
}

/// A pixel a repair replaced, and the stretch in which the value it replaced lasted
/// (none when that was not one wait).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Replaced {
    pub(super) pixel: usize,
    pub(super) stretch: Option<Stretch>,
}

/// Pixels a repair replaced (ascending), each with its stretch ([`Replaced`]), looked
/// up around a pixel by binary search: a detail beside them goes with them when its
/// value lasted the same stretch, as the same vehicle's.
pub(super) struct Waits {
    pub(super) pixels: Vec<usize>,
    stretches: Vec<Option<Stretch>>,
    width: usize,
    height: usize,
}

impl Waits {
    /// `replaced` (in ascending order of pixels) on an image `width` × `height`.
    pub(super) fn new(replaced: Vec<Replaced>, width: usize, height: usize) -> Waits {
        debug_assert!(replaced.is_sorted_by_key(|r| r.pixel));
        let (pixels, stretches) = replaced.into_iter().map(|r| (r.pixel, r.stretch)).unzip();
        Waits {
            pixels,
            stretches,
            width,
            height,
        }
    }

    /// `pixels` (ascending) of `image` given their second state, each with the
    /// stretch in which its main state waited (`waiting_stretch`).
    pub(super) fn of(
        image: &[u8],
        second: &[Option<[u8; 3]>],
        samples: &[Vec<u8>],
        pixels: Vec<usize>,
        cfg: &BackgroundConfig,
        height: usize,
    ) -> Waits {
        let replaced = pixels
            .into_iter()
            .map(|p| Replaced {
                pixel: p,
                stretch: waiting_stretch(
                    samples,
                    p,
                    &second_of(second, p),
                    &image[p * 3..p * 3 + 3],
                    cfg,
                ),
            })
            .collect();
        Waits::new(replaced, image.len() / 3 / height.max(1), height)
    }

    /// These and `more` (pixels not among these), in order.
    pub(super) fn with(self, more: Vec<Replaced>) -> Waits {
        let mut all: Vec<Replaced> = self
            .pixels
            .into_iter()
            .zip(self.stretches)
            .map(|(pixel, stretch)| Replaced { pixel, stretch })
            .chain(more)
            .collect();
        all.sort_unstable_by_key(|r| r.pixel);
        Waits::new(all, self.width, self.height)
    }

    /// The pixels within `RIM_PX` of `p` (a square), in the image.
    fn window(&self, p: usize) -> impl Iterator<Item = usize> + use<> {
        let (w, h) = (self.width, self.height);
        let (x, y) = (p % w, p / w);
        let ys = y.saturating_sub(RIM_PX)..(y + RIM_PX + 1).min(h);
        let xs = x.saturating_sub(RIM_PX)..(x + RIM_PX + 1).min(w);
        ys.flat_map(move |yy| xs.clone().map(move |xx| yy * w + xx))
    }

    /// Whether one of these within `RIM_PX` of `p` waited in `stretch`, give or take
    /// `STRETCH_SLACK_SAMPLES`.
    pub(super) fn one_near(&self, p: usize, stretch: Stretch) -> bool {
        self.window(p).any(|q| {
            self.pixels
                .binary_search(&q)
                .ok()
                .and_then(|i| self.stretches[i])
                .is_some_and(|s| s.matches(stretch))
        })
    }
}

/// The second state of pixel `p`, which every pixel that may be put back has.
pub(super) fn second_of(second: &[Option<[u8; 3]>], p: usize) -> [u8; 3] {
    second[p].expect("a pixel put back has a second state")
}

/// The pixels within `RIM_PX` of `put_back` (not in it) whose main state, not of the
/// road's colour around (`road`: the colour seen most often there), came and went
/// (`came_and_went`) in the stretch of time, give or take a sample, that the main state
/// of one of those within `RIM_PX` of them lasted.
pub(super) fn rim_came_and_went(
    image: &[u8],
    second: &[Option<[u8; 3]>],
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
            near[q] = second[q].is_some();
        }
    }
    for &p in &put_back.pixels {
        near[p] = false;
    }
    (0..n_px)
        .filter(|&p| near[p])
        .filter(|&p| {
            let (alt, main) = (second_of(second, p), &image[p * 3..p * 3 + 3]);
            // A main state of the road's colour is the road, whatever stood there
            // before and after it (the vehicles of a queue move up together).
            let main_f = [main[0] as f32, main[1] as f32, main[2] as f32];
            if road
                .at(p)
                .is_none_or(|r| max_channel_gap(&main_f, r) <= cfg.differ_levels as f32)
            {
                return false;
            }
            came_and_went(samples, p, &alt, main, cfg).is_some_and(|s| put_back.one_near(p, s))
        })
        .collect()
}

/// The longest stretch of samples in which pixel `p` shows `inner` (within
/// `differ_levels`), its samples at most `WAIT_MAX_STEP_SAMPLES` apart and no `outer`
/// between them, when it is one vehicle's wait: at least `one_stretch` of the samples
/// showing `inner`, and at least `MIN_WAIT_SHARE` of all samples, as a waiting vehicle
/// must be to be in the median.
pub(super) fn waiting_stretch(
    samples: &[Vec<u8>],
    p: usize,
    outer: &[u8],
    inner: &[u8],
    cfg: &BackgroundConfig,
) -> Option<Stretch> {
    let levels = cfg.differ_levels;
    let (mut best, mut best_n) = (Stretch { first: 0, last: 0 }, 0usize);
    let (mut start, mut n, mut prev) = (0usize, 0usize, None::<usize>);
    let (mut n_inner, mut n_valid) = (0usize, 0usize);
    for (j, s) in samples.iter().enumerate() {
        let Some(px) = pixel(s, p) else {
            continue;
        };
        n_valid += 1;
        if !differs(&px, outer, levels) {
            prev = None;
        } else if !differs(&px, inner, levels) {
            n_inner += 1;
            if prev.is_none_or(|q| j > q + WAIT_MAX_STEP_SAMPLES) {
                (start, n) = (j, 0);
            }
            n += 1;
            prev = Some(j);
            if n > best_n {
                (best, best_n) = (
                    Stretch {
                        first: start,
                        last: j,
                    },
                    n,
                );
            }
        }
    }
    let enough = best_n > 0
        && best_n as f32 >= cfg.recur.one_stretch * n_inner as f32
        && best_n as f32 >= MIN_WAIT_SHARE * n_valid as f32;
    enough.then_some(best)
}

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
) -> Option<Stretch> {
    let stretch = waiting_stretch(samples, p, outer, inner, cfg)?;
    let seen = |part: &[Vec<u8>]| {
        part.iter()
            .filter(|s| shows(s, p, outer, cfg.differ_levels))
            .count()
    };
    let min = cfg.recur.min_samples;
    (seen(&samples[..stretch.first]) >= min && seen(&samples[stretch.last + 1..]) >= min)
        .then_some(stretch)
}

#[cfg(test)]
mod tests {
    use super::super::test_scenes::*;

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
}
