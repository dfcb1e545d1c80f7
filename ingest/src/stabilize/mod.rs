//! Stabilization: the homography `frame_from_ref` of every frame of a video, with a
//! quality score, in the layout of gt/homographies.csv so the two compare directly.
//!
//! - [`klt`]: the default aligner (reference corners tracked by pyramidal LK + MAGSAC).
//! - [`features`]: the paper's family (ORB/AKAZE/SIFT matching + ECC, and ECC alone).
//!
//! Decoding runs on its own thread, feeding the aligner through a bounded channel.

pub mod features;
pub mod klt;

use crate::video::{FrameSource, VideoError};
use anyhow::{Context, Result};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

pub use klt::{Alignment, KltAligner, KltConfig};

/// The default working resolution: frames down-sampled by 2.
pub const DEFAULT_DOWNSAMPLE: u32 = 2;

/// The stabilization methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Reference corners tracked by pyramidal Lucas–Kanade, MAGSAC + least-squares refit.
    Klt,
    /// The paper's policy with ORB (no SURF here): ECC from the last homography while its
    /// score holds, ORB matching to the reference when it drops.
    OrbEcc,
    /// The same policy with AKAZE features.
    AkazeEcc,
    /// The same policy with SIFT features.
    SiftEcc,
    /// ECC alone, each frame started from the previous frame's homography.
    Ecc,
    /// ORB matching to the reference on every frame, no ECC.
    Orb,
    /// SIFT matching to the reference on every frame, no ECC.
    Sift,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Klt => "klt",
            Method::OrbEcc => "orb-ecc",
            Method::AkazeEcc => "akaze-ecc",
            Method::SiftEcc => "sift-ecc",
            Method::Ecc => "ecc",
            Method::Orb => "orb",
            Method::Sift => "sift",
        }
    }
}

/// One aligner of any method. KLT keeps an ORB matcher to the reference in reserve: when
/// it loses lock (a jerk of the gimbal larger than LK's reach), ORB finds the frame again
/// and KLT retries from there.
enum Aligner {
    Klt(KltAligner, Box<features::FeatureAligner>),
    Features(features::FeatureAligner),
}

impl Aligner {
    fn new(
        method: Method,
        reference: &opencv::core::Mat,
        downsample: u32,
    ) -> opencv::Result<Aligner> {
        use features::{Detector, FeatureAligner, FeatureConfig};
        let f = |detector, ecc| FeatureConfig {
            detector,
            ecc,
            ecc_drop: 0.02,
            downsample,
        };
        Ok(match method {
            Method::Klt => Aligner::Klt(
                KltAligner::new(
                    reference,
                    KltConfig {
                        downsample,
                        ..KltConfig::default()
                    },
                )?,
                Box::new(FeatureAligner::new(
                    reference,
                    f(Some(Detector::Orb), false),
                )?),
            ),
            Method::OrbEcc => Aligner::Features(FeatureAligner::new(
                reference,
                f(Some(Detector::Orb), true),
            )?),
            Method::AkazeEcc => Aligner::Features(FeatureAligner::new(
                reference,
                f(Some(Detector::Akaze), true),
            )?),
            Method::SiftEcc => Aligner::Features(FeatureAligner::new(
                reference,
                f(Some(Detector::Sift), true),
            )?),
            Method::Ecc => Aligner::Features(FeatureAligner::new(reference, f(None, true))?),
            Method::Orb => Aligner::Features(FeatureAligner::new(
                reference,
                f(Some(Detector::Orb), false),
            )?),
            Method::Sift => Aligner::Features(FeatureAligner::new(
                reference,
                f(Some(Detector::Sift), false),
            )?),
        })
    }

    /// Aligns a frame already at the working resolution.
    fn align_working(&mut self, frame: &opencv::core::Mat) -> opencv::Result<Alignment> {
        match self {
            Aligner::Klt(klt, orb) => {
                let a = klt.align_working(frame)?;
                if a.ok {
                    return Ok(a);
                }
                let found = orb.align_working(frame)?;
                if !found.ok {
                    return Ok(a);
                }
                klt.reseed(&found.frame_from_ref);
                klt.align_working(frame)
            }
            Aligner::Features(a) => a.align_working(frame),
        }
    }
}

/// What a stabilization run produced.
#[derive(Debug, Clone)]
pub struct Stabilization {
    pub alignments: Vec<Alignment>,
    pub failed_frames: Vec<u32>,
    /// Wall time of the run, decoding included, s.
    pub elapsed_s: f64,
    pub width: u32,
    pub height: u32,
}

