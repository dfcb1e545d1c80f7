//! Vehicle detection: every vehicle in every frame as an oriented box in reference-frame
//! pixels.
//!
//! - [`background`]: the empty-road background from stabilized samples.
//! - [`classical`]: the default detector, foreground blobs against that background.
//! - [`road`]: the road mask that drops what is found off the road.
//! - [`standing`]: vehicles that stood in the background before they drove off.
//! - [`files`]: the detections CSV, background and road mask a run leaves.
//!
//! [`detect_video`] runs it all on a video in two decoding passes: stabilization (which
//! also samples the background), then detection on every aligned frame. [`second_look`]
//! adds a third: the background again without the vehicles the tracks found, and
//! detection again.

pub mod background;
pub mod bitmask;
pub mod canvas;
pub mod classical;
pub mod export;
pub mod files;
pub mod onnx;
pub mod road;
pub mod standing;
pub mod tiles;

use crate::stabilize::{self, Method, Stabilization};
use crate::video::{FrameSource, VideoError};
use anyhow::{Context, Result};
use background::{Background, BackgroundBuilder, BackgroundConfig, KeptSamples, RebuildConfig};
use canvas::Canvas;
use classical::{ClassicalConfig, ClassicalDetector};
use opencv::core::Mat;
use std::path::{Path, PathBuf};
use std::time::Instant;
use urbanflow::detection::Detection;

/// Which detector runs on the frames.
#[derive(Debug, Clone, PartialEq)]
pub enum DetectorChoice {
    /// The embedded default: foreground against the background model.
    Classical,
    /// An ONNX model (axis-aligned boxes).
    Onnx {
        path: PathBuf,
        cfg: onnx::OnnxConfig,
    },
}

impl DetectorChoice {
    /// `classical` or the path of an `.onnx` file.
    pub fn parse(s: &str) -> DetectorChoice {
        if s == "classical" {
            DetectorChoice::Classical
        } else {
            DetectorChoice::Onnx {
                path: PathBuf::from(s),
                cfg: onnx::OnnxConfig::default(),
            }
        }
    }

    pub fn name(&self) -> String {
        match self {
            DetectorChoice::Classical => "classical".into(),
            DetectorChoice::Onnx { path, .. } => path.display().to_string(),
        }
    }
}

/// How to detect the vehicles of a video.
#[derive(Debug, Clone)]
pub struct DetectOptions {
    pub detector: DetectorChoice,
    pub method: Method,
    pub downsample: u32,
    pub background: BackgroundConfig,
    pub classical: ClassicalConfig,
    /// A road mask image (reference-frame pixels); from the traffic's motion when absent.
    pub road_mask: Option<PathBuf>,
    /// A background image to use instead of the one built from the samples (e.g. the
    /// empty scene a generator wrote, to measure the detector apart from the background).
    pub background_image: Option<PathBuf>,
    /// Keep the background's samples for [`second_look`] (about 420 MB at 1080p).
    pub keep_samples: bool,
    /// Threads that run the classical detector, each with its own detector on the frames
    /// it takes from the queue (at least one; [`DEFAULT_THREADS`]). The detections do not
    /// depend on it: each frame is detected on its own, and they are sorted by frame.
    /// ([`DetectOptions::set_threads`] sets it and the background's together.)
    pub threads: usize,
}

/// Threads of the detection pass and of the background model unless told otherwise: the
/// two cores of the machine the defaults were measured on.
pub const DEFAULT_THREADS: usize = 2;

impl DetectOptions {
    /// The detection pass and the background model on `n` threads each.
    pub fn set_threads(&mut self, n: usize) {
        self.threads = n;
        self.background.threads = n;
    }

    pub fn new(m_per_px: f64) -> Self {
        DetectOptions {
            detector: DetectorChoice::Classical,
            method: Method::Klt,
            downsample: stabilize::DEFAULT_DOWNSAMPLE,
            background: BackgroundConfig::default(),
            classical: ClassicalConfig::new(m_per_px),
            road_mask: None,
            background_image: None,
            keep_samples: false,
            threads: DEFAULT_THREADS,
        }
    }
}

/// Wall time of each stage, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Decoding and aligning every frame, with the background's samples.
    pub stabilize_s: f64,
    pub background_s: f64,
    /// Decoding again and detecting in every aligned frame.
    pub detect_s: f64,
    /// CPU time of the process (user + system, every thread) in each of the three, s:
    /// divided by the wall time, how many cores the stage kept busy.
    pub stabilize_cpu_s: f64,
    pub background_cpu_s: f64,
    pub detect_cpu_s: f64,
    /// The second look ([`second_look`]): the background again and detection again,
    /// wall and CPU time (0 when there was none).
    pub second_look_s: f64,
    pub second_look_cpu_s: f64,
}

