//! The second state put back where it is the road: closer to the local road colour,
//! or the main state a shadow on a coloured marking; thin bright details and the rim of
//! a vehicle so removed go with it; a marking a vehicle waited on stays.

use super::BackgroundConfig;
use super::colours::{CellColours, LocalMeans};
use super::pixels::{lum, max_channel_gap, shows};
use super::waits::{Replaced, Waits, rim_came_and_went, second_of, waiting_stretch};
use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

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
pub(super) fn restore(
    image: &mut [u8],
    second: &[Option<[u8; 3]>],
    ambiguous: &[u8],
    local: &LocalMeans,
    road_mode: &CellColours,
    samples: &[Vec<u8>],
    cfg: &BackgroundConfig,
    height: usize,
) -> opencv::Result<usize> {
    let thin = thin_bright(image, height, cfg.marking_max_px, cfg.differ_levels)?;
    let margin = cfg.differ_levels as f32 / CLOSER_MARGIN_DIVISOR;
    let mut swap = vec![0u8; ambiguous.len()];
    for p in 0..ambiguous.len() {
        if ambiguous[p] == 0 {
            continue;
        }
        let Some(alt) = &second[p] else {
            continue;
        };
        let Some(r) = local.at(p) else {
            continue;
        };
        let dist = |v: &[u8]| max_channel_gap(&[v[0] as f32, v[1] as f32, v[2] as f32], r);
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
    let details: Vec<Replaced> = (0..swap.len())
        .filter(|&p| swap[p] != 0 && thin[p] != 0 && wide[p] != 0)
        .filter_map(|p| {
            let (alt, main) = (second_of(second, p), &image[p * 3..p * 3 + 3]);
            let wait = waiting_stretch(samples, p, &alt, main, cfg)?;
            body.one_near(p, wait).then_some(Replaced {
                pixel: p,
                stretch: Some(wait),
            })
        })
        .collect();
    let put_back = body.with(details);
    let rim = rim_came_and_went(image, second, road_mode, samples, &put_back, cfg, height);
    for &p in put_back.pixels.iter().chain(&rim) {
        image[p * 3..p * 3 + 3].copy_from_slice(&second_of(second, p));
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
    if hi - lo < SHADOW_MIN_CHROMA_LEVELS {
        return false;
    }
    let r = lum(dark) / lum(bright).max(1.0);
    (SHADOW_MIN_LEFT_SHARE..=SHADOW_MAX_LEFT_SHARE).contains(&r)
        && dark.iter().zip(bright).all(|(&d, &b)| {
            d <= b
                && (b < SHADOW_MIN_CHANNEL_LEVELS
                    || (d as f32 / b as f32 - r).abs() <= SHADOW_SPREAD_SHARE)
        })
}

/// What `shadow_on_colour` takes for a coloured marking: its channels spread over this
/// many levels at least (those of grey asphalt and of a white marking lie within a few
/// levels of each other, those of a yellow line do not).
const SHADOW_MIN_CHROMA_LEVELS: u8 = 60;

/// A channel of the bright colour under this many levels is too dark to measure a
/// shadow's darkening on: it must only not be brighter in the shadow.
const SHADOW_MIN_CHANNEL_LEVELS: u8 = 60;

/// A shadow leaves at least this share of the colour's brightness (the sum of the
/// channels)...
const SHADOW_MIN_LEFT_SHARE: f32 = 0.3;

/// ...and at most this share.
const SHADOW_MAX_LEFT_SHARE: f32 = 0.75;

/// How far one channel's share left may stray from the whole colour's: a shadow
/// darkens every channel alike, a vehicle over the marking does not.
const SHADOW_SPREAD_SHARE: f32 = 0.12;

/// The pieces `thin_bright` keeps are at least this many times as long as its square is
/// wide: lines (a marking, a long edge), not specks.
const LINE_MIN_LENGTH_SIDES: f32 = 3.0;

/// The second state is clearly closer to the local road colour than the main one when
/// it is closer by `differ_levels` divided by this.
const CLOSER_MARGIN_DIVISOR: f32 = 2.0;

/// 255 where the image is a bright structure narrower than `max_px` (its white top-hat
/// over a square of that side exceeds `levels`): a lane marking. A vehicle is wider; a
/// bright vehicle and the road both have no top-hat inside them.
pub(super) fn thin_bright(
    image: &[u8],
    height: usize,
    max_px: i32,
    levels: u8,
) -> opencv::Result<Vec<u8>> {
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
    // Lines only: pieces at least `LINE_MIN_LENGTH_SIDES` times as long as the square
    // is wide.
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
        if long >= LINE_MIN_LENGTH_SIDES * max_px as f32 && short <= max_px as f32 {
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

#[cfg(test)]
mod tests {
    use super::super::pixels::differs;
    use super::super::{BackgroundBuilder, BackgroundConfig};
    use super::*;
    use crate::detect::background::test_scenes::*;
    use urbanflow::rng::SimRng;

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
}
