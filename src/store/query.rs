//! The queries the API answers: a recording's summary and counts, tracks filtered and
//! paged by key, one track and its points, every vehicle in one frame, pairs filtered and
//! paged, and the rows of a recording streamed in frame order for the exports.
//!
//! Paging is by key (`after` = the last id of the previous page), never by offset, so a
//! page costs the same wherever it starts. Every SQL text is static; optional filters bind
//! NULL and read `(? IS NULL OR column = ?)`.

use super::raw::{
    Bind, POINT_COLUMN_COUNT, pair_columns, pair_from_raw, point_columns, point_from_raw,
    track_columns, track_from_raw,
};
use super::{Store, StoreError};
use crate::dataset::{InteractionPair, RecordingMeta, Track, TrackPoint};
use crate::types::{Maneuver, PairKind, RecordingId, TrackId, VehicleClass};
use serde::Serialize;
use sqlx::Row;
use std::collections::BTreeMap;

/// The filters of a recording's track list; `None` = any.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackFilter {
    pub maneuver: Option<Maneuver>,
    /// Tracks with at least one point in this section (0 = the intersection box).
    pub section: Option<u32>,
    /// Tracks with at least one point in this lane (of `section` when given).
    pub lane: Option<u32>,
    pub class: Option<VehicleClass>,
    /// Tracks present at or after this frame.
    pub from_frame: Option<u32>,
    /// Tracks present at or before this frame.
    pub to_frame: Option<u32>,
}

/// The filters of the pair list; `None` = any.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairFilter {
    pub recording: Option<RecordingId>,
    pub kind: Option<PairKind>,
    /// Pairs whose first vehicle through the conflict point had this maneuver.
    pub first_through: Option<Maneuver>,
    pub max_pet_s: Option<f64>,
}

/// A pair as stored: its database id and recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoredPair {
    pub id: i64,
    pub recording_id: RecordingId,
    #[serde(flatten)]
    pub pair: InteractionPair,
}

/// One vehicle in one frame: its track's summary and its state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameVehicle {
    pub track: Track,
    pub point: TrackPoint,
}

/// A recording's metadata with its counts, without its points.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingOverview {
    pub id: RecordingId,
    pub site_id: Option<i64>,
    pub meta: RecordingMeta,
    pub created_at: String,
    pub n_tracks: u64,
    pub n_points: u64,
    /// Tracks per maneuver ("unknown" for tracks that do not cross the box).
    pub maneuvers: BTreeMap<String, u64>,
    pub classes: BTreeMap<String, u64>,
    pub pairs: BTreeMap<String, u64>,
}

/// What identifies a recording's content and its timing, read cheaply.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingStamp {
    pub created_at: String,
    pub fps: f64,
    pub n_frames: u32,
}

fn track_from_row(r: &sqlx::sqlite::SqliteRow) -> Result<Track, sqlx::Error> {
    super::read::track_from_row(r)
}

fn pair_from_row(r: &sqlx::sqlite::SqliteRow) -> Result<StoredPair, sqlx::Error> {
    Ok(StoredPair {
        id: r.try_get("id")?,
        recording_id: RecordingId(r.try_get("recording_id")?),
        pair: super::read::pair_from_row(r)?,
    })
}

async fn counts(
    store: &Store,
    sql: &'static str,
    id: RecordingId,
) -> Result<BTreeMap<String, u64>, StoreError> {
    let rows = sqlx::query(sql).bind(id.0).fetch_all(&store.pool).await?;
    rows.iter()
        .map(|r| {
            let key: Option<String> = r.try_get(0)?;
            let n: i64 = r.try_get(1)?;
            Ok((key.unwrap_or_else(|| "unknown".into()), n as u64))
        })
        .collect::<Result<_, sqlx::Error>>()
        .map_err(StoreError::from)
}

impl Store {
    /// A recording's metadata and counts; its points stay in the database.
    pub async fn recording_overview(
        &self,
        id: RecordingId,
    ) -> Result<RecordingOverview, StoreError> {
        let row = sqlx::query(
            "SELECT s.name AS site, r.* FROM recordings r LEFT JOIN sites s ON s.id = r.site_id WHERE r.id = ?",
        )
        .bind(id.0)
        .fetch_optional(&self.pool)
        .await?
        .ok_or(StoreError::RecordingNotFound(id.0))?;
        let meta = super::read::meta_from_row(&row, id)?;
        let created_at: String = row.try_get("created_at")?;
        let n_points: i64 =
            sqlx::query_scalar("SELECT count(*) FROM track_points WHERE recording_id = ?")
                .bind(id.0)
                .fetch_one(&self.pool)
                .await?;
        let maneuvers = counts(
            self,
            "SELECT maneuver, count(*) FROM tracks WHERE recording_id = ? GROUP BY maneuver ORDER BY maneuver",
            id,
        )
        .await?;
        let classes = counts(
            self,
            "SELECT class, count(*) FROM tracks WHERE recording_id = ? GROUP BY class ORDER BY class",
            id,
        )
        .await?;
        let pairs = counts(
            self,
            "SELECT kind, count(*) FROM pairs WHERE recording_id = ? GROUP BY kind ORDER BY kind",
            id,
        )
        .await?;
        Ok(RecordingOverview {
            id,
            site_id: row.try_get("site_id")?,
            meta,
            created_at,
            n_tracks: maneuvers.values().sum(),
            n_points: n_points as u64,
            maneuvers,
            classes,
            pairs,
        })
    }

