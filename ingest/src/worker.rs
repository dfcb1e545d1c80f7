//! `urbanflow-ingest run`: one video through every stage — stabilization, detection,
//! tracking and smoothing, the site (its file, or inferred), road coordinates, maneuvers
//! and interacting pairs — into the database (one transaction: the recording is visible
//! whole or not at all) and its files under the data directory
//! (`recording=<id>/background.png`, `stabilization.csv`, `site.json`,
//! `detections.csv`, and `tracks.parquet`, `points.parquet`, `pairs.parquet`).

use crate::detect::{self, DetectOptions, DetectorChoice};
use anyhow::{Context, Result, bail};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;
use urbanflow::dataset::{Recording, RecordingMeta};
use urbanflow::geometry::Vec2;
use urbanflow::labels::chain::{InferSite, Labelled, SiteSource, label, track_in_site};
use urbanflow::site::SiteModel;
use urbanflow::site::infer::scale_from_lanes;
use urbanflow::store::Store;
use urbanflow::tracking::pipeline::{Tracked, TrackingConfig};
use urbanflow::types::RecordingId;

/// What one run does.
pub struct RunOptions {
    pub site: Option<PathBuf>,
    /// The scale when there is no site file, m per reference-frame pixel.
    pub m_per_px: Option<f64>,
    pub db: PathBuf,
    pub data_dir: PathBuf,
    pub detector: DetectorChoice,
    /// The classical detector tests every road pixel of every frame, without its
    /// half-resolution search (the same detections, slower: that search's baseline).
    pub whole_frame: bool,
    /// After tracking, the background is built again without the tracked vehicles and
    /// every frame is detected and tracked again ([`detect::second_look`]): better on
    /// long recordings where vehicles wait cycle after cycle, at about 1.7 times the time.
    pub second_look: bool,
}

