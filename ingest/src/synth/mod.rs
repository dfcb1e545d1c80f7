//! The synthetic drone world: a signalized intersection seen from a drifting, shaking
//! drone, rendered to an MP4 with exact ground truth (shared/truth-format.md).
//!
//! - [`scenario`]: the named worlds (layout, camera, signals, demand).
//! - [`layout`]: arms, lanes and routes in metres.
//! - [`signal`]: the fixed-time signal plan.
//! - [`traffic`]: the microsimulation (IDM, red lights, permissive left turns).
//! - [`camera`]: the drone's motion as per-frame homographies.
//! - [`scene`]: the static world canvas, its layers drawn by `ground`, `buildings`,
//!   `markings` and `trees`; [`render`]: vehicles (their looks in `vehicle_look`),
//!   projection, sensor.
//! - [`truth`]: what really happened, in the ground-truth format.

mod buildings;
pub mod camera;
mod ground;
pub mod layout;
mod markings;
pub mod render;
pub mod scenario;
pub mod scene;
pub mod signal;
pub mod traffic;
mod trees;
pub mod truth;
mod vehicle_look;

use anyhow::{Context, Result, bail};
use opencv::core::{Mat, Size, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, videoio};
use std::path::{Path, PathBuf};
use std::time::Instant;
use urbanflow::geometry::{Vec2, WorldFromRef};
use urbanflow::truth::{Truth, TruthPaths};

pub use scenario::Scenario;

/// Seconds simulated before frame 0 so that the roads hold queues and traffic.
pub const WARMUP_S: f64 = 90.0;

/// The video codec of the output file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Codec {
    /// MPEG-4 Part 2: fast to encode.
    Mp4v,
    /// H.264: plays in browsers; slower to encode.
    Avc1,
}

impl Codec {
    fn fourcc(self) -> opencv::Result<i32> {
        match self {
            Codec::Mp4v => videoio::VideoWriter::fourcc('m', 'p', '4', 'v'),
            Codec::Avc1 => videoio::VideoWriter::fourcc('a', 'v', 'c', '1'),
        }
    }
}

/// What to synthesize.
#[derive(Debug, Clone)]
pub struct SynthConfig {
    pub scenario: Scenario,
    pub seed: u64,
    pub seconds: f64,
    pub out_dir: PathBuf,
    pub codec: Codec,
    /// No brightness drift and no sensor noise (for tests of geometry).
    pub clean: bool,
    /// The truth, site file and images of frame 0 only, no video: trajectories for
    /// benchmarks of the serving side, hundreds of times faster than rendering.
    pub truth_only: bool,
}

/// What was written, and how fast.
#[derive(Debug, Clone)]
pub struct SynthReport {
    pub truth: Truth,
    pub video: PathBuf,
    pub render_fps: f64,
    pub elapsed_s: f64,
}

/// The reference-frame pixel of the intersection centre: near the image centre, off the
/// pixel grid so that no coordinate is accidentally round.
pub fn center_ref_px(sc: &Scenario) -> Vec2 {
    Vec2::new(sc.width as f64 * 0.5 + 12.37, sc.height as f64 * 0.5 - 7.61)
}

