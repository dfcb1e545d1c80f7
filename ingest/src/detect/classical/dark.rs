//! Dark vehicles and the shadows' direction: the 8-connected components of two masks
//! labelled by runs (the masks are sparse), the shadow-like blobs that are dark vehicles
//! (a black car on dark asphalt reads as a shadow), and the side on which the vehicles'
//! shadows fall in a frame.

use super::config::{SHADOW_BAND_PX, SHADOW_MIN_PIXELS, SHADOW_SAMPLE_STEP_PX};
use opencv::core::Mat;
use opencv::prelude::*;
use urbanflow::detection::Detection;
use urbanflow::geometry::{Vec2, unit};

/// The dark vehicles among the shadow-like blobs (the runs of their pixels): a blob of
/// the union of `vehicles` and `shadow_like` holding at least `min_area_px` shadow-like
/// pixels and less than `max_fg_share` of vehicle pixels. A shadow touches the vehicle
/// that casts it, which is most of their union (a car's shadow adds a quarter to its
/// area, a truck's half); a black car on dark asphalt reads as a shadow, its own shadow
/// with it, and nothing else is there.
pub(super) fn dark_vehicles(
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
pub(super) struct Run {
    pub(super) y: usize,
    pub(super) x0: usize,
    pub(super) x1: usize,
}

/// The runs of non-zero bytes in `row` where `a` or `b` is set, appended to `out` with
/// row index `y`; runs of zeros are skipped eight bytes at a time.
pub(super) fn row_runs(a: &[u8], b: &[u8], y: usize, out: &mut Vec<Run>) {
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
/// frame: the mean offset from each whole box's centre of the `dark` pixels over it and
/// a band of [`SHADOW_BAND_PX`] around it (sampled every [`SHADOW_SAMPLE_STEP_PX`]),
/// `None` when fewer than [`SHADOW_MIN_PIXELS`] show (a frame without sun, or without
/// traffic).
pub(super) fn shadow_side(found: &[Detection], dark: &[u8], width: usize) -> Option<Vec2> {
    let height = dark.len() / width.max(1);
    let (mut sum, mut n) = (Vec2::zeros(), 0usize);
    for d in found.iter().filter(|d| !d.truncated) {
        let along = unit(d.axis_ref_rad);
        let across = Vec2::new(-along.y, along.x);
        let c = d.center();
        let (hl, hw) = (
            d.length_px / 2.0 + SHADOW_BAND_PX,
            d.width_px / 2.0 + SHADOW_BAND_PX,
        );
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
                b += SHADOW_SAMPLE_STEP_PX;
            }
            a += SHADOW_SAMPLE_STEP_PX;
        }
    }
    (n >= SHADOW_MIN_PIXELS && sum.norm() > 0.0).then(|| sum / sum.norm())
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{H, W, all_valid, background, vans_in_the_sun};
    use super::super::{ClassicalConfig, ClassicalDetector};
    use super::*;
    use crate::cvmat::mat_from_slice;
    use crate::detect::tiles::Tiles;
    use opencv::core::{self, Rect, Scalar, Size};
    use opencv::imgproc;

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
}
