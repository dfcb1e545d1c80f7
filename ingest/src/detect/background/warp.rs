//! Frames warped onto the canvas (the reference frame or one grown from it): the whole
//! warp, the warp within rectangles, the rectangles covering a mask, and a frame's
//! footprint.

use opencv::core::{self, Mat, Point, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use urbanflow::geometry::{Homography, Vec2};

/// Pixel centres are at whole coordinates: a frame's outer corners lie this far beyond
/// its corner pixels' centres, px.
const HALF_PIXEL_PX: f64 = 0.5;

/// The box interpolated around a frame's footprint reaches this far beyond its corners,
/// px: bilinear interpolation reads a pixel beyond the footprint's edge.
const FOOTPRINT_MARGIN_PX: f64 = 2.0;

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
        .map(|&(x, y)| ref_from_frame.apply(Vec2::new(x - HALF_PIXEL_PX, y - HALF_PIXEL_PX)))
        .collect();
    let whole = core::Rect::new(0, 0, size.width, size.height);
    // Interpolation reaches a pixel beyond the footprint's edge.
    let footprint = match corners {
        Some(c) => {
            let lo = |f: fn(&Vec2) -> f64| {
                c.iter().map(f).fold(f64::MAX, f64::min).floor() - FOOTPRINT_MARGIN_PX
            };
            let hi = |f: fn(&Vec2) -> f64| {
                c.iter().map(f).fold(f64::MIN, f64::max).ceil() + FOOTPRINT_MARGIN_PX
            };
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

#[cfg(test)]
mod tests {
    use super::*;
    use urbanflow::rng::SimRng;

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
}
