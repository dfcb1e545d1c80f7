//! The paper's family of aligners: features matched against the reference frame (ORB,
//! AKAZE or SIFT; Debian's OpenCV has no SURF) with a MAGSAC homography, optionally
//! refined by ECC (`findTransformECC`, homography motion) at the working resolution, and
//! the paper's policy: re-use the last ECC homography as the start while the ECC score
//! stays above a threshold, re-match features when it drops. Plain chained ECC (the
//! paper's "ECC alone") is the same aligner with feature matching only on frame 1.

use super::klt::{Alignment, scale_h, working};
use crate::cvmat::{homography_from_mat, mat_from_homography};
use opencv::core::{self, KeyPoint, Mat, Point2f, Ptr, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{calib3d, features2d, video};
use urbanflow::geometry::Homography;

/// Which feature detector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Detector {
    Orb,
    Akaze,
    Sift,
}

enum Extractor {
    Orb(Ptr<features2d::ORB>),
    Akaze(Ptr<features2d::AKAZE>),
    Sift(Ptr<features2d::SIFT>),
}

impl Extractor {
    fn new(d: Detector) -> opencv::Result<Self> {
        Ok(match d {
            Detector::Orb => Extractor::Orb(features2d::ORB::create(
                4000,
                1.2,
                8,
                31,
                0,
                2,
                features2d::ORB_ScoreType::HARRIS_SCORE,
                31,
                12,
            )?),
            Detector::Akaze => Extractor::Akaze(features2d::AKAZE::create_def()?),
            Detector::Sift => Extractor::Sift(features2d::SIFT::create(4000, 3, 0.04, 10.0, 1.6)?),
        })
    }

    fn extract(&mut self, img: &Mat) -> opencv::Result<(Vector<KeyPoint>, Mat)> {
        let mut kps = Vector::new();
        let mut desc = Mat::default();
        let none = core::no_array();
        match self {
            Extractor::Orb(x) => x.detect_and_compute(img, &none, &mut kps, &mut desc, false)?,
            Extractor::Akaze(x) => x.detect_and_compute(img, &none, &mut kps, &mut desc, false)?,
            Extractor::Sift(x) => x.detect_and_compute(img, &none, &mut kps, &mut desc, false)?,
        }
        Ok((kps, desc))
    }

    fn norm(&self) -> i32 {
        match self {
            Extractor::Sift(_) => core::NORM_L2,
            _ => core::NORM_HAMMING,
        }
    }
}

/// Settings of the feature/ECC aligner.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureConfig {
    /// `None`: ECC alone, chained from the previous frame (features only on frame 1).
    pub detector: Option<Detector>,
    /// Refine with ECC.
    pub ecc: bool,
    /// Re-match features when the ECC correlation falls this far below its value on the
    /// last frame that was matched (the paper's threshold, made relative so that sensor
    /// noise, which caps the correlation, does not force a re-match on every frame).
    pub ecc_drop: f64,
    pub downsample: u32,
}

pub struct FeatureAligner {
    cfg: FeatureConfig,
    extractor: Extractor,
    reference_f32: Mat,
    ref_kps: Vector<KeyPoint>,
    ref_desc: Mat,
    /// The last good registration, at the working resolution, and its ECC score; the
    /// score on the last frame whose start came from feature matching.
    last: Homography,
    last_cc: f64,
    anchor_cc: f64,
    frames_seen: u64,
}

impl FeatureAligner {
    pub fn new(reference_gray: &Mat, cfg: FeatureConfig) -> opencv::Result<Self> {
        let reference = working(reference_gray, cfg.downsample)?;
        let mut reference_f32 = Mat::default();
        reference.convert_to(&mut reference_f32, core::CV_32F, 1.0, 0.0)?;
        let mut extractor = Extractor::new(cfg.detector.unwrap_or(Detector::Orb))?;
        let (ref_kps, ref_desc) = extractor.extract(&reference)?;
        Ok(FeatureAligner {
            cfg,
            extractor,
            reference_f32,
            ref_kps,
            ref_desc,
            last: Homography::identity(),
            last_cc: 1.0,
            anchor_cc: 1.0,
            frames_seen: 0,
        })
    }

