//! The ground-truth folder format (shared/truth-format.md): what really happened in a
//! synthetic recording. The synthetic generator writes it, every evaluation reads it.
//!
//! ```text
//! DIR/video.mp4  DIR/reference.png  DIR/gt/{meta.json, homographies.csv, tracks.csv,
//!                                           tracks_meta.csv, pairs.csv}
//! ```

use crate::geometry::{Homography, Vec2, WorldFromRef, box_corners};
use crate::types::{Maneuver, PairKind, VehicleClass};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    #[error("{path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// One arm of the intersection as the generator laid it out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmMeta {
    pub id: u32,
    /// Direction from the centre out along the arm, world frame, degrees CCW from +x.
    pub heading_deg: f64,
    pub lanes_in: u32,
    pub lanes_out: u32,
}

/// gt/meta.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    pub scenario: String,
    pub seed: u64,
    pub fps: f64,
    pub width: u32,
    pub height: u32,
    pub n_frames: u32,
    /// Metres per pixel in the reference frame.
    pub m_per_px: f64,
    /// Intersection centre in reference-frame pixels.
    pub center_ref_px: [f64; 2],
    pub arms: Vec<ArmMeta>,
    /// Free-form description of the signal timing.
    pub signal: serde_json::Value,
}

impl Meta {
    /// The recording's world frame: its scale, origin at its intersection's centre.
    pub fn world(&self) -> WorldFromRef {
        WorldFromRef {
            m_per_px: self.m_per_px,
            center_ref_px: Vec2::new(self.center_ref_px[0], self.center_ref_px[1]),
        }
    }
}

/// One row of gt/homographies.csv: `p_frame ~ H · p_ref`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HomographyRow {
    pub frame: u32,
    pub h11: f64,
    pub h12: f64,
    pub h13: f64,
    pub h21: f64,
    pub h22: f64,
    pub h23: f64,
    pub h31: f64,
    pub h32: f64,
    pub h33: f64,
}

impl HomographyRow {
    pub fn new(frame: u32, frame_from_ref: &Homography) -> Self {
        let h = frame_from_ref.to_row_major();
        HomographyRow {
            frame,
            h11: h[0],
            h12: h[1],
            h13: h[2],
            h21: h[3],
            h22: h[4],
            h23: h[5],
            h31: h[6],
            h32: h[7],
            h33: h[8],
        }
    }

    pub fn frame_from_ref(&self) -> Homography {
        Homography::from_row_major([
            self.h11, self.h12, self.h13, self.h21, self.h22, self.h23, self.h31, self.h32,
            self.h33,
        ])
    }
}

/// One row of gt/tracks.csv: one vehicle in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackRow {
    pub frame: u32,
    pub track_id: i64,
    pub x_ref_px: f64,
    pub y_ref_px: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
    pub speed_mps: f64,
    pub length_m: f64,
    pub width_m: f64,
    pub class: VehicleClass,
    /// 1 when at least half of the footprint is in the image and at most half hidden.
    pub visible: u8,
}

impl TrackRow {
    /// The vehicle's footprint in reference-frame pixels (corners of its oriented box).
    pub fn footprint_ref_px(&self, world: &WorldFromRef) -> [Vec2; 4] {
        box_corners(
            Vec2::new(self.x_m, self.y_m),
            self.heading_rad,
            self.length_m,
            self.width_m,
        )
        .map(|p| world.ref_from_world(p))
    }
}

/// One row of gt/tracks_meta.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackMetaRow {
    pub track_id: i64,
    pub class: VehicleClass,
    pub entry_arm: u32,
    pub exit_arm: u32,
    pub maneuver: Maneuver,
    pub first_frame: u32,
    pub last_frame: u32,
    pub stopped_frames: u32,
}

/// One row of gt/pairs.csv.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairRow {
    pub kind: PairKind,
    pub track_a: i64,
    pub track_b: i64,
    pub conflict_x_m: f64,
    pub conflict_y_m: f64,
    pub first_through: i64,
    pub pet_s: f64,
}

/// A whole ground-truth folder in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    pub meta: Meta,
    pub homographies: Vec<HomographyRow>,
    pub tracks: Vec<TrackRow>,
    pub tracks_meta: Vec<TrackMetaRow>,
    pub pairs: Vec<PairRow>,
}

/// Paths inside a ground-truth folder.
#[derive(Debug, Clone)]
pub struct TruthPaths {
    pub dir: PathBuf,
}

