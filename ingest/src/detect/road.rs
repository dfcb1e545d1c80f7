//! The road mask in reference-frame pixels: detections whose centre falls outside it are
//! dropped. From a site's mask image when given, otherwise from where vehicles moved in
//! the background model's samples.

use super::background::Background;
use crate::cvmat::{disk, mat_from_slice, morph};
use anyhow::{Context, Result, bail};
use opencv::core::{self, Mat, Scalar};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::path::Path;

/// Where vehicles were seen: pixels that were foreground in at least one sample but not
/// in all (what never changes is not traffic: a vehicle that never moves is not found by
/// the classical detector at all), closed over gaps of 2 m, grown by 1.5 m, and without
/// islands smaller than 10 m².
pub fn from_motion(bg: &Background, m_per_px: f64) -> opencv::Result<Mat> {
    let seen: Vec<u8> = bg
        .foreground_counts
        .iter()
        .zip(&bg.valid_counts)
        .map(|(&f, &v)| if f >= 1 && f < v { 255 } else { 0 })
        .collect();
    let raw = mat_from_slice(&seen, 1, bg.height)?;
    let px = |m: f64| ((m / m_per_px).round() as i32).max(1);
    let morph = |src: &Mat, op: i32, r: i32| morph(src, op, &disk(2 * r + 1)?);
    let opened = morph(&raw, imgproc::MORPH_OPEN, 1)?;
    let closed = morph(&opened, imgproc::MORPH_CLOSE, px(1.0))?;
    let grown = morph(&closed, imgproc::MORPH_DILATE, px(1.5))?;
    drop_small(&grown, 10.0 / (m_per_px * m_per_px))
}

fn drop_small(mask: &Mat, min_px: f64) -> opencv::Result<Mat> {
    let (mut labels, mut stats, mut centroids) = (Mat::default(), Mat::default(), Mat::default());
    let n = imgproc::connected_components_with_stats(
        mask,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        core::CV_32S,
    )?;
    let keep: Vec<bool> = (0..n)
        .map(|i| Ok(i > 0 && *stats.at_2d::<i32>(i, imgproc::CC_STAT_AREA)? as f64 >= min_px))
        .collect::<opencv::Result<_>>()?;
    let mut out = Mat::new_size_with_default(mask.size()?, core::CV_8UC1, Scalar::all(0.0))?;
    for y in 0..mask.rows() {
        let l = labels.at_row::<i32>(y)?;
        let o = out.at_row_mut::<u8>(y)?;
        for (o, &l) in o.iter_mut().zip(l) {
            if keep[l as usize] {
                *o = 255;
            }
        }
    }
    Ok(out)
}

/// A mask image (non-zero = road), reference-frame pixels of `width` x `height`.
pub fn from_png(path: &Path, width: usize, height: usize) -> Result<Mat> {
    if !path.exists() {
        bail!("road mask {} does not exist", path.display());
    }
    let img = imgcodecs::imread(path, imgcodecs::IMREAD_GRAYSCALE)
        .with_context(|| format!("reading road mask {}", path.display()))?;
    if img.empty() {
        bail!("road mask {} is not a readable image", path.display());
    }
    if img.cols() as usize != width || img.rows() as usize != height {
        bail!(
            "road mask {} is {}x{}, the video's reference frame is {width}x{height}",
            path.display(),
            img.cols(),
            img.rows()
        );
    }
    let mut out = Mat::default();
    imgproc::threshold(&img, &mut out, 0.0, 255.0, imgproc::THRESH_BINARY)?;
    Ok(out)
}
