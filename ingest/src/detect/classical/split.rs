//! Blobs of several vehicles cut apart: a blob too long for its width (a queue whose gaps
//! closed up) or wider than any vehicle (two side by side, joined by a shadow) is cut
//! where its width profile narrows to a neck.

use super::ClassicalDetector;
use super::blobs::{BlobBox, Piece, blob_box};
use super::config::{
    MIN_PIECE_ACROSS_M, MIN_PIECE_ALONG_M, MIN_PIECE_PIXELS, NECK_MAX_SHARE, NECK_WINDOW_BINS,
    SIDE_BY_SIDE_MIN_WIDTH_M, SPLIT_MAX_LENGTH_M, SPLIT_NARROW_WIDTH_M,
};
use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::{Vec2, unit};

/// One way to cut a blob: its width profile along `dir` (unit), over the blob's
/// `extent` in that direction, px, into pieces at least `min_piece_m` long along it.
struct CutTry {
    dir: Vec2,
    extent: f64,
    min_piece_m: f64,
}

/// Where a blob is cut: at the bins `cuts` of its profile along `dir`, which starts
/// `half` px before the blob's centre.
struct Cuts {
    dir: Vec2,
    half: f64,
    cuts: Vec<usize>,
}

impl ClassicalDetector {
    /// The blob as one box, or several when it is too long for its width and narrows
    /// between vehicles (a queue whose gaps closed up); with each piece's border points.
    pub(super) fn split(&self, contour: &Vector<Point>, mask: &Mat) -> opencv::Result<Vec<Piece>> {
        let whole = blob_box(contour)?;
        let pts: Vec<Vec2> = contour
            .iter()
            .map(|p| Vec2::new(p.x as f64, p.y as f64))
            .collect();
        let k = self.cfg.m_per_px;
        let too_long = (whole.width * k < SPLIT_NARROW_WIDTH_M
            && whole.length * k > self.cfg.split_length_m)
            || whole.length * k > SPLIT_MAX_LENGTH_M;
        // Wider than any vehicle: two side by side, joined by a shadow on one of them.
        let too_wide = whole.width * k > SIDE_BY_SIDE_MIN_WIDTH_M;
        if !too_long && !too_wide {
            return Ok(vec![Piece {
                rect: whole,
                border: pts,
            }]);
        }
        // Cut across the axis (side by side: a blob wider than any vehicle) or along it
        // (queues); when both apply, across first, along where that finds no neck.
        let along_axis = CutTry {
            dir: unit(whole.axis),
            extent: whole.length,
            min_piece_m: MIN_PIECE_ALONG_M,
        };
        let across_axis = CutTry {
            dir: unit(whole.axis + std::f64::consts::FRAC_PI_2),
            extent: whole.width,
            min_piece_m: MIN_PIECE_ACROSS_M,
        };
        let mut tries = Vec::new();
        if too_wide {
            tries.push(across_axis);
        }
        if too_long {
            tries.push(along_axis);
        }
        let pixels = blob_pixels(contour, mask)?;
        let Some(Cuts { dir, half, cuts }) = first_cuts(tries, &pixels, &whole, k) else {
            return Ok(vec![Piece {
                rect: whole,
                border: pts,
            }]);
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
            if part.len() < min_px.max(MIN_PIECE_PIXELS) {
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
            out.push(Piece { rect: b, border });
        }
        Ok(out)
    }
}

/// The pixels of the blob inside `contour` that are set in `mask`.
fn blob_pixels(contour: &Vector<Point>, mask: &Mat) -> opencv::Result<Vec<Vec2>> {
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
    Ok(pixels)
}

/// The necks of the first of `tries` whose width profile (the blob's `pixels` binned
/// along its direction) has any, at `m_per_px` metres per pixel.
fn first_cuts(tries: Vec<CutTry>, pixels: &[Vec2], whole: &BlobBox, m_per_px: f64) -> Option<Cuts> {
    let k = m_per_px;
    tries.into_iter().find_map(|t| {
        let CutTry {
            dir,
            extent,
            min_piece_m,
        } = t;
        let half = extent / 2.0;
        let n_bins = extent.ceil() as usize + 1;
        let mut profile = vec![0u32; n_bins];
        for p in pixels {
            let t = ((p - whole.center).dot(&dir) + half).clamp(0.0, n_bins as f64 - 1.0);
            profile[t as usize] += 1;
        }
        let cuts = necks(&profile, (min_piece_m / k) as usize);
        (!cuts.is_empty()).then_some(Cuts { dir, half, cuts })
    })
}

/// Where a width profile narrows to a neck between two vehicles: bins whose width is
/// under [`NECK_MAX_SHARE`] of the smaller of the widest parts on either side, at least
/// `min_piece` bins from either end and from each other.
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
        let window =
            &profile[i.saturating_sub(NECK_WINDOW_BINS)..(i + NECK_WINDOW_BINS + 1).min(n)];
        let is_min = window.iter().all(|&w| w >= v);
        if is_min && (v as f64) < NECK_MAX_SHARE * left.min(right) as f64 && i - last >= min_piece {
            cuts.push(i);
            last = i;
            i += min_piece;
            continue;
        }
        i += 1;
    }
    cuts
}

#[cfg(test)]
mod tests {
    use super::*;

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