impl StageTimes {
    pub fn total_s(&self) -> f64 {
        self.stabilize_s + self.background_s + self.detect_s + self.second_look_s
    }
}

/// What detection on a video produced.
pub struct VideoDetections {
    pub detections: Vec<Detection>,
    pub stabilization: Stabilization,
    /// On the canvas that covers every frame (its `to_mat` is the reference frame's part).
    pub background: Background,
    /// 255 on the road, reference-frame pixels.
    pub road_mask: Mat,
    /// Frames detection ran on (the aligned ones).
    pub frames_detected: u64,
    pub times: StageTimes,
    /// The background's samples, when kept for a second look.
    pub kept: Option<KeptSamples>,
    /// The road mask on the canvas, as the detector reads it.
    road_on_canvas: Mat,
}

/// Axis-aligned boxes in frame pixels as detections in the reference frame (the box's
/// extent mapped there), those centred off the road (a mask on `canvas`) dropped.
fn axis_detections(
    frame: u32,
    boxes: &[onnx::AxisBox],
    ref_from_frame: &urbanflow::geometry::Homography,
    road_mask: &Mat,
    canvas: &Canvas,
) -> Result<Vec<Detection>> {
    use opencv::prelude::*;
    use urbanflow::geometry::Vec2;
    let mut out = Vec::new();
    for b in boxes {
        let corners = [(b.x0, b.y0), (b.x1, b.y0), (b.x1, b.y1), (b.x0, b.y1)]
            .map(|(x, y)| ref_from_frame.apply(Vec2::new(x as f64, y as f64)));
        let Some(c) = corners.iter().copied().collect::<Option<Vec<Vec2>>>() else {
            continue;
        };
        let (x0, x1) = c
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.x), b.max(p.x)));
        let (y0, y1) = c
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.y), b.max(p.y)));
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (xi, yi) = (
            (cx - canvas.origin_x as f64).round() as i32,
            (cy - canvas.origin_y as f64).round() as i32,
        );
        if xi < 0 || yi < 0 || xi >= road_mask.cols() || yi >= road_mask.rows() {
            continue;
        }
        if *road_mask.at_2d::<u8>(yi, xi)? == 0 {
            continue;
        }
        let (w, h) = (x1 - x0, y1 - y0);
        let (axis, length, width) = if w >= h {
            (0.0, w, h)
        } else {
            (std::f64::consts::FRAC_PI_2, h, w)
        };
        out.push(Detection {
            frame,
            x_ref_px: cx,
            y_ref_px: cy,
            axis_ref_rad: axis,
            length_px: length,
            width_px: width,
            score: b.score,
            class: b.class,
            truncated: false,
            axis_aligned: true,
        });
    }
    Ok(out)
}

/// How far the canvas may grow beyond the reference frame on each side, as a share of
/// the frame's size.
const MAX_CANVAS_MARGIN: f64 = 0.1;

/// Progress of a long stage: (stage name, done, total).
pub type Progress<'a> = &'a mut dyn FnMut(&str, u64, u64);

/// Stabilizes `video`, builds its background and road mask, and detects the vehicles of
/// every aligned frame.
pub fn detect_video(
    video: &Path,
    opts: &DetectOptions,
    progress: Progress,
) -> Result<VideoDetections> {
    let t0 = Instant::now();
    let c0 = crate::video::process_cpu_s();
    let info = FrameSource::open(video)?.info;
    // A bad model file fails before the long passes.
    let mut model = match &opts.detector {
        DetectorChoice::Classical => None,
        DetectorChoice::Onnx { path, cfg } => {
            Some(Box::new(onnx::OnnxDetector::open(path, cfg.clone())?))
        }
    };
    let (w, h) = (info.width as usize, info.height as usize);
    let mut builder = BackgroundBuilder::new(w, h, opts.background.clone());
    let stabilization = stabilize::stabilize_video_sampled(
        video,
        opts.method,
        opts.downsample,
        BackgroundBuilder::sample_count(&opts.background, info.frame_count, info.fps, w, h),
        |index, bgr, a| {
            let ref_from_frame = a
                .frame_from_ref
                .inverse()
                .context("a stabilized homography is singular")?;
            builder.add(index, bgr, &ref_from_frame)?;
            Ok(())
        },
        |done, total| progress("stabilize", done, total),
    )?;
    let t1 = Instant::now();
    let c1 = crate::video::process_cpu_s();
    // The canvas covers every aligned frame: a drifting drone shows ground beyond the
    // reference frame's border.
    let ref_from_frames: Vec<urbanflow::geometry::Homography> = stabilization
        .alignments
        .iter()
        .filter(|a| a.ok)
        .filter_map(|a| a.frame_from_ref.inverse())
        .collect();
    let canvas = Canvas::covering(w, h, &ref_from_frames, MAX_CANVAS_MARGIN);
    drop(ref_from_frames);
    tracing::info!(
        origin_x = canvas.origin_x,
        origin_y = canvas.origin_y,
        width = canvas.width,
        height = canvas.height,
        "canvas covering every aligned frame"
    );
    let (mut background, kept) = builder.build_keeping(canvas, opts.keep_samples)?;
    if let Some(p) = &opts.background_image {
        background.replace_image(p)?;
    }
    let road_mask = match &opts.road_mask {
        Some(p) => canvas.pad(&road::from_png(p, w, h)?)?,
        None => road::from_motion(&background, opts.classical.m_per_px)?,
    };
    let t2 = Instant::now();
    let c2 = crate::video::process_cpu_s();
    tracing::info!(
        samples = background.n_samples,
        restored_px = background.pixels_restored,
        "background built"
    );
    let (detections, frames_detected) = detect_frames(
        video,
        &stabilization,
        &background,
        &road_mask,
        opts,
        model.as_deref_mut(),
        progress,
    )?;
    let t3 = Instant::now();
    let c3 = crate::video::process_cpu_s();
    Ok(VideoDetections {
        detections,
        stabilization,
        background,
        road_mask: canvas.crop(&road_mask)?,
        frames_detected,
        times: StageTimes {
            stabilize_s: (t1 - t0).as_secs_f64(),
            background_s: (t2 - t1).as_secs_f64(),
            detect_s: (t3 - t2).as_secs_f64(),
            stabilize_cpu_s: c1 - c0,
            background_cpu_s: c2 - c1,
            detect_cpu_s: c3 - c2,
            second_look_s: 0.0,
            second_look_cpu_s: 0.0,
        },
        kept,
        road_on_canvas: road_mask,
    })
}