impl TruthPaths {
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        TruthPaths { dir: dir.into() }
    }
    pub fn video(&self) -> PathBuf {
        self.dir.join("video.mp4")
    }
    pub fn reference_png(&self) -> PathBuf {
        self.dir.join("reference.png")
    }
    pub fn gt_dir(&self) -> PathBuf {
        self.dir.join("gt")
    }
    pub fn meta(&self) -> PathBuf {
        self.gt_dir().join("meta.json")
    }
    pub fn homographies(&self) -> PathBuf {
        self.gt_dir().join("homographies.csv")
    }
    pub fn tracks(&self) -> PathBuf {
        self.gt_dir().join("tracks.csv")
    }
    pub fn tracks_meta(&self) -> PathBuf {
        self.gt_dir().join("tracks_meta.csv")
    }
    pub fn pairs(&self) -> PathBuf {
        self.gt_dir().join("pairs.csv")
    }
}

/// A row type of one of the gt/ CSV tables, with the table's header line.
pub trait CsvTable: Serialize {
    const HEADER: &'static str;
}

impl CsvTable for HomographyRow {
    const HEADER: &'static str = "frame,h11,h12,h13,h21,h22,h23,h31,h32,h33";
}
impl CsvTable for TrackRow {
    const HEADER: &'static str = "frame,track_id,x_ref_px,y_ref_px,x_m,y_m,heading_rad,speed_mps,length_m,width_m,class,visible";
}
impl CsvTable for TrackMetaRow {
    const HEADER: &'static str =
        "track_id,class,entry_arm,exit_arm,maneuver,first_frame,last_frame,stopped_frames";
}
impl CsvTable for PairRow {
    const HEADER: &'static str =
        "kind,track_a,track_b,conflict_x_m,conflict_y_m,first_through,pet_s";
}

fn write_csv<T: CsvTable>(path: &Path, rows: &[T]) -> Result<(), TruthError> {
    let io_err = |source| TruthError::Io {
        path: path.to_path_buf(),
        source,
    };
    let csv_err = |source| TruthError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io_err)?);
    // The header is written by hand so that an empty table still has one.
    std::io::Write::write_all(&mut file, format!("{}\n", T::HEADER).as_bytes()).map_err(io_err)?;
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(file);
    for r in rows {
        w.serialize(r).map_err(csv_err)?;
    }
    w.flush().map_err(io_err)
}

fn read_csv<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, TruthError> {
    let csv_err = |source| TruthError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let mut r = csv::Reader::from_path(path).map_err(csv_err)?;
    r.deserialize()
        .collect::<Result<Vec<T>, _>>()
        .map_err(csv_err)
}