/// What one run made.
#[derive(Debug, Clone)]
pub struct Ingested {
    pub recording: RecordingId,
    pub tracks: usize,
    pub points: usize,
    pub pairs: usize,
    pub dir: PathBuf,
    pub seconds: f64,
    /// Stage timings, s.
    pub timings: Vec<(&'static str, f64)>,
    pub site_notes: Vec<String>,
}

/// The outcome: a new recording, or the video was there already.
#[derive(Debug, Clone)]
pub enum RunOutcome {
    Ingested(Ingested),
    AlreadyIngested { recording: RecordingId },
}

/// The SHA-256 of a file's content, hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f
            .read(&mut buf)
            .with_context(|| format!("cannot read {}", path.display()))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// A video processed and its files staged, not yet stored.
pub struct Processed {
    pub recording: Recording,
    /// The staged files (a hidden folder under the data directory).
    pub staging: PathBuf,
    pub timings: Vec<(&'static str, f64)>,
    /// Cores kept busy (process CPU time over wall time) in the stages that decode.
    pub cores: Vec<(&'static str, f64)>,
    pub site_notes: Vec<String>,
}

/// The site file and the scale a run uses.
fn site_and_scale(opts: &RunOptions) -> Result<(Option<SiteModel>, f64)> {
    let site_file = match &opts.site {
        Some(p) => Some(SiteModel::read(p)?),
        None => None,
    };
    let m_per_px = match (&site_file, opts.m_per_px) {
        (Some(s), Some(k)) if (s.m_per_px - k).abs() > 1e-9 => bail!(
            "--m-per-px {k} contradicts the site file's m_per_px {}",
            s.m_per_px
        ),
        (Some(s), _) => s.m_per_px,
        (None, Some(k)) if k.is_finite() && k > 0.0 => k,
        (None, Some(k)) => bail!("--m-per-px must be a positive number, not {k}"),
        (None, None) => bail!(
            "the scale is unknown: give a site file (--site) or the metres per pixel (--m-per-px)"
        ),
    };
    Ok((site_file, m_per_px))
}

/// Every stage on `video` (content hash `sha`), its files staged under the data
/// directory. Blocking (minutes): run it off any async executor's threads.
pub fn process(
    video: &Path,
    sha: &str,
    opts: &RunOptions,
    progress: &mut dyn FnMut(&str, u64, u64),
) -> Result<Processed> {
    let (site_file, m_per_px) = site_and_scale(opts)?;
    let mut dopts = DetectOptions::new(m_per_px);
    dopts.detector = opts.detector.clone();
    dopts.classical.coarse_search = !opts.whole_frame;
    dopts.keep_samples = opts.second_look;
    let mut run = detect::detect_video(video, &dopts, progress)?;
    let info = crate::video::FrameSource::open(video)?.info;
    let n_frames = run.stabilization.alignments.len() as u32;
    let fps = info.fps;
    let t1 = Instant::now();
    let cfg = TrackingConfig::default();
    let (mut site, mut tracked) =
        track_and_site(&run, site_file.clone(), m_per_px, video, fps, &cfg)?;
    if opts.second_look {
        let frames = run
            .kept
            .as_ref()
            .map(|k| k.frames.clone())
            .unwrap_or_default();
        let footprints = vehicle_footprints(&site, &tracked, &frames, n_frames, &info);
        let vehicles = |f: u32| footprints.get(&f).cloned().unwrap_or_default();
        detect::second_look(video, &mut run, &vehicles, &dopts, progress)?;
        (site, tracked) = track_and_site(&run, site_file, m_per_px, video, fps, &cfg)?;
    }
    let Labelled {
        site,
        tracked,
        pairs,
    } = label(site, tracked, fps);
    // (the second look, inside that span, has its own line)
    let t_label = t1.elapsed().as_secs_f64() - run.times.second_look_s;

    let config = serde_json::json!({
        "detector": dopts.detector.name(),
        "half_resolution_search": dopts.classical.coarse_search,
        "second_look": opts.second_look,
        "stabilization": { "method": format!("{:?}", dopts.method), "downsample": dopts.downsample },
        "m_per_px": m_per_px,
        "site": if opts.site.is_some() { "file" } else { "inferred" },
        "site_model": &site,
        "tracking": format!("{cfg:?}"),
    });
    let rec = Recording {
        meta: RecordingMeta {
            site: site.name.clone(),
            name: video
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default(),
            video_path: video.display().to_string(),
            video_sha256: sha.to_string(),
            fps,
            width_px: info.width,
            height_px: info.height,
            n_frames,
            m_per_px,
            center_ref_px: site.center_ref_px,
            start_time_ms: None,
            tool_version: urbanflow::VERSION.to_string(),
            config,
        },
        tracks: tracked.tracks,
        points: tracked.points,
        pairs,
    };

    // Files first, under a name no reader looks at; the database commit makes the
    // recording visible; then the files take their final name.
    let t2 = Instant::now();
    std::fs::create_dir_all(&opts.data_dir)
        .with_context(|| format!("cannot create {}", opts.data_dir.display()))?;
    let staging = opts
        .data_dir
        .join(format!(".staging-{}", &rec.meta.video_sha256[..16]));
    if staging.exists() {
        std::fs::remove_dir_all(&staging)?;
    }
    std::fs::create_dir_all(&staging)?;
    write_files(&staging, &run, &site)?;
    crate::parquet::write_recording(&staging, &rec)?;
    Ok(Processed {
        recording: rec,
        staging,
        timings: {
            let mut t = vec![
                ("stabilize", run.times.stabilize_s),
                ("background", run.times.background_s),
                ("detect", run.times.detect_s),
            ];
            if opts.second_look {
                t.push(("second_look", run.times.second_look_s));
            }
            t.extend([
                ("track_and_label", t_label),
                ("stage_files", t2.elapsed().as_secs_f64()),
            ]);
            t
        },
        cores: {
            let t = &run.times;
            let per = |cpu: f64, wall: f64| if wall > 0.0 { cpu / wall } else { 0.0 };
            let mut c = vec![
                ("stabilize", per(t.stabilize_cpu_s, t.stabilize_s)),
                ("background", per(t.background_cpu_s, t.background_s)),
                ("detect", per(t.detect_cpu_s, t.detect_s)),
            ];
            if opts.second_look {
                c.push(("second_look", per(t.second_look_cpu_s, t.second_look_s)));
            }
            c
        },
        site_notes: site.notes.clone(),
    })
}

/// The tracks of a run's detections and the site they lie in: the site file's, or one
/// inferred from the tracks (which are then moved into its frame; its notes say what
/// scale 3.5 m lanes would imply).
fn track_and_site(
    run: &detect::VideoDetections,
    site_file: Option<SiteModel>,
    m_per_px: f64,
    video: &Path,
    fps: f64,
    cfg: &TrackingConfig,
) -> Result<(SiteModel, Tracked)> {
    let n_frames = run.stabilization.alignments.len() as u32;
    let inferred = site_file.is_none();
    let source = match site_file {
        Some(site) => SiteSource::File(site),
        None => SiteSource::Infer(InferSite {
            m_per_px,
            width_px: run.stabilization.width,
            height_px: run.stabilization.height,
            name: video
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "site".into()),
            from: video.display().to_string(),
        }),
    };
    let (mut site, tracked) = track_in_site(&run.detections, source, fps, n_frames, cfg)?;
    if let Some(k) = scale_from_lanes(&site).filter(|_| inferred) {
        site.notes.push(format!(
            "scale {m_per_px} m/px given; 3.5 m lanes would imply {k:.4} m/px"
        ));
    }
    Ok((site, tracked))
}

/// Around each tracked vehicle, what its body and shadow cover, m on each side.
const FOOTPRINT_MARGIN_M: f64 = 1.5;

/// Below this speed a track's point is a vehicle standing.
const STANDING_MPS: f64 = 0.5;

/// A standing vehicle's footprint reaches this far beyond its ends, m.
const STANDING_REACH_M: f64 = 3.0;

/// A track whose points all lie this close to its first one never moved, m.
const STATIC_SPAN_M: f64 = 2.0;

/// The tracked vehicles' footprints (boxes grown by [`FOOTPRINT_MARGIN_M`], reference
/// pixels) in each of `frames`. A track that never moved ([`STATIC_SPAN_M`]) is left
/// out: a ghost of the first background (the road showing where it held a vehicle that
/// left) or something that stood all along, the background either way. A track that
/// ends standing well inside the picture is a vehicle the first background took in once
/// it had stopped: its last footprint is kept to the last frame.
fn vehicle_footprints(
    site: &SiteModel,
    tracked: &Tracked,
    frames: &[u32],
    n_frames: u32,
    info: &crate::video::VideoInfo,
) -> std::collections::HashMap<u32, Vec<Vec<Vec2>>> {
    use std::collections::{HashMap, HashSet};
    let world = site.world();
    let wanted: HashSet<u32> = frames.iter().copied().collect();
    let size: HashMap<_, _> = tracked
        .tracks
        .iter()
        .map(|t| (t.track_id, (t.length_m, t.width_m)))
        .collect();
    let standing = |p: &urbanflow::dataset::TrackPoint| p.vx_mps.hypot(p.vy_mps) < STANDING_MPS;
    let footprint = |p: &urbanflow::dataset::TrackPoint| -> Option<Vec<Vec2>> {
        let (l, w) = size.get(&p.track_id)?;
        let grow = 2.0 * FOOTPRINT_MARGIN_M;
        // A standing vehicle found in pieces (a bus as two cars) is covered along its
        // lane between them.
        let along = if standing(p) {
            2.0 * STANDING_REACH_M
        } else {
            grow
        };
        let corners = urbanflow::geometry::box_corners(
            Vec2::new(p.x_m, p.y_m),
            p.heading_rad,
            l + along,
            w + grow,
        );
        Some(corners.iter().map(|&c| world.ref_from_world(c)).collect())
    };
    // Each track's first and last point, and whether it moved.
    let mut ends: HashMap<_, (usize, usize, bool)> = HashMap::new();
    for (i, p) in tracked.points.iter().enumerate() {
        let e = ends.entry(p.track_id).or_insert((i, i, false));
        let first = &tracked.points[e.0];
        e.2 |= (p.x_m - first.x_m).hypot(p.y_m - first.y_m) > STATIC_SPAN_M;
        if p.frame > tracked.points[e.1].frame {
            e.1 = i;
        }
    }
    let mut out: HashMap<u32, Vec<Vec<Vec2>>> = HashMap::new();
    for p in tracked.points.iter().filter(|p| wanted.contains(&p.frame)) {
        if !ends.get(&p.track_id).is_some_and(|e| e.2) {
            continue;
        }
        if let Some(f) = footprint(p) {
            out.entry(p.frame).or_default().push(f);
        }
    }
    let inside_px = (8.0 / site.m_per_px).max(1.0);
    let inside = |poly: &[Vec2]| {
        poly.iter().all(|c| {
            c.x >= inside_px
                && c.y >= inside_px
                && c.x <= info.width as f64 - inside_px
                && c.y <= info.height as f64 - inside_px
        })
    };
    for (_, last, moved) in ends.into_values() {
        let end = &tracked.points[last];
        let Some(f) = footprint(end).filter(|f| moved && standing(end) && inside(f)) else {
            continue;
        };
        for &g in frames.iter().filter(|&&g| g > end.frame && g < n_frames) {
            out.entry(g).or_default().push(f.clone());
        }
    }
    out
}

/// Stores a processed video (one transaction) and moves its files to
/// `recording=<id>/`.
pub async fn commit(store: &Store, p: Processed, data_dir: &Path) -> Result<Ingested> {
    let t = Instant::now();
    let id = store.write_recording(&p.recording).await?;
    let dir = data_dir.join(format!("recording={}", id.0));
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    std::fs::rename(&p.staging, &dir)
        .with_context(|| format!("cannot move {} to {}", p.staging.display(), dir.display()))?;
    let mut timings = p.timings;
    timings.push(("store", t.elapsed().as_secs_f64()));
    Ok(Ingested {
        recording: id,
        tracks: p.recording.tracks.len(),
        points: p.recording.points.len(),
        pairs: p.recording.pairs.len(),
        dir,
        seconds: timings.iter().map(|(_, s)| s).sum(),
        timings,
        site_notes: p.site_notes,
    })
}

/// Runs every stage on `video` and stores the recording (`urbanflow-ingest run`).
pub async fn run(
    video: &Path,
    opts: &RunOptions,
    progress: &mut dyn FnMut(&str, u64, u64),
) -> Result<RunOutcome> {
    let t0 = Instant::now();
    site_and_scale(opts)?;
    let sha = sha256_file(video)?;
    let store = Store::open(&opts.db).await?;
    if let Some(id) = existing(&store, &sha).await? {
        store.close().await;
        recover_staged(&opts.data_dir, &sha, id)?;
        return Ok(RunOutcome::AlreadyIngested { recording: id });
    }
    let processed = process(video, &sha, opts, progress);
    let out = match processed {
        Ok(p) => commit(&store, p, &opts.data_dir).await,
        Err(e) => Err(e),
    };
    store.close().await;
    let mut ing = out?;
    ing.seconds = t0.elapsed().as_secs_f64();
    Ok(RunOutcome::Ingested(ing))
}

/// Moves the staged files of a video that is recording `id` into place, when a worker
/// died between the commit and the move.
pub fn recover_staged(data_dir: &Path, sha: &str, id: RecordingId) -> Result<()> {
    let staging = data_dir.join(format!(".staging-{}", &sha[..16.min(sha.len())]));
    let dir = data_dir.join(format!("recording={}", id.0));
    if staging.is_dir() && !dir.exists() {
        std::fs::rename(&staging, &dir)
            .with_context(|| format!("cannot move {} to {}", staging.display(), dir.display()))?;
    }
    Ok(())
}

async fn existing(store: &Store, sha: &str) -> Result<Option<RecordingId>> {
    let id: Option<i64> = sqlx::query_scalar("SELECT id FROM recordings WHERE video_sha256 = ?")
        .bind(sha)
        .fetch_optional(store.pool())
        .await?;
    Ok(id.map(RecordingId))
}

fn write_files(dir: &Path, run: &detect::VideoDetections, site: &SiteModel) -> Result<()> {
    use opencv::imgcodecs;
    let params = opencv::core::Vector::<i32>::new();
    imgcodecs::imwrite(
        dir.join("background.png"),
        &run.background.to_mat()?,
        &params,
    )?;
    crate::stabilize::write_csv(&dir.join("stabilization.csv"), &run.stabilization)?;
    urbanflow::detection::write_csv(
        std::fs::File::create(dir.join("detections.csv"))?,
        &run.detections,
    )?;
    site.write(&dir.join("site.json"))?;
    Ok(())
}