/// Renders and writes one synthetic recording; `on_frame` is called after each frame.
pub fn synthesize(cfg: &SynthConfig, mut on_frame: impl FnMut(u32, u32)) -> Result<SynthReport> {
    let t_start = Instant::now();
    let sc = &cfg.scenario;
    let seconds_ok = cfg.seconds > 0.0 && cfg.seconds <= 3600.0; // false for NaN too
    if !seconds_ok {
        bail!("--seconds must be in (0, 3600], got {}", cfg.seconds);
    }
    let n_frames = (cfg.seconds * sc.fps).round().max(1.0) as u32;
    let layout = layout::Layout::new(sc);
    let frame_from_ref = camera::frame_from_ref_series(sc, cfg.seed, n_frames);
    let margin_px = (camera::max_corner_shift_px(sc, &frame_from_ref) + 24.0).ceil() as i32;
    let world = WorldFromRef {
        m_per_px: sc.m_per_px,
        center_ref_px: center_ref_px(sc),
    };
    let canvas_frame = scene::CanvasFrame {
        world,
        margin_px,
        size: Size::new(
            sc.width as i32 + 2 * margin_px,
            sc.height as i32 + 2 * margin_px,
        ),
    };
    let paths = TruthPaths::new(&cfg.out_dir);
    std::fs::create_dir_all(paths.gt_dir())
        .with_context(|| format!("creating {}", paths.gt_dir().display()))?;

    let scene = scene::render_scene(&layout, canvas_frame, cfg.seed, sc.n_trees)
        .context("rendering the scene")?;
    let mut painter = render::VehiclePainter::new(&scene)?;
    let frame_size = Size::new(sc.width as i32, sc.height as i32);
    let mut cam = render::Camera::new(
        frame_size,
        margin_px,
        sc.noise_sd,
        sc.brightness_drift,
        cfg.seed,
    )?;

    let dt = 1.0 / sc.fps;
    let warm = (WARMUP_S * sc.fps).round() as i64;
    let mut sim = traffic::Simulation::new(&layout, sc, cfg.seed, -(warm as f64) * dt);
    for k in 0..warm {
        sim.t = (k - warm) as f64 * dt;
        sim.step();
    }

    let tmp_video = cfg.out_dir.join("video.tmp.mp4");
    let writer = if cfg.truth_only {
        None
    } else {
        Some(VideoSink::start(&tmp_video, cfg.codec, sc.fps, frame_size)?)
    };
    let mut recorder = truth::Recorder::new(&layout, &scene, world, sc, n_frames);
    let t_render = Instant::now();
    let mut projected = Mat::default();
    for f in 0..n_frames {
        sim.t = f as f64 * dt;
        let states: Vec<_> = sim.vehicles.iter().map(|v| (sim.state_of(v), v)).collect();
        recorder.record(f, &frame_from_ref[f as usize], &states);
        if f == 0 || writer.is_some() {
            let sprites: Vec<render::Sprite> = states
                .iter()
                .map(|(s, v)| render::Sprite {
                    pos: s.pos,
                    heading_rad: s.heading_rad,
                    body: &v.body,
                })
                .collect();
            painter.paint(&scene, &sprites)?;
            cam.project(&painter.work, &frame_from_ref[f as usize], &mut projected)?;
        }
        if f == 0 {
            write_png(&paths.reference_png(), &projected)?;
            let mut empty = Mat::default();
            cam.project(&scene.canvas, &frame_from_ref[0], &mut empty)?;
            write_png(&cfg.out_dir.join("background.png"), &empty)?;
        }
        if let Some(writer) = &writer {
            let out = if cfg.clean {
                projected.try_clone()?
            } else {
                let mut exposed = Mat::default();
                cam.expose(&projected, sim.t, &mut exposed)?;
                exposed
            };
            writer.send(out)?;
        }
        sim.step();
        on_frame(f + 1, n_frames);
    }
    let render_s = t_render.elapsed().as_secs_f64();
    let video = paths.video();
    if let Some(writer) = writer {
        writer.finish()?;
        std::fs::rename(&tmp_video, &video)
            .with_context(|| format!("moving video to {}", video.display()))?;
    }
    let truth = recorder.finish(cfg.seed, sim.signal().describe());
    truth
        .validate()
        .map_err(|e| anyhow::anyhow!("internal error: inconsistent truth: {e}"))?;
    truth.write(&cfg.out_dir)?;
    let c = truth.meta.center_ref_px;
    let site = cfg.out_dir.join("site.json");
    layout
        .site(sc, urbanflow::geometry::Vec2::new(c[0], c[1]))
        .write(&site)
        .with_context(|| format!("writing {}", site.display()))?;
    Ok(SynthReport {
        truth,
        video,
        render_fps: n_frames as f64 / render_s.max(1e-9),
        elapsed_s: t_start.elapsed().as_secs_f64(),
    })
}

fn write_png(path: &Path, img: &Mat) -> Result<()> {
    let ok = imgcodecs::imwrite(path, img, &Vector::new())?;
    if !ok {
        bail!("could not write {}", path.display());
    }
    Ok(())
}

/// Encodes frames on their own thread so rendering and encoding use both cores.
struct VideoSink {
    tx: std::sync::mpsc::SyncSender<Mat>,
    handle: std::thread::JoinHandle<Result<()>>,
}

impl VideoSink {
    fn start(path: &Path, codec: Codec, fps: f64, size: Size) -> Result<Self> {
        let mut writer = videoio::VideoWriter::new(path, codec.fourcc()?, fps, size, true)?;
        if !writer.is_opened()? {
            bail!(
                "OpenCV could not open a {codec:?} video writer for {} (is FFmpeg support built in?)",
                path.display()
            );
        }
        let (tx, rx) = std::sync::mpsc::sync_channel::<Mat>(4);
        let handle = std::thread::spawn(move || {
            for frame in rx {
                writer.write(&frame)?;
            }
            writer.release()?;
            Ok(())
        });
        Ok(VideoSink { tx, handle })
    }

    fn send(&self, frame: Mat) -> Result<()> {
        self.tx
            .send(frame)
            .map_err(|_| anyhow::anyhow!("the video encoder stopped"))
    }

    fn finish(self) -> Result<()> {
        drop(self.tx);
        self.handle
            .join()
            .map_err(|_| anyhow::anyhow!("the video encoder panicked"))?
    }
}