impl Truth {
    /// Writes the gt/ files (not the video) under `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), TruthError> {
        let p = TruthPaths::new(dir);
        let gt = p.gt_dir();
        std::fs::create_dir_all(&gt).map_err(|source| TruthError::Io {
            path: gt.clone(),
            source,
        })?;
        let json = serde_json::to_string_pretty(&self.meta).map_err(|source| TruthError::Json {
            path: p.meta(),
            source,
        })?;
        std::fs::write(p.meta(), json + "\n").map_err(|source| TruthError::Io {
            path: p.meta(),
            source,
        })?;
        write_csv(&p.homographies(), &self.homographies)?;
        write_csv(&p.tracks(), &self.tracks)?;
        write_csv(&p.tracks_meta(), &self.tracks_meta)?;
        write_csv(&p.pairs(), &self.pairs)?;
        Ok(())
    }

    /// Reads the gt/ files of `dir` and checks that they agree with each other.
    pub fn read(dir: &Path) -> Result<Truth, TruthError> {
        let p = TruthPaths::new(dir);
        let text = std::fs::read_to_string(p.meta()).map_err(|source| TruthError::Io {
            path: p.meta(),
            source,
        })?;
        let meta: Meta = serde_json::from_str(&text).map_err(|source| TruthError::Json {
            path: p.meta(),
            source,
        })?;
        let truth = Truth {
            meta,
            homographies: read_csv(&p.homographies())?,
            tracks: read_csv(&p.tracks())?,
            tracks_meta: read_csv(&p.tracks_meta())?,
            pairs: read_csv(&p.pairs())?,
        };
        truth.validate().map_err(|message| TruthError::Invalid {
            path: p.gt_dir(),
            message,
        })?;
        Ok(truth)
    }

    /// Cross-file consistency: one homography per frame, identity at frame 0, every
    /// track row and pair naming a track of tracks_meta, frame ranges that match.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.meta.n_frames as usize;
        if self.homographies.len() != n {
            return Err(format!(
                "{} homographies for {} frames",
                self.homographies.len(),
                n
            ));
        }
        for (i, h) in self.homographies.iter().enumerate() {
            if h.frame as usize != i {
                return Err(format!("homography row {i} is for frame {}", h.frame));
            }
        }
        if let Some(h0) = self.homographies.first() {
            let m = h0.frame_from_ref().to_row_major();
            let id = Homography::identity().to_row_major();
            if m.iter().zip(id).any(|(a, b)| (a - b).abs() > 1e-9) {
                return Err(
                    "frame 0 is the reference frame, its homography must be identity".into(),
                );
            }
        }
        let mut ranges: BTreeMap<i64, (u32, u32)> = BTreeMap::new();
        for r in &self.tracks {
            if r.frame >= self.meta.n_frames {
                return Err(format!(
                    "track {} has a row at frame {} >= n_frames",
                    r.track_id, r.frame
                ));
            }
            let e = ranges.entry(r.track_id).or_insert((r.frame, r.frame));
            e.0 = e.0.min(r.frame);
            e.1 = e.1.max(r.frame);
        }
        let metas: BTreeSet<i64> = self.tracks_meta.iter().map(|m| m.track_id).collect();
        for m in &self.tracks_meta {
            match ranges.get(&m.track_id) {
                Some(&(a, b)) if a == m.first_frame && b == m.last_frame => {}
                Some(&(a, b)) => {
                    return Err(format!(
                        "track {}: meta says frames {}..={}, rows say {a}..={b}",
                        m.track_id, m.first_frame, m.last_frame
                    ));
                }
                None => return Err(format!("track {} has no rows", m.track_id)),
            }
        }
        if let Some(id) = ranges.keys().find(|id| !metas.contains(id)) {
            return Err(format!("track {id} has rows but no tracks_meta entry"));
        }
        for p in &self.pairs {
            for id in [p.track_a, p.track_b] {
                if !metas.contains(&id) {
                    return Err(format!("pair names unknown track {id}"));
                }
            }
            if p.first_through != p.track_a && p.first_through != p.track_b {
                return Err(format!(
                    "pair {}-{}: first_through {} is neither",
                    p.track_a, p.track_b, p.first_through
                ));
            }
        }
        Ok(())
    }

    /// Counts a researcher checks first.
    pub fn summary(&self) -> TruthSummary {
        let mut s = TruthSummary {
            n_frames: self.meta.n_frames,
            ..Default::default()
        };
        s.vehicles = self.tracks_meta.len();
        for m in &self.tracks_meta {
            *s.maneuvers
                .entry(m.maneuver.as_str().to_string())
                .or_default() += 1;
            *s.classes.entry(m.class.as_str().to_string()).or_default() += 1;
        }
        for p in &self.pairs {
            let k = s.pairs.entry(p.kind.as_str().to_string()).or_default();
            k.total += 1;
            if p.first_through == p.track_a {
                k.first_is_a += 1;
            } else {
                k.first_is_b += 1;
            }
        }
        s.max_stopped_s = self
            .tracks_meta
            .iter()
            .map(|m| m.stopped_frames as f64 / self.meta.fps)
            .fold(0.0, f64::max);
        s
    }
}

/// Counts of a ground-truth folder.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TruthSummary {
    pub n_frames: u32,
    pub vehicles: usize,
    pub maneuvers: BTreeMap<String, usize>,
    pub classes: BTreeMap<String, usize>,
    pub pairs: BTreeMap<String, PairCounts>,
    /// The longest time any vehicle stood still, seconds.
    pub max_stopped_s: f64,
}

/// Pairs of one kind and who went first.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PairCounts {
    pub total: usize,
    /// Pairs where the kind's first vehicle (GS of GS-TL) passed first.
    pub first_is_a: usize,
    pub first_is_b: usize,
}

