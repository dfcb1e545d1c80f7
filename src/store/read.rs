//! Reading recordings back: the list, and one recording whole.

use super::raw::{Bind, point_columns, point_from_raw};
use super::{Store, StoreError};
use crate::dataset::{InteractionPair, Recording, RecordingMeta, RecordingSummary, Track};
use crate::types::{RecordingId, SectionId, TrackId};
use sqlx::Row;

/// Maps a text column to its enum, reporting a bad value as a decode error.
fn parse_col<T: std::str::FromStr>(
    row: &sqlx::sqlite::SqliteRow,
    col: &str,
) -> Result<T, sqlx::Error>
where
    T::Err: std::error::Error + Send + Sync + 'static,
{
    let s: String = row.try_get(col)?;
    s.parse::<T>().map_err(|e| sqlx::Error::ColumnDecode {
        index: col.to_string(),
        source: Box::new(e),
    })
}

fn opt_parse_col<T: std::str::FromStr>(
    row: &sqlx::sqlite::SqliteRow,
    col: &str,
) -> Result<Option<T>, sqlx::Error>
where
    T::Err: std::error::Error + Send + Sync + 'static,
{
    let s: Option<String> = row.try_get(col)?;
    s.map(|s| {
        s.parse::<T>().map_err(|e| sqlx::Error::ColumnDecode {
            index: col.to_string(),
            source: Box::new(e),
        })
    })
    .transpose()
}

impl Store {
    /// All recordings, oldest first, with their counts.
    pub async fn list_recordings(&self) -> Result<Vec<RecordingSummary>, StoreError> {
        let rows = sqlx::query(
            "SELECT r.id, s.name AS site, r.name, r.fps, r.n_frames, r.created_at, \
             (SELECT count(*) FROM tracks t WHERE t.recording_id = r.id) AS n_tracks, \
             (SELECT count(*) FROM pairs p WHERE p.recording_id = r.id) AS n_pairs \
             FROM recordings r LEFT JOIN sites s ON s.id = r.site_id ORDER BY r.id",
        )
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                let fps: f64 = r.try_get("fps")?;
                let n_frames: i64 = r.try_get("n_frames")?;
                Ok(RecordingSummary {
                    id: RecordingId(r.try_get("id")?),
                    site: r.try_get::<Option<String>, _>("site")?.unwrap_or_default(),
                    name: r.try_get("name")?,
                    fps,
                    n_frames: n_frames as u32,
                    duration_s: n_frames as f64 / fps,
                    n_tracks: r.try_get::<i64, _>("n_tracks")? as u64,
                    n_pairs: r.try_get::<i64, _>("n_pairs")? as u64,
                    created_at: r.try_get("created_at")?,
                })
            })
            .collect::<Result<_, sqlx::Error>>()
            .map_err(StoreError::from)
    }

    /// One recording with everything of it, points sorted by (track, frame).
    pub async fn read_recording(&self, id: RecordingId) -> Result<Recording, StoreError> {
        let row = sqlx::query(
            "SELECT s.name AS site, r.* FROM recordings r LEFT JOIN sites s ON s.id = r.site_id WHERE r.id = ?",
        )
        .bind(id.0)
        .fetch_optional(&self.pool)
        .await?
        .ok_or(StoreError::RecordingNotFound(id.0))?;
        let meta = meta_from_row(&row, id)?;

        let tracks = sqlx::query("SELECT * FROM tracks WHERE recording_id = ? ORDER BY track_id")
            .bind(id.0)
            .fetch_all(&self.pool)
            .await?
            .iter()
            .map(track_from_row)
            .collect::<Result<Vec<_>, sqlx::Error>>()?;

        let points = self
            .raw_rows(
                concat!(
                    "SELECT ",
                    point_columns!(""),
                    " FROM track_points WHERE recording_id = ? ORDER BY track_id, frame"
                ),
                &[Bind::I64(id.0)],
                point_from_raw,
            )
            .await?;

        let pairs = sqlx::query("SELECT * FROM pairs WHERE recording_id = ? ORDER BY id")
            .bind(id.0)
            .fetch_all(&self.pool)
            .await?
            .iter()
            .map(pair_from_row)
            .collect::<Result<Vec<_>, sqlx::Error>>()?;

        Ok(Recording {
            meta,
            tracks,
            points,
            pairs,
        })
    }
}

/// A recording row (joined with its site's name as `site`) as metadata.
pub(super) fn meta_from_row(
    row: &sqlx::sqlite::SqliteRow,
    id: RecordingId,
) -> Result<RecordingMeta, StoreError> {
    let config_text: String = row.try_get("config_json")?;
    Ok(RecordingMeta {
        site: row
            .try_get::<Option<String>, _>("site")?
            .unwrap_or_default(),
        name: row.try_get("name")?,
        video_path: row.try_get("video_path")?,
        video_sha256: row.try_get("video_sha256")?,
        fps: row.try_get("fps")?,
        width_px: row.try_get::<i64, _>("width_px")? as u32,
        height_px: row.try_get::<i64, _>("height_px")? as u32,
        n_frames: row.try_get::<i64, _>("n_frames")? as u32,
        m_per_px: row.try_get("m_per_px")?,
        center_ref_px: [
            row.try_get("center_x_ref_px")?,
            row.try_get("center_y_ref_px")?,
        ],
        start_time_ms: row.try_get("start_time_ms")?,
        tool_version: row.try_get("tool_version")?,
        config: serde_json::from_str(&config_text)
            .map_err(|e| StoreError::Invalid(format!("recording {}: config_json: {e}", id.0)))?,
    })
}

/// One row of tracks as a track summary.
pub(super) fn track_from_row(r: &sqlx::sqlite::SqliteRow) -> Result<Track, sqlx::Error> {
    Ok(Track {
        track_id: TrackId(r.try_get("track_id")?),
        class: parse_col(r, "class")?,
        length_m: r.try_get("length_m")?,
        width_m: r.try_get("width_m")?,
        first_frame: r.try_get::<i64, _>("first_frame")? as u32,
        last_frame: r.try_get::<i64, _>("last_frame")? as u32,
        maneuver: opt_parse_col(r, "maneuver")?,
        entry_section: r
            .try_get::<Option<i64>, _>("entry_section")?
            .map(|s| SectionId(s as u32)),
        exit_section: r
            .try_get::<Option<i64>, _>("exit_section")?
            .map(|s| SectionId(s as u32)),
    })
}

/// One row of pairs as a pair.
pub(super) fn pair_from_row(r: &sqlx::sqlite::SqliteRow) -> Result<InteractionPair, sqlx::Error> {
    Ok(InteractionPair {
        kind: parse_col(r, "kind")?,
        track_a: TrackId(r.try_get("track_a")?),
        track_b: TrackId(r.try_get("track_b")?),
        conflict_x_m: r.try_get("conflict_x_m")?,
        conflict_y_m: r.try_get("conflict_y_m")?,
        first_through: TrackId(r.try_get("first_through")?),
        pet_s: r.try_get("pet_s")?,
    })
}
