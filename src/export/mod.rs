//! Exports of the dataset to the formats benchmarks read: NGSIM (one CSV), highD and inD
//! (three CSVs per recording, inD with the background image), our own flat CSV, and the
//! recording's Parquet files as the ingest wrote them.
//!
//! Every export streams: the points of a recording come from the store in frame order
//! ([`Store::points_by_frame`]), one frame at a time, and go out through a [`FileSink`]
//! (a folder for `urbanflow export`, a zip or a plain body for the API), so memory stays
//! flat however large the recording.
//!
//! - [`lanes`]: who drives ahead of and beside whom, per frame.
//! - [`ngsim`], [`highd`], [`ind`], [`flat`]: one module per format.

pub mod flat;
pub mod highd;
pub mod ind;
pub mod lanes;
pub mod ngsim;

use crate::dataset::{RecordingMeta, Track, TrackPoint};
use crate::geometry::Vec2;
use crate::site::SiteModel;
use crate::store::{Store, StoreError};
use crate::types::{RecordingId, TrackId};
use std::collections::BTreeMap;
use std::fmt;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::{Arc, Mutex};

/// The formats of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// NGSIM's 25-column CSV: feet, 10 Hz, front-centre positions.
    Ngsim,
    /// highD's `NN_tracks.csv`, `NN_tracksMeta.csv`, `NN_recordingMeta.csv`.
    HighD,
    /// inD's three CSVs plus `NN_background.png` and a visualiser parameter file.
    InD,
    /// The recording's Parquet files (`tracks`, `points`, `pairs`).
    Parquet,
    /// Our own flat CSV: one row per point with every stored column.
    Csv,
}

impl ExportFormat {
    pub const ALL: [ExportFormat; 5] = [
        ExportFormat::Ngsim,
        ExportFormat::HighD,
        ExportFormat::InD,
        ExportFormat::Parquet,
        ExportFormat::Csv,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            ExportFormat::Ngsim => "ngsim",
            ExportFormat::HighD => "highd",
            ExportFormat::InD => "ind",
            ExportFormat::Parquet => "parquet",
            ExportFormat::Csv => "csv",
        }
    }

    /// Whether the export is one CSV file (else several files: a zip over HTTP).
    pub fn is_single_csv(self) -> bool {
        matches!(self, ExportFormat::Ngsim | ExportFormat::Csv)
    }
}

impl fmt::Display for ExportFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ExportFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ExportFormat::ALL
            .into_iter()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| {
                format!(
                    "unknown export format {s:?} (expected one of: ngsim highd ind parquet csv)"
                )
            })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("writing the export: {0}")]
    Io(#[from] io::Error),
    #[error("recording {recording} has no {what} in {dir} (was it ingested with this data dir?)")]
    MissingFile {
        recording: i64,
        what: String,
        dir: PathBuf,
    },
    #[error("writing the zip: {0}")]
    Zip(String),
}

/// Where an export's files go, one after another.
pub trait FileSink: Send {
    /// Starts the next file; what is written goes to it until the next `start`.
    fn start(&mut self, name: &str) -> io::Result<()>;
    /// The current file.
    fn out(&mut self) -> &mut dyn Write;
    /// Hands what has been written so far on (a network sink sends it; a file sink has
    /// nothing to do). Called between frames.
    fn drain(&mut self) -> impl Future<Output = io::Result<()>> + Send;
    /// Ends the last file and the export.
    fn finish(&mut self) -> impl Future<Output = io::Result<()>> + Send;
}

/// Where a network sink sends its bytes.
pub trait ChunkOut: Send {
    fn send(&mut self, chunk: Vec<u8>) -> impl Future<Output = io::Result<()>> + Send;
}

/// Bytes are sent in chunks of about this size.
const CHUNK_BYTES: usize = 256 * 1024;

/// Files into a folder (created when missing).
pub struct DirSink {
    dir: PathBuf,
    current: Option<io::BufWriter<std::fs::File>>,
    /// The files written, in order.
    pub written: Vec<PathBuf>,
    none: NoFile,
}

impl DirSink {
    pub fn new(dir: &Path) -> io::Result<DirSink> {
        std::fs::create_dir_all(dir)?;
        Ok(DirSink {
            dir: dir.to_path_buf(),
            current: None,
            written: Vec::new(),
            none: NoFile,
        })
    }
}

