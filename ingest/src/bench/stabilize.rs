//! `bench stabilize`: each method and down-sampling against the true homographies of a
//! synthetic recording — speed (and its ratio to decode-only throughput of the same file,
//! measured in the same run), corner error, SSIM over the road, failed frames.

use crate::cvmat::mat_from_homography;
use crate::stabilize::{Method, Stabilization, stabilize_video};
use crate::video::FrameSource;
use anyhow::Result;
use opencv::core::{self, Mat, Point, Scalar, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;
use urbanflow::geometry::Vec2;
use urbanflow::truth::{Truth, TruthPaths};

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct MethodResult {
    pub method: String,
    pub downsample: u32,
    pub secs_per_frame: f64,
    pub frames_per_sec: f64,
    pub speed_vs_decode: f64,
    pub ssim_road: f64,
    pub corner_err_px_median: f64,
    pub corner_err_px_p99: f64,
    pub share_under_1px: f64,
    pub failed_frames: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub default: String,
    pub decode_fps: f64,
    pub frames: usize,
    pub methods: Vec<MethodResult>,
}

/// Mean distance of the four image corners mapped by the true and estimated homographies.
pub fn corner_error_px(
    est: &urbanflow::geometry::Homography,
    truth: &urbanflow::geometry::Homography,
    w: f64,
    h: f64,
) -> f64 {
    let corners = [
        Vec2::new(0.0, 0.0),
        Vec2::new(w, 0.0),
        Vec2::new(w, h),
        Vec2::new(0.0, h),
    ];
    corners
        .iter()
        .map(|c| match (est.apply(*c), truth.apply(*c)) {
            (Some(a), Some(b)) => (a - b).norm(),
            _ => f64::INFINITY,
        })
        .sum::<f64>()
        / 4.0
}

/// Corner error of every frame after the reference, sorted ascending.
pub fn sorted_corner_errors(s: &Stabilization, truth: &Truth) -> Vec<f64> {
    let (w, h) = (truth.meta.width as f64, truth.meta.height as f64);
    let mut errs: Vec<f64> = s
        .alignments
        .iter()
        .zip(&truth.homographies)
        .skip(1)
        .map(|(a, t)| corner_error_px(&a.frame_from_ref, &t.frame_from_ref(), w, h))
        .collect();
    errs.sort_by(f64::total_cmp);
    errs
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

/// Decoding passes that [`decode_fps`] makes.
pub const DECODE_PASSES: u32 = 2;

/// Decode-only throughput of the file, frames/s: the best of two passes, so that a cold
/// file cache does not flatter the methods measured against it.
pub fn decode_fps(video: &Path) -> Result<f64> {
    let mut best: f64 = 0.0;
    for _ in 0..DECODE_PASSES {
        let t = Instant::now();
        let mut src = FrameSource::open(video)?;
        while src.next_bgr()?.is_some() {}
        best = best.max(src.decoded() as f64 / t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Where vehicles drove, in reference pixels: the road region for SSIM.
fn road_mask(truth: &Truth) -> Result<Mat> {
    let (w, h) = (truth.meta.width as i32, truth.meta.height as i32);
    let mut mask = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
    let r = (2.5 / truth.meta.m_per_px) as i32;
    for row in truth.tracks.iter().step_by(7) {
        imgproc::circle(
            &mut mask,
            Point::new(row.x_ref_px as i32, row.y_ref_px as i32),
            r,
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )?;
    }
    Ok(mask)
}

/// Mean SSIM (Gaussian 11x11, σ 1.5) of two grey images over a mask.
pub fn ssim_masked(a: &Mat, b: &Mat, mask: &Mat) -> Result<f64> {
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let f = |m: &Mat| -> Result<Mat> {
        let mut o = Mat::default();
        m.convert_to(&mut o, core::CV_32F, 1.0, 0.0)?;
        Ok(o)
    };
    let (x, y) = (f(a)?, f(b)?);
    let blur = |m: &Mat| -> Result<Mat> {
        let mut o = Mat::default();
        imgproc::gaussian_blur(
            m,
            &mut o,
            Size::new(11, 11),
            1.5,
            1.5,
            core::BORDER_REPLICATE,
        )?;
        Ok(o)
    };
    let mul = |p: &Mat, q: &Mat| -> Result<Mat> {
        let mut o = Mat::default();
        core::multiply(p, q, &mut o, 1.0, -1)?;
        Ok(o)
    };
    let (mx, my) = (blur(&x)?, blur(&y)?);
    let (sxx, syy, sxy) = (
        blur(&mul(&x, &x)?)?,
        blur(&mul(&y, &y)?)?,
        blur(&mul(&x, &y)?)?,
    );
    let (mut total, mut n) = (0.0, 0usize);
    for r in 0..a.rows() {
        for c in (0..a.cols()).step_by(2) {
            if *mask.at_2d::<u8>(r, c)? == 0 {
                continue;
            }
            let (ux, uy) = (
                *mx.at_2d::<f32>(r, c)? as f64,
                *my.at_2d::<f32>(r, c)? as f64,
            );
            let vx = *sxx.at_2d::<f32>(r, c)? as f64 - ux * ux;
            let vy = *syy.at_2d::<f32>(r, c)? as f64 - uy * uy;
            let cxy = *sxy.at_2d::<f32>(r, c)? as f64 - ux * uy;
            total += ((2.0 * ux * uy + c1) * (2.0 * cxy + c2))
                / ((ux * ux + uy * uy + c1) * (vx + vy + c2));
            n += 1;
        }
    }
    Ok(if n > 0 { total / n as f64 } else { f64::NAN })
}

/// SSIM over the road between each sampled frame brought into the reference frame and
/// the noise-free reference image.
fn ssim_road(dir: &Path, truth: &Truth, s: &Stabilization, every: usize) -> Result<f64> {
    let paths = TruthPaths::new(dir);
    let video = paths.video();
    let reference = imgcodecs::imread(paths.reference_png(), imgcodecs::IMREAD_GRAYSCALE)?;
    let mask = road_mask(truth)?;
    let mut src = FrameSource::open(&video)?;
    let (mut sum, mut n) = (0.0, 0);
    let mut i = 0usize;
    while let Some(frame) = src.next_gray()? {
        if i.is_multiple_of(every) && i < s.alignments.len() {
            let ref_from_frame = s.alignments[i]
                .frame_from_ref
                .inverse()
                .unwrap_or_else(urbanflow::geometry::Homography::identity);
            let mut warped = Mat::default();
            imgproc::warp_perspective(
                &frame,
                &mut warped,
                &mat_from_homography(&ref_from_frame)?,
                reference.size()?,
                imgproc::INTER_LINEAR,
                core::BORDER_CONSTANT,
                Scalar::all(0.0),
            )?;
            sum += ssim_masked(&warped, &reference, &mask)?;
            n += 1;
        }
        i += 1;
    }
    Ok(sum / n.max(1) as f64)
}

/// Runs every (method, down-sampling) on the recording in `dir`.
pub fn run(dir: &Path, configs: &[(Method, u32)]) -> Result<BenchReport> {
    let truth = Truth::read(dir)?;
    let video = TruthPaths::new(dir).video();
    let decode = decode_fps(&video)?;
    let mut methods = Vec::new();
    for &(method, downsample) in configs {
        let s = stabilize_video(&video, method, downsample, |_, _| {})?;
        let n = s.alignments.len();
        let errs = sorted_corner_errors(&s, &truth);
        let secs_per_frame = s.elapsed_s / n as f64;
        methods.push(MethodResult {
            method: method.name().to_string(),
            downsample,
            secs_per_frame,
            frames_per_sec: 1.0 / secs_per_frame,
            speed_vs_decode: (1.0 / secs_per_frame) / decode,
            ssim_road: ssim_road(dir, &truth, &s, 10)?,
            corner_err_px_median: percentile(&errs, 0.5),
            corner_err_px_p99: percentile(&errs, 0.99),
            share_under_1px: errs.iter().filter(|e| **e < 1.0).count() as f64
                / errs.len().max(1) as f64,
            failed_frames: s.failed_frames.len(),
        });
    }
    Ok(BenchReport {
        default: format!(
            "{}/{}",
            Method::Klt.name(),
            crate::stabilize::DEFAULT_DOWNSAMPLE
        ),
        decode_fps: decode,
        frames: truth.homographies.len(),
        methods,
    })
}

/// The table as text.
pub fn format_table(r: &BenchReport) -> String {
    let mut out = format!(
        "{} frames; decode-only {:.1} frames/s; default {}\n{:<10} {:>3} {:>10} {:>8} {:>9} {:>6} {:>9} {:>9} {:>7} {:>6}\n",
        r.frames,
        r.decode_fps,
        r.default,
        "method",
        "ds",
        "s/frame",
        "fps",
        "x decode",
        "SSIM",
        "med px",
        "p99 px",
        "<1px",
        "failed"
    );
    for m in &r.methods {
        out += &format!(
            "{:<10} {:>3} {:>10.4} {:>8.1} {:>9.2} {:>6.3} {:>9.3} {:>9.3} {:>6.1}% {:>6}\n",
            m.method,
            m.downsample,
            m.secs_per_frame,
            m.frames_per_sec,
            m.speed_vs_decode,
            m.ssim_road,
            m.corner_err_px_median,
            m.corner_err_px_p99,
            100.0 * m.share_under_1px,
            m.failed_frames
        );
    }
    out
}
