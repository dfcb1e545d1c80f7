//! The default aligner: corners picked once on the reference frame are tracked straight
//! into each frame (pyramidal Lucas–Kanade, seeded by the previous frame's homography),
//! then a robust homography (MAGSAC) is refitted by least squares on its inliers.
//!
//! Every frame is registered to the one reference, so error never accumulates; moving
//! vehicles are outliers to MAGSAC; a brightness/contrast normalisation against the
//! reference keeps LK's constant-brightness assumption under the drone's exposure drift.

use crate::cvmat::{homography_from_mat, mat_from_homography};
use opencv::core::{self, Mat, Point2f, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgproc, video};
use urbanflow::geometry::{Homography, Vec2};

/// Tuning of the corner tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct KltConfig {
    /// Corners tracked from the reference frame.
    pub n_points: i32,
    /// Lucas–Kanade window, px (at the working resolution). LK moves the window by a
    /// translation only, while each frame is registered straight to the reference,
    /// turned and scaled a little by the drone's drift: a small window holds that
    /// model better (9 px at half resolution: median corner error 0.10 px on four_way
    /// against 0.16 px with 15, and 30% less time).
    pub window_px: i32,
    /// Pyramid levels above the working resolution.
    pub pyramid_levels: i32,
    /// Process frames down-sampled by this factor (1 = full resolution).
    pub downsample: u32,
    /// MAGSAC inlier threshold, px at the working resolution.
    pub inlier_px: f64,
}

impl Default for KltConfig {
    fn default() -> Self {
        KltConfig {
            n_points: 1000,
            window_px: 9,
            pyramid_levels: 2,
            downsample: 1,
            inlier_px: 1.0,
        }
    }
}

/// The registration of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    /// Maps reference pixels to this frame's pixels (full resolution).
    pub frame_from_ref: Homography,
    /// Share of the reference corners that support the homography, 0..1; 0 when failed.
    pub score: f64,
    pub inliers: usize,
    /// RMS reprojection error of the inliers, px (full resolution).
    pub rms_px: f64,
    /// False when the frame could not be aligned (then `frame_from_ref` is the last
    /// good one, a prediction only).
    pub ok: bool,
}

impl Alignment {
    /// A frame that could not be aligned: flagged, carrying the last good registration
    /// (given at the working resolution of `downsample`) as a prediction only.
    pub fn failed(last_working: &Homography, downsample: u32) -> Alignment {
        Alignment {
            frame_from_ref: scale_h(last_working, downsample as f64),
            score: 0.0,
            inliers: 0,
            rms_px: f64::NAN,
            ok: false,
        }
    }
}

pub struct KltAligner {
    cfg: KltConfig,
    /// The reference's pyramid with its derivatives, built once (LK would rebuild it
    /// for every frame).
    reference: Vector<Mat>,
    ref_pts: Vector<Point2f>,
    ref_mean: f64,
    ref_std: f64,
    /// The last good registration, at the working resolution.
    last: Homography,
    size: Size,
}

pub(crate) fn scale_h(h: &Homography, k: f64) -> Homography {
    // H at a resolution scaled by k: S·H·S⁻¹ with S = diag(k, k, 1).
    let s = Homography(nalgebra::Matrix3::new(
        k, 0.0, 0.0, 0.0, k, 0.0, 0.0, 0.0, 1.0,
    ));
    let s_inv = Homography(nalgebra::Matrix3::new(
        1.0 / k,
        0.0,
        0.0,
        0.0,
        1.0 / k,
        0.0,
        0.0,
        0.0,
        1.0,
    ));
    s.compose(h).compose(&s_inv).normalized()
}

pub(crate) fn working(gray: &Mat, downsample: u32) -> opencv::Result<Mat> {
    if downsample <= 1 {
        return gray.try_clone();
    }
    let mut out = Mat::default();
    let k = 1.0 / downsample as f64;
    imgproc::resize(gray, &mut out, Size::new(0, 0), k, k, imgproc::INTER_AREA)?;
    Ok(out)
}

fn mean_std(img: &Mat) -> opencv::Result<(f64, f64)> {
    let (mut m, mut s) = (Mat::default(), Mat::default());
    core::mean_std_dev(img, &mut m, &mut s, &core::no_array())?;
    Ok((*m.at_2d::<f64>(0, 0)?, *s.at_2d::<f64>(0, 0)?))
}

