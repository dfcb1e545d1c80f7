//! The road recurring between the vehicles of a queue: where the background is still far
//! from the road's colour around, a value seen on separate visits close to it replaces
//! one seen in one stretch of time.

use super::colours::CellColours;
use super::parts::in_parts_mut;
use super::pixels::{data_at, data_level, max_channel_gap};
use super::restore::thin_bright;
use super::waits::{Replaced, Stretch, Waits};
use super::{BackgroundConfig, RecurConfig};

/// The values compared at a pixel, the background's and the road's, each need
/// `min_samples` samples: a pixel seen in fewer than this many times as many is left.
const COMPARED_VALUES: usize = 2;

/// The samples of one stretch of a value are at most this many samples apart (one
/// other sample between them).
const STRETCH_MAX_STEP_SAMPLES: usize = 2;

/// A value first seen in one of the first samples and last seen in one of the last
/// ones, this many samples from either end at most, was there all along.
const ALL_ALONG_EDGE_SAMPLES: usize = 1;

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
pub(super) fn restore_recurring(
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
    // The image in parts, one per thread, each with its own slice.
    let pixels = image.as_chunks_mut::<3>().0;
    let parts = in_parts_mut(pixels, cfg.threads, |p0, part| {
        let mut scratch = RecurScratch::default();
        let mut replaced = Vec::new();
        for (i, px) in part.iter_mut().enumerate() {
            let p = p0 + i;
            if thin[p] != 0 {
                continue;
            }
            if let Some((c, stretch)) = recurring_road(p, *px, samples, typical, cfg, &mut scratch)
            {
                *px = c;
                replaced.push(Replaced {
                    pixel: p,
                    stretch: Some(stretch),
                });
            }
        }
        replaced
    });
    let regions = Waits::new(parts.into_iter().flatten().collect(), width, height);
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

/// Values of a pixel's samples within `stable_levels` of each other (any channel, of
/// the mean so far): one of the states the pixel showed.
#[derive(Debug, Clone, Copy)]
struct Cluster {
    /// The sum of its values, BGR.
    sum: [u32; 3],
    /// How many values it holds.
    n: usize,
    /// The first and the last of its values (indices among the pixel's valid samples).
    first: usize,
    last: usize,
}

impl Cluster {
    fn new(v: &[u8; 3], j: usize) -> Cluster {
        Cluster {
            sum: [v[0] as u32, v[1] as u32, v[2] as u32],
            n: 1,
            first: j,
            last: j,
        }
    }

    /// Whether `v` is within `tol` levels (every channel) of the mean so far (in whole
    /// levels).
    fn holds(&self, v: &[u8; 3], tol: i32) -> bool {
        (0..3).all(|c| ((self.sum[c] / self.n as u32) as i32 - v[c] as i32).abs() <= tol)
    }

    /// Adds `v`, the value of valid sample `j` (after all it holds).
    fn add(&mut self, v: &[u8; 3], j: usize) {
        for (sum, &x) in self.sum.iter_mut().zip(v) {
            *sum += x as u32;
        }
        self.n += 1;
        self.last = j;
    }

    /// The mean of its values, BGR.
    fn centre(&self) -> [f32; 3] {
        [0, 1, 2].map(|c| self.sum[c] as f32 / self.n as f32)
    }
}

/// What `recurring_road` reuses from one pixel to the next.
#[derive(Default)]
struct RecurScratch {
    /// The pixel's valid samples.
    vals: Vec<[u8; 3]>,
    clusters: Vec<Cluster>,
    /// The cluster of each of `vals`.
    member: Vec<usize>,
}

/// Puts each of `vals` in the first of `clusters` that holds it (within `tol`), or in a
/// new one; `member` gets the cluster of each.
fn cluster(vals: &[[u8; 3]], tol: i32, clusters: &mut Vec<Cluster>, member: &mut Vec<usize>) {
    clusters.clear();
    member.clear();
    for (j, v) in vals.iter().enumerate() {
        let k = match clusters.iter().position(|cl| cl.holds(v, tol)) {
            Some(k) => {
                clusters[k].add(v, j);
                k
            }
            None => {
                clusters.push(Cluster::new(v, j));
                clusters.len() - 1
            }
        };
        member.push(k);
    }
}

/// The longest stretch of cluster `k`'s members (`member`: the cluster of each valid
/// sample), members at most `STRETCH_MAX_STEP_SAMPLES` apart: how many members it holds,
/// and its first and last sample.
fn longest_stretch(member: &[usize], k: usize) -> (usize, Stretch) {
    let (mut best, mut best_start, mut best_span) = (0usize, 0usize, 0usize);
    let (mut run, mut start, mut prev) = (0usize, 0usize, None::<usize>);
    for (j, _) in member.iter().enumerate().filter(|&(_, &m)| m == k) {
        if prev.is_none_or(|q| j > q + STRETCH_MAX_STEP_SAMPLES) {
            (run, start) = (0, j);
        }
        run += 1;
        prev = Some(j);
        if run > best {
            (best, best_start, best_span) = (run, start, j - start + 1);
        }
    }
    // (`k` has a member: the span is one at least.)
    let stretch = Stretch {
        first: best_start,
        last: best_start + best_span - 1,
    };
    (best, stretch)
}

/// The visits of cluster `k` (`member`: the cluster of each valid sample): stretches of
/// its members with other values between.
fn visits(member: &[usize], k: usize) -> usize {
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
}

/// `restore_recurring`'s test at pixel `p` of background value `bg`: the recurring
/// value that replaces it, and the stretch of the valid samples in which `bg`'s value
/// lasted.
fn recurring_road(
    p: usize,
    bg: [u8; 3],
    samples: &[Vec<u8>],
    typical: &CellColours,
    cfg: &BackgroundConfig,
    scratch: &mut RecurScratch,
) -> Option<([u8; 3], Stretch)> {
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
    vals.extend(data_at(samples, p));
    if vals.len() < COMPARED_VALUES * min_samples {
        return None;
    }
    cluster(vals, tol, clusters, member);
    let centre = |k: usize| clusters[k].centre();
    // The background's own cluster: the one nearest its value.
    let own = (0..clusters.len())
        .min_by(|&a, &b| dist(&centre(a), &bg).total_cmp(&dist(&centre(b), &bg)))?;
    let n_own = clusters[own].n;
    let (best, stretch) = longest_stretch(member, own);
    // Seen from the first samples to the last ones, it was there all along. Seen
    // again after its stretch (a vehicle of its colour driving by, or a marking the
    // shadows of passing vehicles cross), the road must show in one more visit.
    let Cluster { first, last, .. } = clusters[own];
    let all_along =
        first <= ALL_ALONG_EDGE_SAMPLES && last + ALL_ALONG_EDGE_SAMPLES + 1 >= vals.len();
    let dense = n_own as f32 >= one_stretch * (last - first + 1) as f32;
    let need_visits = if dense { min_visits } else { min_visits + 1 };
    // A value no sample showed is a blend of several states (the per-channel median
    // of a road seen less than half the time and of vehicles that waited there in
    // turn): never the background.
    let blend = dist(&centre(own), &bg) > tol as f32;
    if !blend
        && (all_along
            || (best as f32) < one_stretch * n_own as f32
            || stretch.span() as f32 > max_stretch * vals.len() as f32)
    {
        return None; // not one stretch of time: what the scene shows between vehicles
    }
    let need_visits = if blend { min_visits } else { need_visits };
    let road = (0..clusters.len())
        .filter(|&k| {
            let most_seen = (0..clusters.len()).all(|j| clusters[j].n <= clusters[k].n);
            (if blend { most_seen } else { k != own })
                && clusters[k].n >= min_samples
                && visits(member, k) >= need_visits
        })
        .min_by(|&a, &b| dist(&centre(a), r).total_cmp(&dist(&centre(b), r)));
    let c = centre(road?);
    let d = dist(&c, r);
    (d <= road_levels && d < d_bg - margin).then(|| (c.map(data_level), stretch))
}

#[cfg(test)]
mod tests {
    use super::super::BackgroundBuilder;
    use super::*;
    use crate::detect::background::test_scenes::*;
    use urbanflow::rng::SimRng;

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
}