/// Looks at the video again: the background built anew from its kept samples with the
/// vehicles found the first time left out (`vehicles(frame)`: their polygons in that
/// frame, reference-frame pixels), then every frame detected against it. A vehicle
/// that waited in the first background (one waiting most of the recording, or several
/// of one colour waiting on one spot in turn) is then seen while it waits, and leaves
/// no ghost when it goes. Needs the samples kept ([`DetectOptions::keep_samples`]);
/// the ONNX detector does not read the background and is not run again.
pub fn second_look(
    video: &Path,
    run: &mut VideoDetections,
    vehicles: &dyn Fn(u32) -> Vec<Vec<urbanflow::geometry::Vec2>>,
    opts: &DetectOptions,
    progress: Progress,
) -> Result<()> {
    let kept = run
        .kept
        .take()
        .context("a second look needs the background's samples kept")?;
    if opts.detector != DetectorChoice::Classical {
        return Ok(());
    }
    let (t0, c0) = (Instant::now(), crate::video::process_cpu_s());
    let canvas = run.background.canvas;
    let to_canvas = canvas.canvas_from_ref();
    let on_canvas = |frame: u32| {
        vehicles(frame)
            .into_iter()
            .map(|poly| poly.iter().filter_map(|&p| to_canvas.apply(p)).collect())
            .collect()
    };
    let background = kept.rebuild(&on_canvas, &run.background, &RebuildConfig::default())?;
    let (detections, frames_detected) = detect_frames(
        video,
        &run.stabilization,
        &background,
        &run.road_on_canvas,
        opts,
        None,
        progress,
    )?;
    run.detections = detections;
    run.frames_detected = frames_detected;
    run.background = background;
    run.times.second_look_s = t0.elapsed().as_secs_f64();
    run.times.second_look_cpu_s = crate::video::process_cpu_s() - c0;
    Ok(())
}