/// A human-readable report of a ground-truth folder's counts.
pub fn format_summary(meta: &Meta, s: &TruthSummary) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "scenario {} seed {}: {} frames at {} fps ({:.1} s), {}x{} px, {} m/px",
        meta.scenario,
        meta.seed,
        meta.n_frames,
        meta.fps,
        meta.n_frames as f64 / meta.fps,
        meta.width,
        meta.height,
        meta.m_per_px
    );
    let join = |m: &BTreeMap<String, usize>| {
        m.iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        out,
        "vehicles: {} ({}; {})",
        s.vehicles,
        join(&s.maneuvers),
        join(&s.classes)
    );
    for (kind, c) in &s.pairs {
        let _ = writeln!(
            out,
            "pairs {kind}: {} (first through: track_a {}, track_b {})",
            c.total, c.first_is_a, c.first_is_b
        );
    }
    if s.pairs.is_empty() {
        let _ = writeln!(out, "pairs: none");
    }
    let _ = writeln!(out, "longest standstill: {:.1} s", s.max_stopped_s);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn small_truth() -> Truth {
        let meta = Meta {
            scenario: "unit".into(),
            seed: 1,
            fps: 10.0,
            width: 100,
            height: 80,
            n_frames: 2,
            m_per_px: 0.1,
            center_ref_px: [50.0, 40.0],
            arms: vec![ArmMeta {
                id: 0,
                heading_deg: 0.0,
                lanes_in: 1,
                lanes_out: 1,
            }],
            signal: serde_json::json!({"cycle_s": 60}),
        };
        let h1 = Homography::translation(1.5, -2.0);
        let row = |frame, id| TrackRow {
            frame,
            track_id: id,
            x_ref_px: 10.0,
            y_ref_px: 20.0,
            x_m: -4.0,
            y_m: 2.0,
            heading_rad: 0.5,
            speed_mps: 3.0,
            length_m: 4.5,
            width_m: 1.8,
            class: VehicleClass::Car,
            visible: 1,
        };
        Truth {
            meta,
            homographies: vec![
                HomographyRow::new(0, &Homography::identity()),
                HomographyRow::new(1, &h1),
            ],
            tracks: vec![row(0, 1), row(1, 1), row(1, 2)],
            tracks_meta: vec![
                TrackMetaRow {
                    track_id: 1,
                    class: VehicleClass::Car,
                    entry_arm: 0,
                    exit_arm: 0,
                    maneuver: Maneuver::GoingStraight,
                    first_frame: 0,
                    last_frame: 1,
                    stopped_frames: 0,
                },
                TrackMetaRow {
                    track_id: 2,
                    class: VehicleClass::Car,
                    entry_arm: 0,
                    exit_arm: 0,
                    maneuver: Maneuver::TurningLeft,
                    first_frame: 1,
                    last_frame: 1,
                    stopped_frames: 1,
                },
            ],
            pairs: vec![PairRow {
                kind: PairKind::GsTl,
                track_a: 1,
                track_b: 2,
                conflict_x_m: 1.0,
                conflict_y_m: -1.0,
                first_through: 2,
                pet_s: 1.25,
            }],
        }
    }

    #[test]
    fn writes_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let t = small_truth();
        t.write(dir.path()).unwrap();
        let back = Truth::read(dir.path()).unwrap();
        assert_eq!(back, t);
        let s = back.summary();
        assert_eq!(s.vehicles, 2);
        assert_eq!(s.pairs["GS-TL"].first_is_b, 1);
    }

    fn serde_header<T: Serialize>(row: &T) -> String {
        let mut w = csv::Writer::from_writer(vec![]);
        w.serialize(row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        text.lines().next().unwrap().to_string()
    }

    #[test]
    fn headers_match_the_fields_and_the_format_document() {
        let t = small_truth();
        assert_eq!(serde_header(&t.homographies[0]), HomographyRow::HEADER);
        assert_eq!(serde_header(&t.tracks[0]), TrackRow::HEADER);
        assert_eq!(serde_header(&t.tracks_meta[0]), TrackMetaRow::HEADER);
        assert_eq!(serde_header(&t.pairs[0]), PairRow::HEADER);
    }

    #[test]
    fn empty_tables_keep_their_header() {
        let dir = tempfile::tempdir().unwrap();
        let mut t = small_truth();
        t.pairs.clear();
        t.write(dir.path()).unwrap();
        let text = std::fs::read_to_string(TruthPaths::new(dir.path()).pairs()).unwrap();
        assert!(text.starts_with("kind,track_a,"));
        assert!(Truth::read(dir.path()).unwrap().pairs.is_empty());
    }

    #[test]
    fn inconsistent_files_are_rejected() {
        let mut t = small_truth();
        t.tracks_meta[0].last_frame = 5;
        assert!(t.validate().unwrap_err().contains("meta says"));
        let mut t = small_truth();
        t.homographies[0] = HomographyRow::new(0, &Homography::translation(1.0, 0.0));
        assert!(t.validate().unwrap_err().contains("identity"));
        let mut t = small_truth();
        t.pairs[0].first_through = 9;
        assert!(t.validate().is_err());
    }
}
