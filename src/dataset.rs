//! The dataset's records: a recording with its tracks, their per-frame points in world
//! and road coordinates, and the interacting pairs. Plain data; the store persists it and
//! the exports read it.

use crate::types::{LaneId, Maneuver, PairKind, RecordingId, SectionId, TrackId, VehicleClass};
use serde::{Deserialize, Serialize};

/// What is known about a recording before its tracks (one video of one site).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingMeta {
    /// Site name (created on first use).
    pub site: String,
    pub name: String,
    pub video_path: String,
    /// Content hash of the video file, hex; the recording's identity across renames.
    pub video_sha256: String,
    pub fps: f64,
    pub width_px: u32,
    pub height_px: u32,
    pub n_frames: u32,
    pub m_per_px: f64,
    /// Intersection centre in reference-frame pixels.
    pub center_ref_px: [f64; 2],
    /// Wall-clock time of frame 0, ms since the Unix epoch, when known.
    pub start_time_ms: Option<i64>,
    pub tool_version: String,
    /// The full configuration of the run that produced the recording.
    pub config: serde_json::Value,
}

/// One vehicle's track summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    pub track_id: TrackId,
    pub class: VehicleClass,
    pub length_m: f64,
    pub width_m: f64,
    pub first_frame: u32,
    pub last_frame: u32,
    /// `None` when the track does not cross the intersection.
    pub maneuver: Option<Maneuver>,
    pub entry_section: Option<SectionId>,
    pub exit_section: Option<SectionId>,
}

/// A vehicle's smoothed state in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackPoint {
    pub track_id: TrackId,
    pub frame: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub ax_mps2: f64,
    pub ay_mps2: f64,
    pub heading_rad: f64,
    pub road: Option<RoadPosition>,
    /// True where the point fills a gap between detections.
    pub interpolated: bool,
}

/// A point in the road frame of the site model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoadPosition {
    pub section_id: SectionId,
    pub lane_id: LaneId,
    /// Along the section's reference line from the stop line, m.
    pub s_m: f64,
    /// Across it, m (positive to the left of the reference line's direction).
    pub d_m: f64,
}

/// Two vehicles from opposite approaches whose paths cross.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InteractionPair {
    pub kind: PairKind,
    pub track_a: TrackId,
    pub track_b: TrackId,
    pub conflict_x_m: f64,
    pub conflict_y_m: f64,
    pub first_through: TrackId,
    pub pet_s: f64,
}

/// Everything of one recording, as written and read in one piece.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    pub meta: RecordingMeta,
    pub tracks: Vec<Track>,
    /// Sorted by (track_id, frame).
    pub points: Vec<TrackPoint>,
    pub pairs: Vec<InteractionPair>,
}

/// A recording as listed: its id, metadata and counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingSummary {
    pub id: RecordingId,
    pub site: String,
    pub name: String,
    pub fps: f64,
    pub n_frames: u32,
    pub duration_s: f64,
    pub n_tracks: u64,
    pub n_pairs: u64,
    pub created_at: String,
}

/// Points sorted by (track, frame) cut into each track's run, in order.
pub fn runs_by_track(points: &[TrackPoint]) -> Vec<&[TrackPoint]> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < points.len() {
        let id = points[i].track_id;
        let j = points[i..]
            .iter()
            .position(|p| p.track_id != id)
            .map_or(points.len(), |k| i + k);
        out.push(&points[i..j]);
        i = j;
    }
    out
}