    /// The site model a recording was labelled with (its configuration's `site_model`),
    /// `None` when it has none; an error when there is no such recording.
    pub async fn recording_site(
        &self,
        id: RecordingId,
    ) -> Result<Option<crate::site::SiteModel>, StoreError> {
        let config: String = sqlx::query_scalar("SELECT config_json FROM recordings WHERE id = ?")
            .bind(id.0)
            .fetch_optional(&self.pool)
            .await?
            .ok_or(StoreError::RecordingNotFound(id.0))?;
        let value: serde_json::Value = serde_json::from_str(&config)
            .map_err(|e| StoreError::Invalid(format!("recording {}: config_json: {e}", id.0)))?;
        Ok(value
            .get("site_model")
            .and_then(|v| serde_json::from_value(v.clone()).ok()))
    }

    /// When the recording was committed, and its timing; `None` when there is none.
    /// Recordings never change once written, so the commit time stamps their content.
    pub async fn recording_stamp(
        &self,
        id: RecordingId,
    ) -> Result<Option<RecordingStamp>, StoreError> {
        let row = sqlx::query("SELECT created_at, fps, n_frames FROM recordings WHERE id = ?")
            .bind(id.0)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row
            .map(|r| {
                Ok::<_, sqlx::Error>(RecordingStamp {
                    created_at: r.try_get("created_at")?,
                    fps: r.try_get("fps")?,
                    n_frames: r.try_get::<i64, _>("n_frames")? as u32,
                })
            })
            .transpose()?)
    }

    /// What changes when a recording is added or removed: (count, largest id).
    pub async fn recordings_fingerprint(&self) -> Result<(i64, i64), StoreError> {
        let row = sqlx::query("SELECT count(*), coalesce(max(id), 0) FROM recordings")
            .fetch_one(&self.pool)
            .await?;
        Ok((row.try_get(0)?, row.try_get(1)?))
    }

    /// Trajectory points in the whole database.
    pub async fn count_points(&self) -> Result<u64, StoreError> {
        let n: i64 = sqlx::query_scalar("SELECT count(*) FROM track_points")
            .fetch_one(&self.pool)
            .await?;
        Ok(n as u64)
    }

    /// Up to `limit` tracks of a recording matching `filter`, by track id, starting after
    /// track `after`.
    pub async fn tracks_page(
        &self,
        recording: RecordingId,
        filter: &TrackFilter,
        after: Option<TrackId>,
        limit: u32,
    ) -> Result<Vec<Track>, StoreError> {
        self.raw_rows(
            concat!(
                "SELECT ",
                track_columns!("t."),
                " FROM tracks t \
                 WHERE t.recording_id = ?1 AND t.track_id > ?2 \
                 AND (?3 IS NULL OR t.maneuver = ?3) \
                 AND (?4 IS NULL OR t.class = ?4) \
                 AND (?5 IS NULL OR t.last_frame >= ?5) \
                 AND (?6 IS NULL OR t.first_frame <= ?6) \
                 AND ((?7 IS NULL AND ?8 IS NULL) OR EXISTS (SELECT 1 FROM track_points p \
                      WHERE p.recording_id = t.recording_id AND p.track_id = t.track_id \
                      AND (?7 IS NULL OR p.section_id = ?7) AND (?8 IS NULL OR p.lane_id = ?8))) \
                 ORDER BY t.track_id LIMIT ?9"
            ),
            &[
                Bind::I64(recording.0),
                Bind::I64(after.map_or(i64::MIN, |t| t.0)),
                Bind::opt_text(filter.maneuver.map(|m| m.as_str())),
                Bind::opt_text(filter.class.map(|c| c.as_str())),
                Bind::opt_i64(filter.from_frame.map(i64::from)),
                Bind::opt_i64(filter.to_frame.map(i64::from)),
                Bind::opt_i64(filter.section.map(i64::from)),
                Bind::opt_i64(filter.lane.map(i64::from)),
                Bind::I64(i64::from(limit)),
            ],
            track_from_raw,
        )
        .await
    }

    /// One track's summary, `None` when the recording has no such track.
    pub async fn track(
        &self,
        recording: RecordingId,
        track: TrackId,
    ) -> Result<Option<Track>, StoreError> {
        let row = sqlx::query("SELECT * FROM tracks WHERE recording_id = ? AND track_id = ?")
            .bind(recording.0)
            .bind(track.0)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.as_ref().map(track_from_row).transpose()?)
    }

    /// A track's points in frame order, within `from..=to` when given.
    pub async fn track_points(
        &self,
        recording: RecordingId,
        track: TrackId,
        from_frame: Option<u32>,
        to_frame: Option<u32>,
    ) -> Result<Vec<TrackPoint>, StoreError> {
        self.raw_rows(
            concat!(
                "SELECT ",
                point_columns!(""),
                " FROM track_points WHERE recording_id = ? AND track_id = ? \
                 AND frame >= ? AND frame <= ? ORDER BY frame"
            ),
            &[
                Bind::I64(recording.0),
                Bind::I64(track.0),
                Bind::I64(from_frame.map_or(0, i64::from)),
                Bind::I64(to_frame.map_or(i64::MAX, i64::from)),
            ],
            point_from_raw,
        )
        .await
    }

    /// Every vehicle present in one frame, by track id. The frame index is named: without
    /// statistics (no ANALYZE) SQLite would rather walk the recording's whole primary key.
    pub async fn frame_vehicles(
        &self,
        recording: RecordingId,
        frame: u32,
    ) -> Result<Vec<FrameVehicle>, StoreError> {
        self.raw_rows(
            concat!(
                "SELECT ",
                point_columns!("p."),
                ", ",
                track_columns!("t."),
                " FROM track_points p INDEXED BY track_points_by_frame JOIN tracks t \
                 ON t.recording_id = p.recording_id AND t.track_id = p.track_id \
                 WHERE p.recording_id = ? AND p.frame = ? ORDER BY p.track_id"
            ),
            &[Bind::I64(recording.0), Bind::I64(i64::from(frame))],
            |r| {
                Ok(FrameVehicle {
                    point: point_from_raw(r)?,
                    track: track_from_raw(&r.columns_after(POINT_COLUMN_COUNT))?,
                })
            },
        )
        .await
    }

    /// Up to `limit` pairs matching `filter`, by pair id, starting after pair `after`.
    pub async fn pairs_page(
        &self,
        filter: &PairFilter,
        after: Option<i64>,
        limit: u32,
    ) -> Result<Vec<StoredPair>, StoreError> {
        self.raw_rows(
            concat!(
                "SELECT ",
                pair_columns!("p."),
                " FROM pairs p \
                 WHERE p.id > ?1 \
                 AND (?2 IS NULL OR p.recording_id = ?2) \
                 AND (?3 IS NULL OR p.kind = ?3) \
                 AND (?4 IS NULL OR p.pet_s <= ?4) \
                 AND (?5 IS NULL OR EXISTS (SELECT 1 FROM tracks t \
                      WHERE t.recording_id = p.recording_id AND t.track_id = p.first_through \
                      AND t.maneuver = ?5)) \
                 ORDER BY p.id LIMIT ?6"
            ),
            &[
                Bind::I64(after.unwrap_or(i64::MIN)),
                Bind::opt_i64(filter.recording.map(|r| r.0)),
                Bind::opt_text(filter.kind.map(|k| k.as_str())),
                Bind::opt_f64(filter.max_pet_s),
                Bind::opt_text(filter.first_through.map(|m| m.as_str())),
                Bind::I64(i64::from(limit)),
            ],
            pair_from_raw,
        )
        .await
    }

    /// One pair, `None` when there is none with this id.
    pub async fn pair(&self, id: i64) -> Result<Option<StoredPair>, StoreError> {
        let row = sqlx::query("SELECT * FROM pairs WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.pool)
            .await?;
        Ok(row.as_ref().map(pair_from_row).transpose()?)
    }

    /// Every track of a recording, by id.
    pub async fn tracks_of(&self, recording: RecordingId) -> Result<Vec<Track>, StoreError> {
        self.tracks_page(recording, &TrackFilter::default(), None, u32::MAX)
            .await
    }

    /// A recording's points in frames `from..to` (frame order, track order within a
    /// frame), only the frames that are multiples of `frame_step` (1 = every frame),
    /// which SQLite picks from the frame index before it reads the rows. Exports read a
    /// recording window by window so as not to hold it in memory.
    pub async fn points_in_frames(
        &self,
        recording: RecordingId,
        from: u32,
        to: u32,
        frame_step: u32,
    ) -> Result<Vec<TrackPoint>, StoreError> {
        self.raw_rows(
            concat!(
                "SELECT ",
                point_columns!(""),
                " FROM track_points INDEXED BY track_points_by_frame \
                 WHERE recording_id = ? AND frame >= ? AND frame < ? AND frame % ? = 0 \
                 ORDER BY frame, track_id"
            ),
            &[
                Bind::I64(recording.0),
                Bind::I64(from.into()),
                Bind::I64(to.into()),
                Bind::I64(frame_step.max(1).into()),
            ],
            point_from_raw,
        )
        .await
    }

    /// One past the last frame with a point in it (0 for a recording without points).
    pub async fn frame_end(&self, recording: RecordingId) -> Result<u32, StoreError> {
        let last: Option<i64> =
            sqlx::query_scalar("SELECT max(frame) FROM track_points WHERE recording_id = ?")
                .bind(recording.0)
                .fetch_one(&self.pool)
                .await?;
        Ok(last.map_or(0, |f| f as u32 + 1))
    }
}