impl FileSink for DirSink {
    fn start(&mut self, name: &str) -> io::Result<()> {
        if let Some(mut f) = self.current.take() {
            f.flush()?;
        }
        let path = self.dir.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        self.current = Some(io::BufWriter::new(std::fs::File::create(&path)?));
        self.written.push(path);
        Ok(())
    }
    fn out(&mut self) -> &mut dyn Write {
        match self.current.as_mut() {
            Some(f) => f,
            None => &mut self.none,
        }
    }
    async fn drain(&mut self) -> io::Result<()> {
        Ok(())
    }
    async fn finish(&mut self) -> io::Result<()> {
        if let Some(mut f) = self.current.take() {
            f.flush()?;
        }
        Ok(())
    }
}

/// Refuses writes before the first `start`.
struct NoFile;
impl Write for NoFile {
    fn write(&mut self, _: &[u8]) -> io::Result<usize> {
        Err(io::Error::other("export wrote before starting a file"))
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// One CSV straight into a byte stream (the API's `ngsim` and `csv`); a second file is
/// an error.
pub struct PlainSink<C: ChunkOut> {
    buf: Vec<u8>,
    started: bool,
    out: C,
}

impl<C: ChunkOut> PlainSink<C> {
    pub fn new(out: C) -> Self {
        PlainSink {
            buf: Vec::with_capacity(CHUNK_BYTES * 2),
            started: false,
            out,
        }
    }
}

impl<C: ChunkOut> FileSink for PlainSink<C> {
    fn start(&mut self, name: &str) -> io::Result<()> {
        if std::mem::replace(&mut self.started, true) {
            return Err(io::Error::other(format!(
                "a one-file export started a second file {name}"
            )));
        }
        Ok(())
    }
    fn out(&mut self) -> &mut dyn Write {
        &mut self.buf
    }
    async fn drain(&mut self) -> io::Result<()> {
        if self.buf.len() >= CHUNK_BYTES {
            let chunk = std::mem::replace(&mut self.buf, Vec::with_capacity(CHUNK_BYTES * 2));
            self.out.send(chunk).await?;
        }
        Ok(())
    }
    async fn finish(&mut self) -> io::Result<()> {
        let chunk = std::mem::take(&mut self.buf);
        if !chunk.is_empty() {
            self.out.send(chunk).await?;
        }
        Ok(())
    }
}

/// A shared buffer: the zip writer writes into it, the sink drains it.
#[derive(Clone, Default)]
struct SharedBuf(Arc<Mutex<Vec<u8>>>);

impl SharedBuf {
    fn take_if(&self, at_least: usize) -> Option<Vec<u8>> {
        let mut b = self.0.lock().unwrap_or_else(|e| e.into_inner());
        (b.len() >= at_least && !b.is_empty()).then(|| std::mem::take(&mut *b))
    }
}

impl Write for SharedBuf {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend_from_slice(data);
        Ok(data.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

type StreamZip = zip::ZipWriter<zip::write::StreamWriter<SharedBuf>>;

/// Files into a zip written as a stream (data descriptors, no seeking), sent in chunks.
pub struct ZipSink<C: ChunkOut> {
    zip: Option<StreamZip>,
    buf: SharedBuf,
    out: C,
    none: NoFile,
}

impl<C: ChunkOut> ZipSink<C> {
    pub fn new(out: C) -> Self {
        let buf = SharedBuf::default();
        ZipSink {
            zip: Some(zip::ZipWriter::new_stream(buf.clone())),
            buf,
            out,
            none: NoFile,
        }
    }
}

fn zip_err(e: zip::result::ZipError) -> io::Error {
    io::Error::other(e.to_string())
}

impl<C: ChunkOut> FileSink for ZipSink<C> {
    fn start(&mut self, name: &str) -> io::Result<()> {
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(if name.ends_with(".png") || name.ends_with(".parquet") {
                zip::CompressionMethod::Stored
            } else {
                zip::CompressionMethod::Deflated
            })
            .large_file(true);
        self.zip
            .as_mut()
            .ok_or_else(|| io::Error::other("zip already finished"))?
            .start_file(name, opts)
            .map_err(zip_err)
    }
    fn out(&mut self) -> &mut dyn Write {
        match self.zip.as_mut() {
            Some(z) => z,
            None => &mut self.none,
        }
    }
    async fn drain(&mut self) -> io::Result<()> {
        if let Some(chunk) = self.buf.take_if(CHUNK_BYTES) {
            self.out.send(chunk).await?;
        }
        Ok(())
    }
    async fn finish(&mut self) -> io::Result<()> {
        if let Some(z) = self.zip.take() {
            z.finish().map_err(zip_err)?;
        }
        if let Some(chunk) = self.buf.take_if(0) {
            self.out.send(chunk).await?;
        }
        Ok(())
    }
}

/// What every format needs of a recording besides its points.
#[derive(Debug, Clone)]
pub struct RecordingContext {
    pub id: RecordingId,
    pub meta: RecordingMeta,
    pub tracks: BTreeMap<TrackId, Track>,
    /// The site model the recording was labelled with, when its configuration holds it.
    pub site: Option<SiteModel>,
    /// Vehicle ids in the export: the track id, or the database-wide id when several
    /// recordings share one file.
    pub global_ids: bool,
    /// The site's id in the database (highD's and inD's `locationId`).
    pub location_id: i64,
}

impl RecordingContext {
    pub async fn load(
        store: &Store,
        id: RecordingId,
        global_ids: bool,
    ) -> Result<RecordingContext, StoreError> {
        let overview = store.recording_overview(id).await?;
        let tracks = store
            .tracks_of(id)
            .await?
            .into_iter()
            .map(|t| (t.track_id, t))
            .collect();
        let site = overview
            .meta
            .config
            .get("site_model")
            .and_then(|v| serde_json::from_value(v.clone()).ok());
        Ok(RecordingContext {
            id,
            meta: overview.meta,
            tracks,
            site,
            global_ids,
            location_id: overview.site_id.unwrap_or(0),
        })
    }

    /// The id a vehicle has in the export.
    pub fn vehicle_id(&self, track: TrackId) -> i64 {
        if self.global_ids {
            crate::types::GlobalTrackId::new(self.id, track).0
        } else {
            track.0
        }
    }

    /// The two-digit file prefix of highD and inD (`01_tracks.csv`).
    pub fn prefix(&self) -> String {
        format!("{:02}", self.id.0)
    }

    /// Reference-image metres (x right, y down, origin at the image's top-left corner) of
    /// a world point.
    pub fn image_m(&self, x_m: f64, y_m: f64) -> Vec2 {
        let [cx, cy] = self.meta.center_ref_px;
        let s = self.meta.m_per_px;
        Vec2::new(cx * s + x_m, cy * s - y_m)
    }

    pub fn image_size_m(&self) -> Vec2 {
        Vec2::new(
            self.meta.width_px as f64 * self.meta.m_per_px,
            self.meta.height_px as f64 * self.meta.m_per_px,
        )
    }
}

/// How many frames [`Frames`] reads at a time: about 8 s at 30 fps, a few thousand rows.
const FRAMES_PER_READ: u32 = 256;

/// A recording's points, one frame at a time (every frame, or every `step`th), read
/// from the store a window of frames at a time.
pub struct Frames<'a> {
    store: &'a Store,
    recording: RecordingId,
    step: u32,
    /// The first frame not read yet, and one past the last frame with points.
    next: u32,
    end: Option<u32>,
    /// Points read and not handed out, in frame order.
    buffer: std::collections::VecDeque<TrackPoint>,
}

impl<'a> Frames<'a> {
    pub fn new(store: &'a Store, recording: RecordingId) -> Frames<'a> {
        Frames::every(store, recording, 1)
    }

    /// Only the frames that are multiples of `step`.
    pub fn every(store: &'a Store, recording: RecordingId, step: u32) -> Frames<'a> {
        Frames {
            store,
            recording,
            step: step.max(1),
            next: 0,
            end: None,
            buffer: Default::default(),
        }
    }

    /// The next frame with vehicles in it and its points (by track id).
    pub async fn next(&mut self) -> Result<Option<(u32, Vec<TrackPoint>)>, StoreError> {
        let end = match self.end {
            Some(e) => e,
            None => *self.end.insert(self.store.frame_end(self.recording).await?),
        };
        // A window ends on a frame boundary, so a frame is never split between reads.
        while self.buffer.is_empty() && self.next < end {
            let to = self
                .next
                .saturating_add(FRAMES_PER_READ * self.step)
                .min(end);
            let points = self
                .store
                .points_in_frames(self.recording, self.next, to, self.step)
                .await?;
            self.buffer.extend(points);
            self.next = to;
        }
        let Some(frame) = self.buffer.front().map(|p| p.frame) else {
            return Ok(None);
        };
        let n = self.buffer.iter().take_while(|p| p.frame == frame).count();
        Ok(Some((frame, self.buffer.drain(..n).collect())))
    }
}

/// Writes `recordings` in `format` into `sink`. `data_dir` holds the ingest's files
/// (`recording=<id>/…`): the inD background and the Parquet files come from there.
pub async fn export<S: FileSink>(
    store: &Store,
    recordings: &[RecordingId],
    format: ExportFormat,
    data_dir: &Path,
    sink: &mut S,
) -> Result<(), ExportError> {
    check_files(recordings, format, data_dir)?;
    let global_ids = recordings.len() > 1;
    let mut contexts = Vec::with_capacity(recordings.len());
    for &id in recordings {
        contexts.push(RecordingContext::load(store, id, global_ids).await?);
    }
    match format {
        ExportFormat::Ngsim => ngsim::write(store, &contexts, sink).await?,
        ExportFormat::Csv => flat::write(store, &contexts, sink).await?,
        ExportFormat::HighD => {
            for ctx in &contexts {
                highd::write(store, ctx, sink).await?;
            }
        }
        ExportFormat::InD => {
            for ctx in &contexts {
                ind::write(store, ctx, data_dir, sink).await?;
            }
            ind::write_visualizer_params(&contexts, sink)?;
        }
        ExportFormat::Parquet => {
            for ctx in &contexts {
                for name in ["tracks", "points", "pairs"] {
                    let file = format!("{name}.parquet");
                    copy_file(
                        ctx,
                        data_dir,
                        &file,
                        &format!("recording={}/{file}", ctx.id),
                        sink,
                    )
                    .await?;
                }
            }
        }
    }
    sink.finish().await?;
    Ok(())
}

/// The ingest's files (under `data_dir/recording=<id>/`) that `format` copies into the
/// export.
pub fn files_needed(format: ExportFormat) -> &'static [&'static str] {
    match format {
        ExportFormat::InD => &["background.png"],
        ExportFormat::Parquet => &["tracks.parquet", "points.parquet", "pairs.parquet"],
        ExportFormat::Ngsim | ExportFormat::HighD | ExportFormat::Csv => &[],
    }
}

/// Checks, before anything is written, that every file the export copies is there: a
/// streamed download cannot report a missing file once its first bytes are sent.
pub fn check_files(
    recordings: &[RecordingId],
    format: ExportFormat,
    data_dir: &Path,
) -> Result<(), ExportError> {
    for id in recordings {
        let dir = data_dir.join(format!("recording={id}"));
        for file in files_needed(format) {
            if !dir.join(file).is_file() {
                return Err(ExportError::MissingFile {
                    recording: id.0,
                    what: file.to_string(),
                    dir,
                });
            }
        }
    }
    Ok(())
}

/// Copies one of the ingest's files of a recording into the export under `name`.
pub(crate) async fn copy_file<S: FileSink>(
    ctx: &RecordingContext,
    data_dir: &Path,
    file: &str,
    name: &str,
    sink: &mut S,
) -> Result<(), ExportError> {
    let dir = data_dir.join(format!("recording={}", ctx.id));
    let path = dir.join(file);
    let mut f = std::fs::File::open(&path).map_err(|_| ExportError::MissingFile {
        recording: ctx.id.0,
        what: file.to_string(),
        dir: dir.clone(),
    })?;
    sink.start(name)?;
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        let n = io::Read::read(&mut f, &mut buf)?;
        if n == 0 {
            break;
        }
        sink.out().write_all(&buf[..n])?;
        sink.drain().await?;
    }
    Ok(())
}

/// The name a download gets: `urbanflow-<recording or "dataset">-<format>.<ext>`.
pub fn download_name(recordings: &[RecordingId], format: ExportFormat) -> String {
    let what = match recordings {
        [one] => format!("recording-{one}"),
        _ => "dataset".to_string(),
    };
    let ext = if format.is_single_csv() { "csv" } else { "zip" };
    format!("urbanflow-{what}-{format}.{ext}")
}

/// The calendar fields of a time (UTC).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CivilTime {
    pub year: i64,
    pub month: u32,
    pub day: u32,
    pub weekday: &'static str,
    pub hour: u32,
    pub minute: u32,
}

/// The UTC calendar fields of `ms` since the Unix epoch (Howard Hinnant's days-to-civil).
pub fn civil_time(ms: i64) -> CivilTime {
    const WEEKDAYS: [&str; 7] = [
        "Thursday",
        "Friday",
        "Saturday",
        "Sunday",
        "Monday",
        "Tuesday",
        "Wednesday",
    ];
    let secs = ms.div_euclid(1000);
    let days = secs.div_euclid(86_400);
    let of_day = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    CivilTime {
        year,
        month,
        day,
        weekday: WEEKDAYS[days.rem_euclid(7) as usize],
        hour: (of_day / 3600) as u32,
        minute: ((of_day % 3600) / 60) as u32,
    }
}

/// Shortest signed difference of two angles, rad.
pub(crate) fn angle_diff(a: f64, b: f64) -> f64 {
    (a - b + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Speed of a point, m/s.
pub(crate) fn speed(p: &TrackPoint) -> f64 {
    p.vx_mps.hypot(p.vy_mps)
}

/// Acceleration along the heading, m/s².
pub(crate) fn lon_acc(p: &TrackPoint) -> f64 {
    p.ax_mps2 * p.heading_rad.cos() + p.ay_mps2 * p.heading_rad.sin()
}

#[cfg(test)]
mod tests;