/// Aligns every frame of `video` to its frame 0.
pub fn stabilize_video(
    video: &Path,
    method: Method,
    downsample: u32,
    progress: impl FnMut(u64, u64),
) -> Result<Stabilization> {
    stabilize_video_sampled(video, method, downsample, 0, |_, _, _| Ok(()), progress)
}

/// Aligns every frame of `video` to its frame 0, handing about `samples` frames spread
/// evenly over the video (BGR, full resolution, frame 0 first; none when 0) with their
/// alignments to `on_sample`: the background model's samples come from the same
/// decoding pass. Frames that could not be aligned are not handed over.
pub fn stabilize_video_sampled(
    video: &Path,
    method: Method,
    downsample: u32,
    samples: usize,
    mut on_sample: impl FnMut(u32, &opencv::core::Mat, &Alignment) -> Result<()>,
    mut progress: impl FnMut(u64, u64),
) -> Result<Stabilization> {
    let t0 = Instant::now();
    let mut source = FrameSource::open(video)?;
    let info = source.info;
    let truncated_at_0 = || VideoError::Truncated {
        path: video.to_path_buf(),
        expected: info.frame_count,
        decoded: 0,
    };
    let first_bgr = source.next_bgr()?.ok_or_else(truncated_at_0)?;
    let first = gray(&first_bgr).map_err(|e| VideoError::Decode {
        path: video.to_path_buf(),
        source: e,
    })?;
    let downsample = downsample.max(1);
    let mut aligner = Aligner::new(method, &first, downsample)?;
    let stride = (samples > 0).then(|| (info.frame_count / samples as u64).max(1));
    type Item = (opencv::core::Mat, Option<opencv::core::Mat>);
    let (tx, rx) = std::sync::mpsc::sync_channel::<Item>(8);
    let decoder = std::thread::spawn(move || -> Result<(), VideoError> {
        let mut index = 0u64;
        while let Some(bgr) = source.next_bgr()? {
            index += 1;
            // Grey conversion and down-sampling here keep them off the aligner's thread.
            let f = gray(&bgr)
                .and_then(|g| klt::working(&g, downsample))
                .map_err(|e| VideoError::Decode {
                    path: source.path().to_path_buf(),
                    source: e,
                })?;
            let keep = stride.is_some_and(|k| index.is_multiple_of(k));
            if tx.send((f, keep.then_some(bgr))).is_err() {
                break;
            }
        }
        source.check_complete()
    });
    let identity = Alignment {
        frame_from_ref: urbanflow::geometry::Homography::identity(),
        score: 1.0,
        inliers: 0,
        rms_px: 0.0,
        ok: true,
    };
    if stride.is_some() {
        on_sample(0, &first_bgr, &identity)?;
    }
    drop(first_bgr);
    let mut alignments = vec![identity];
    let mut failed_frames = Vec::new();
    for (frame, bgr) in rx {
        let a = aligner.align_working(&frame)?;
        let index = alignments.len() as u32;
        if !a.ok {
            tracing::warn!(
                frame = index,
                "frame could not be aligned; flagged with score 0"
            );
            failed_frames.push(index);
        } else if let Some(bgr) = bgr {
            on_sample(index, &bgr, &a)?;
        }
        alignments.push(a);
        progress(alignments.len() as u64, info.frame_count);
    }
    decoder
        .join()
        .map_err(|_| anyhow::anyhow!("the decoder thread panicked"))??;
    Ok(Stabilization {
        alignments,
        failed_frames,
        elapsed_s: t0.elapsed().as_secs_f64(),
        width: info.width,
        height: info.height,
    })
}

fn gray(bgr: &opencv::core::Mat) -> opencv::Result<opencv::core::Mat> {
    let mut g = opencv::core::Mat::default();
    opencv::imgproc::cvt_color(bgr, &mut g, opencv::imgproc::COLOR_BGR2GRAY, 0)?;
    Ok(g)
}

/// Writes `frame,h11,…,h33,score` (frame_from_ref, as gt/homographies.csv); a failed
/// frame has score 0.
pub fn write_csv(path: &Path, s: &Stabilization) -> Result<()> {
    let tmp = path.with_extension("csv.tmp");
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?,
    );
    writeln!(w, "frame,h11,h12,h13,h21,h22,h23,h31,h32,h33,score")?;
    for (i, a) in s.alignments.iter().enumerate() {
        let h = a.frame_from_ref.to_row_major();
        write!(w, "{i}")?;
        for v in h {
            write!(w, ",{v}")?;
        }
        writeln!(w, ",{}", if a.ok { a.score } else { 0.0 })?;
    }
    w.flush()?;
    drop(w);
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