/// The vehicles of every aligned frame of `video` against `background` (the road mask
/// on its canvas), decoded on one thread, detected on `opts.threads` (or by the ONNX
/// `model`), with the vehicles that stood in the background before they drove off
/// added; and how many frames were detected.
fn detect_frames(
    video: &Path,
    stabilization: &Stabilization,
    background: &Background,
    road_mask: &Mat,
    opts: &DetectOptions,
    model: Option<&mut onnx::OnnxDetector>,
    progress: Progress,
) -> Result<(Vec<Detection>, u64)> {
    let canvas = background.canvas;
    let (w, h) = (stabilization.width as usize, stabilization.height as usize);
    let mut source = FrameSource::open(video)?;
    let total = stabilization.alignments.len() as u64;
    let (tx, rx) = std::sync::mpsc::sync_channel::<(usize, Mat)>(4);
    let decoder = std::thread::spawn(move || -> Result<(), VideoError> {
        let mut i = 0usize;
        while let Some(f) = source.next_bgr()? {
            if tx.send((i, f)).is_err() {
                break;
            }
            i += 1;
        }
        Ok(())
    });
    let registration = |i: usize| -> Result<Option<urbanflow::geometry::Homography>> {
        match stabilization.alignments.get(i) {
            Some(a) if a.ok => Ok(Some(
                a.frame_from_ref
                    .inverse()
                    .context("a stabilized homography is singular")?,
            )),
            _ => Ok(None),
        }
    };
    let mut detections = Vec::new();
    let mut frames_detected = 0u64;
    match model {
        Some(m) => {
            // One session, frame after frame (ONNX Runtime uses the cores itself).
            for (i, frame) in rx.iter() {
                if let Some(ref_from_frame) = registration(i)? {
                    let boxes = m.detect(&frame)?;
                    detections.extend(axis_detections(
                        i as u32,
                        &boxes,
                        &ref_from_frame,
                        road_mask,
                        &canvas,
                    )?);
                    frames_detected += 1;
                }
                progress("detect", i as u64 + 1, total);
            }
        }
        None => {
            // Workers taking the frames in turn, each with its own detector.
            let rx = std::sync::Mutex::new(rx);
            // (frame, its detections; None when the frame could not be aligned)
            let (out_tx, out_rx) = std::sync::mpsc::channel::<(usize, Option<Vec<Detection>>)>();
            let result: Result<()> = std::thread::scope(|sc| {
                let mut workers = Vec::new();
                for _ in 0..opts.threads.max(1) {
                    let detector = ClassicalDetector::new(
                        background,
                        Some(road_mask),
                        opts.classical.clone(),
                    )?;
                    let (rx, out_tx, registration) = (&rx, out_tx.clone(), &registration);
                    workers.push(sc.spawn(move || -> Result<()> {
                        loop {
                            let next = rx.lock().expect("frame queue").recv();
                            let Ok((i, frame)) = next else {
                                return Ok(());
                            };
                            let found = match registration(i)? {
                                Some(h) => Some(detector.detect(i as u32, &frame, &h)?),
                                None => None,
                            };
                            let _ = out_tx.send((i, found));
                        }
                    }));
                }
                drop(out_tx);
                let mut done = 0u64;
                for (_, found) in out_rx.iter() {
                    if let Some(found) = found {
                        frames_detected += 1;
                        detections.extend(found);
                    }
                    done += 1;
                    progress("detect", done, total);
                }
                for w in workers {
                    w.join()
                        .map_err(|_| anyhow::anyhow!("a detector thread panicked"))??;
                }
                Ok(())
            });
            result?;
            detections.sort_by_key(|d| d.frame);
            let cfg = standing::StandingConfig::new(opts.classical.m_per_px);
            let added = standing::backfill(
                &mut detections,
                &|f| registration(f as usize).is_ok_and(|h| h.is_some()),
                &|d| standing::background_vehicle_share(background, d, cfg.vehicle_levels),
                &|g, d| {
                    stabilization.alignments.get(g as usize).map_or(0, |a| {
                        standing::corners_in_frame(d, &a.frame_from_ref, w, h)
                    })
                },
                &cfg,
            );
            tracing::info!(boxes = added, "vehicles standing before they drove off");
        }
    }
    decoder
        .join()
        .map_err(|_| anyhow::anyhow!("the decoder thread panicked"))??;
    Ok((detections, frames_detected))
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{self, Scalar, Size};
    use opencv::prelude::*;
    use urbanflow::geometry::Homography;
    use urbanflow::types::VehicleClass;

    #[test]
    fn axis_aligned_boxes_land_in_the_reference_frame() {
        let mut road =
            Mat::new_size_with_default(Size::new(200, 100), core::CV_8UC1, Scalar::all(0.0))
                .unwrap();
        // Road on the left half only.
        for y in 0..100 {
            for x in 0..100 {
                *road.at_2d_mut::<u8>(y, x).unwrap() = 255;
            }
        }
        let b = |x0: f32, y0: f32, x1: f32, y1: f32| onnx::AxisBox {
            x0,
            y0,
            x1,
            y1,
            score: 0.8,
            class: VehicleClass::Car,
        };
        // The frame is the reference shifted 5 px right: ref = frame + (5, 0).
        let ref_from_frame = Homography::translation(5.0, 0.0);
        let boxes = [
            b(10.0, 20.0, 56.0, 38.0),
            b(40.0, 10.0, 58.0, 56.0),
            b(150.0, 10.0, 170.0, 20.0),
        ];
        let d = axis_detections(
            4,
            &boxes,
            &ref_from_frame,
            &road,
            &Canvas::reference(200, 100),
        )
        .unwrap();
        assert_eq!(d.len(), 2, "the one off the road is dropped");
        assert_eq!((d[0].x_ref_px, d[0].y_ref_px), (38.0, 29.0));
        assert_eq!(
            (d[0].length_px, d[0].width_px, d[0].axis_ref_rad),
            (46.0, 18.0, 0.0)
        );
        assert!((d[1].axis_ref_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(d.iter().all(|d| d.axis_aligned && d.frame == 4));
    }
}
