//! Reading drone videos frame by frame with OpenCV's FFmpeg back-end, with clear errors
//! for the ways a file can be bad (missing, empty, not a video, truncated).

use opencv::core::Mat;
use opencv::prelude::*;
use opencv::{imgproc, videoio};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("video {0} does not exist")]
    Missing(PathBuf),
    #[error("video {0} is empty (0 bytes)")]
    Empty(PathBuf),
    #[error(
        "{0} is not a readable video (corrupt, truncated before its index, or an unsupported codec)"
    )]
    Unreadable(PathBuf),
    #[error(
        "video {path} is truncated: its container announces {expected} frames, only {decoded} decode"
    )]
    Truncated {
        path: PathBuf,
        expected: u64,
        decoded: u64,
    },
    #[error("decoding {path}: {source}")]
    Decode {
        path: PathBuf,
        #[source]
        source: opencv::Error,
    },
}

/// What the container says about a video.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VideoInfo {
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// The frame count the container announces (may be wrong for a damaged file).
    pub frame_count: u64,
}

/// CPU time this process has used so far (user + system, all threads), s; 0 where the
/// system does not say.
pub fn process_cpu_s() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return 0.0;
    }
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

/// A video opened for sequential decoding.
pub struct FrameSource {
    path: PathBuf,
    cap: videoio::VideoCapture,
    pub info: VideoInfo,
    decoded: u64,
}

impl FrameSource {
    pub fn open(path: &Path) -> Result<FrameSource, VideoError> {
        let meta = std::fs::metadata(path).map_err(|_| VideoError::Missing(path.to_path_buf()))?;
        if meta.len() == 0 {
            return Err(VideoError::Empty(path.to_path_buf()));
        }
        let cap =
            videoio::VideoCapture::from_file(path, videoio::CAP_FFMPEG).map_err(|source| {
                VideoError::Decode {
                    path: path.to_path_buf(),
                    source,
                }
            })?;
        if !cap.is_opened().unwrap_or(false) {
            return Err(VideoError::Unreadable(path.to_path_buf()));
        }
        let get = |p| cap.get(p).unwrap_or(0.0);
        let info = VideoInfo {
            width: get(videoio::CAP_PROP_FRAME_WIDTH) as u32,
            height: get(videoio::CAP_PROP_FRAME_HEIGHT) as u32,
            fps: get(videoio::CAP_PROP_FPS),
            frame_count: get(videoio::CAP_PROP_FRAME_COUNT).max(0.0) as u64,
        };
        if info.width == 0 || info.height == 0 {
            return Err(VideoError::Unreadable(path.to_path_buf()));
        }
        Ok(FrameSource {
            path: path.to_path_buf(),
            cap,
            info,
            decoded: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The next frame (BGR), `None` at the end.
    pub fn next_bgr(&mut self) -> Result<Option<Mat>, VideoError> {
        let mut frame = Mat::default();
        let ok = self
            .cap
            .read(&mut frame)
            .map_err(|source| VideoError::Decode {
                path: self.path.clone(),
                source,
            })?;
        if !ok || frame.empty() {
            return Ok(None);
        }
        self.decoded += 1;
        Ok(Some(frame))
    }

    /// The next frame as 8-bit grey, `None` at the end.
    pub fn next_gray(&mut self) -> Result<Option<Mat>, VideoError> {
        let Some(bgr) = self.next_bgr()? else {
            return Ok(None);
        };
        let mut gray = Mat::default();
        imgproc::cvt_color(&bgr, &mut gray, imgproc::COLOR_BGR2GRAY, 0).map_err(|source| {
            VideoError::Decode {
                path: self.path.clone(),
                source,
            }
        })?;
        Ok(Some(gray))
    }

    pub fn decoded(&self) -> u64 {
        self.decoded
    }

    /// At the end of the stream: an error when fewer frames decoded than announced
    /// (a few frames of slack: containers round their counts).
    pub fn check_complete(&self) -> Result<(), VideoError> {
        let expected = self.info.frame_count;
        if self.decoded == 0 || (expected > 0 && self.decoded + 2 < expected) {
            return Err(VideoError::Truncated {
                path: self.path.clone(),
                expected,
                decoded: self.decoded,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_process_cpu_time_grows_with_work() {
        let a = super::process_cpu_s();
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed().as_millis() < 60 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let b = super::process_cpu_s();
        assert!(a > 0.0 && b - a >= 0.03, "{a} -> {b}");
    }
}