impl KltAligner {
    /// Prepares the tracker on the reference frame (8-bit grey, full resolution).
    pub fn new(reference_gray: &Mat, cfg: KltConfig) -> opencv::Result<Self> {
        let reference = working(reference_gray, cfg.downsample)?;
        let mut ref_pts = Vector::<Point2f>::new();
        let min_dist = (12.0 / cfg.downsample as f64).max(4.0);
        imgproc::good_features_to_track(
            &reference,
            &mut ref_pts,
            cfg.n_points,
            0.01,
            min_dist,
            &core::no_array(),
            7,
            false,
            0.04,
        )?;
        let (ref_mean, ref_std) = mean_std(&reference)?;
        let size = reference.size()?;
        let mut pyramid = Vector::<Mat>::new();
        video::build_optical_flow_pyramid(
            &reference,
            &mut pyramid,
            Size::new(cfg.window_px, cfg.window_px),
            cfg.pyramid_levels,
            true,
            core::BORDER_REFLECT_101,
            core::BORDER_CONSTANT,
            true,
        )?;
        Ok(KltAligner {
            cfg,
            reference: pyramid,
            ref_pts,
            ref_mean,
            ref_std,
            last: Homography::identity(),
            size,
        })
    }

    fn failed(&self) -> Alignment {
        Alignment::failed(&self.last, self.cfg.downsample)
    }

    /// Registers one frame (8-bit grey, full resolution) to the reference.
    pub fn align(&mut self, frame_gray: &Mat) -> opencv::Result<Alignment> {
        self.align_working(&working(frame_gray, self.cfg.downsample)?)
    }

    /// Starts the next frame from `frame_from_ref` (full resolution), e.g. after a
    /// feature matcher found a frame that LK lost.
    pub fn reseed(&mut self, frame_from_ref: &Homography) {
        self.last = scale_h(frame_from_ref, 1.0 / self.cfg.downsample as f64);
    }

    /// Registers a frame already down-sampled to the working resolution (the decoder
    /// thread does that, off the aligner's critical path).
    pub fn align_working(&mut self, frame: &Mat) -> opencv::Result<Alignment> {
        let (mean, std) = mean_std(frame)?;
        if std < 2.0 || self.ref_pts.len() < 20 {
            return Ok(self.failed()); // blank frame (or a reference with nothing to track)
        }
        let alpha = self.ref_std / std;
        let mut norm = Mat::default();
        frame.convert_to(&mut norm, core::CV_8U, alpha, self.ref_mean - mean * alpha)?;

        let mut next = Vector::<Point2f>::new();
        core::perspective_transform(&self.ref_pts, &mut next, &mat_from_homography(&self.last)?)?;
        let (mut status, mut err) = (Vector::<u8>::new(), Vector::<f32>::new());
        let criteria =
            TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 20, 0.01)?;
        let win = Size::new(self.cfg.window_px, self.cfg.window_px);
        video::calc_optical_flow_pyr_lk(
            &self.reference,
            &norm,
            &self.ref_pts,
            &mut next,
            &mut status,
            &mut err,
            win,
            self.cfg.pyramid_levels,
            criteria,
            video::OPTFLOW_USE_INITIAL_FLOW,
            1e-4,
        )?;
        let (w, h) = (self.size.width as f32, self.size.height as f32);
        let (mut src, mut dst) = (Vector::<Point2f>::new(), Vector::<Point2f>::new());
        for i in 0..self.ref_pts.len() {
            let q = next.get(i)?;
            if status.get(i)? == 1 && q.x >= 0.0 && q.y >= 0.0 && q.x < w && q.y < h {
                src.push(self.ref_pts.get(i)?);
                dst.push(q);
            }
        }
        if src.len() < 20 {
            return Ok(self.failed());
        }
        let mut mask = Mat::default();
        let robust = calib3d::find_homography(
            &src,
            &dst,
            &mut mask,
            calib3d::USAC_MAGSAC,
            self.cfg.inlier_px,
        )?;
        let Some(_) = homography_from_mat(&robust)? else {
            return Ok(self.failed());
        };
        let (mut isrc, mut idst) = (Vector::<Point2f>::new(), Vector::<Point2f>::new());
        for i in 0..src.len() {
            if *mask.at::<u8>(i as i32)? != 0 {
                isrc.push(src.get(i)?);
                idst.push(dst.get(i)?);
            }
        }
        let min_inliers = 20.max(self.ref_pts.len() / 8);
        if isrc.len() < min_inliers {
            return Ok(self.failed());
        }
        let refit = calib3d::find_homography(&isrc, &idst, &mut Mat::default(), 0, 0.0)?;
        let Some(hw) = homography_from_mat(&refit)? else {
            return Ok(self.failed());
        };
        let hw = hw.normalized();
        let mut sq = 0.0;
        for i in 0..isrc.len() {
            let (p, q) = (isrc.get(i)?, idst.get(i)?);
            if let Some(r) = hw.apply(Vec2::new(p.x as f64, p.y as f64)) {
                sq += (r - Vec2::new(q.x as f64, q.y as f64)).norm_squared();
            }
        }
        let rms = (sq / isrc.len() as f64).sqrt() * self.cfg.downsample as f64;
        if rms > 1.5 {
            return Ok(self.failed());
        }
        self.last = hw;
        Ok(Alignment {
            frame_from_ref: scale_h(&hw, self.cfg.downsample as f64),
            score: isrc.len() as f64 / self.ref_pts.len() as f64,
            inliers: isrc.len(),
            rms_px: rms,
            ok: true,
        })
    }
}