    fn failed(&self) -> Alignment {
        Alignment::failed(&self.last, self.cfg.downsample)
    }

    /// Features of `frame` matched to the reference: a MAGSAC homography and its inliers.
    fn match_features(&mut self, frame: &Mat) -> opencv::Result<Option<(Homography, usize)>> {
        let (kps, desc) = self.extractor.extract(frame)?;
        if kps.len() < 8 || self.ref_kps.len() < 8 {
            return Ok(None);
        }
        let matcher = features2d::BFMatcher::new(self.extractor.norm(), false)?;
        let mut knn = Vector::<Vector<core::DMatch>>::new();
        matcher.knn_train_match(&self.ref_desc, &desc, &mut knn, 2, &core::no_array(), false)?;
        let (mut src, mut dst) = (Vector::<Point2f>::new(), Vector::<Point2f>::new());
        for m in knn.iter() {
            if m.len() == 2 {
                let (a, b) = (m.get(0)?, m.get(1)?);
                if a.distance < 0.8 * b.distance {
                    src.push(self.ref_kps.get(a.query_idx as usize)?.pt());
                    dst.push(kps.get(a.train_idx as usize)?.pt());
                }
            }
        }
        if src.len() < 8 {
            return Ok(None);
        }
        let mut mask = Mat::default();
        let h = calib3d::find_homography(&src, &dst, &mut mask, calib3d::USAC_MAGSAC, 1.5)?;
        let inliers = core::count_non_zero(&mask).unwrap_or(0) as usize;
        Ok(homography_from_mat(&h)?
            .filter(|_| inliers >= 12)
            .map(|h| (h.normalized(), inliers)))
    }

    /// ECC from `start`: the refined homography and its correlation.
    fn ecc(&self, frame: &Mat, start: &Homography) -> opencv::Result<Option<(Homography, f64)>> {
        let mut f32 = Mat::default();
        frame.convert_to(&mut f32, core::CV_32F, 1.0, 0.0)?;
        let mut warp = Mat::default();
        mat_from_homography(start)?.convert_to(&mut warp, core::CV_32F, 1.0, 0.0)?;
        let criteria =
            TermCriteria::new(core::TermCriteria_COUNT + core::TermCriteria_EPS, 50, 1e-5)?;
        match video::find_transform_ecc(
            &self.reference_f32,
            &f32,
            &mut warp,
            video::MOTION_HOMOGRAPHY,
            criteria,
            &core::no_array(),
            5,
        ) {
            Ok(cc) => Ok(homography_from_mat(&warp)?.map(|h| (h.normalized(), cc))),
            Err(_) => Ok(None), // ECC did not converge
        }
    }

    pub fn align(&mut self, frame_gray: &Mat) -> opencv::Result<Alignment> {
        self.align_working(&working(frame_gray, self.cfg.downsample)?)
    }

    /// Registers a frame already down-sampled to the working resolution.
    pub fn align_working(&mut self, frame: &Mat) -> opencv::Result<Alignment> {
        self.frames_seen += 1;
        let mut start = self.last;
        let mut inliers = 0;
        let use_features = match self.cfg.detector {
            None => self.frames_seen == 1,
            Some(_) => {
                !self.cfg.ecc
                    || self.last_cc < self.anchor_cc - self.cfg.ecc_drop
                    || self.frames_seen == 1
            }
        };
        if use_features {
            match self.match_features(frame)? {
                Some((h, n)) => {
                    start = h;
                    inliers = n;
                }
                None if !self.cfg.ecc => return Ok(self.failed()),
                None => {}
            }
        }
        let (h, score) = if self.cfg.ecc {
            match self.ecc(frame, &start)? {
                Some((h, cc)) if cc > 0.3 => (h, cc),
                _ => return Ok(self.failed()),
            }
        } else {
            (start, inliers as f64 / self.ref_kps.len().max(1) as f64)
        };
        self.last = h;
        self.last_cc = if self.cfg.ecc { score } else { 1.0 };
        if use_features {
            self.anchor_cc = self.last_cc;
        }
        Ok(Alignment {
            frame_from_ref: scale_h(&h, self.cfg.downsample as f64),
            score,
            inliers,
            rms_px: f64::NAN,
            ok: true,
        })
    }
}
