//! Writing a whole recording in one transaction, so that it is visible all at once or
//! not at all.

use super::{Store, StoreError};
use crate::dataset::{Recording, TrackPoint};
use crate::types::RecordingId;
use sqlx::{QueryBuilder, Sqlite};
use std::collections::BTreeSet;

/// Rows per multi-row INSERT; 16 columns × 2000 stays far below SQLite's variable limit.
const POINT_CHUNK: usize = 2000;

impl Recording {
    /// Checks what the schema cannot: every point and pair names a track of the
    /// recording, points are sorted and within the frame range of their track.
    pub fn validate(&self) -> Result<(), String> {
        let ids: BTreeSet<i64> = self.tracks.iter().map(|t| t.track_id.0).collect();
        if ids.len() != self.tracks.len() {
            return Err("duplicate track ids".into());
        }
        if let Some(bad) = ids
            .iter()
            .find(|&&id| !(1..crate::types::GlobalTrackId::SPAN).contains(&id))
        {
            return Err(format!("track id {bad} outside 1..1000000"));
        }
        let by_id: std::collections::BTreeMap<i64, &crate::dataset::Track> =
            self.tracks.iter().map(|t| (t.track_id.0, t)).collect();
        for w in self.points.windows(2) {
            if (w[0].track_id, w[0].frame) >= (w[1].track_id, w[1].frame) {
                return Err(format!(
                    "points not sorted by (track, frame) at track {} frame {}",
                    w[1].track_id, w[1].frame
                ));
            }
        }
        for p in &self.points {
            let t = by_id
                .get(&p.track_id.0)
                .ok_or_else(|| format!("point of unknown track {}", p.track_id))?;
            if p.frame < t.first_frame || p.frame > t.last_frame {
                return Err(format!(
                    "track {} has a point at frame {} outside {}..={}",
                    t.track_id, p.frame, t.first_frame, t.last_frame
                ));
            }
            if p.frame >= self.meta.n_frames {
                return Err(format!(
                    "point at frame {} >= n_frames {}",
                    p.frame, self.meta.n_frames
                ));
            }
        }
        for pair in &self.pairs {
            for id in [pair.track_a, pair.track_b] {
                if !ids.contains(&id.0) {
                    return Err(format!("pair names unknown track {id}"));
                }
            }
        }
        Ok(())
    }
}

fn push_points(qb: &mut QueryBuilder<Sqlite>, rec_id: i64, points: &[TrackPoint]) {
    qb.push(
        "INSERT INTO track_points (recording_id, track_id, frame, x_m, y_m, vx_mps, vy_mps, \
         ax_mps2, ay_mps2, heading_rad, section_id, lane_id, s_m, d_m, interpolated) ",
    );
    qb.push_values(points, |mut b, p| {
        b.push_bind(rec_id)
            .push_bind(p.track_id.0)
            .push_bind(p.frame as i64)
            .push_bind(p.x_m)
            .push_bind(p.y_m)
            .push_bind(p.vx_mps)
            .push_bind(p.vy_mps)
            .push_bind(p.ax_mps2)
            .push_bind(p.ay_mps2)
            .push_bind(p.heading_rad)
            .push_bind(p.road.map(|r| r.section_id.0 as i64))
            .push_bind(p.road.map(|r| r.lane_id.0 as i64))
            .push_bind(p.road.map(|r| r.s_m))
            .push_bind(p.road.map(|r| r.d_m))
            .push_bind(p.interpolated as i64);
    });
}

impl Store {
    /// Writes a recording with all its tracks, points and pairs in one transaction and
    /// returns its id. A video already in the store (same content hash) is refused.
    pub async fn write_recording(&self, rec: &Recording) -> Result<RecordingId, StoreError> {
        rec.validate().map_err(StoreError::Invalid)?;
        let m = &rec.meta;
        let mut tx = self.pool.begin().await?;

        let exists: Option<i64> =
            sqlx::query_scalar("SELECT id FROM recordings WHERE video_sha256 = ?")
                .bind(&m.video_sha256)
                .fetch_optional(&mut *tx)
                .await?;
        if exists.is_some() {
            return Err(StoreError::DuplicateVideo(m.video_sha256.clone()));
        }

        sqlx::query("INSERT INTO sites (name) VALUES (?) ON CONFLICT (name) DO NOTHING")
            .bind(&m.site)
            .execute(&mut *tx)
            .await?;
        let site_id: i64 = sqlx::query_scalar("SELECT id FROM sites WHERE name = ?")
            .bind(&m.site)
            .fetch_one(&mut *tx)
            .await?;

        let rec_id: i64 = sqlx::query_scalar(
            "INSERT INTO recordings (site_id, name, video_path, video_sha256, fps, width_px, height_px, \
             n_frames, m_per_px, center_x_ref_px, center_y_ref_px, start_time_ms, tool_version, config_json) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
        )
        .bind(site_id)
        .bind(&m.name)
        .bind(&m.video_path)
        .bind(&m.video_sha256)
        .bind(m.fps)
        .bind(m.width_px as i64)
        .bind(m.height_px as i64)
        .bind(m.n_frames as i64)
        .bind(m.m_per_px)
        .bind(m.center_ref_px[0])
        .bind(m.center_ref_px[1])
        .bind(m.start_time_ms)
        .bind(&m.tool_version)
        .bind(m.config.to_string())
        .fetch_one(&mut *tx)
        .await?;

        for chunk in rec.tracks.chunks(POINT_CHUNK) {
            let mut qb = QueryBuilder::<Sqlite>::new(
                "INSERT INTO tracks (recording_id, track_id, class, length_m, width_m, first_frame, \
                 last_frame, maneuver, entry_section, exit_section) ",
            );
            qb.push_values(chunk, |mut b, t| {
                b.push_bind(rec_id)
                    .push_bind(t.track_id.0)
                    .push_bind(t.class.as_str())
                    .push_bind(t.length_m)
                    .push_bind(t.width_m)
                    .push_bind(t.first_frame as i64)
                    .push_bind(t.last_frame as i64)
                    .push_bind(t.maneuver.map(|x| x.as_str()))
                    .push_bind(t.entry_section.map(|s| s.0 as i64))
                    .push_bind(t.exit_section.map(|s| s.0 as i64));
            });
            qb.build().execute(&mut *tx).await?;
        }

        for chunk in rec.points.chunks(POINT_CHUNK) {
            let mut qb = QueryBuilder::<Sqlite>::new("");
            push_points(&mut qb, rec_id, chunk);
            qb.build().execute(&mut *tx).await?;
        }

        for chunk in rec.pairs.chunks(POINT_CHUNK) {
            let mut qb = QueryBuilder::<Sqlite>::new(
                "INSERT INTO pairs (recording_id, kind, track_a, track_b, conflict_x_m, conflict_y_m, \
                 first_through, pet_s) ",
            );
            qb.push_values(chunk, |mut b, p| {
                b.push_bind(rec_id)
                    .push_bind(p.kind.as_str())
                    .push_bind(p.track_a.0)
                    .push_bind(p.track_b.0)
                    .push_bind(p.conflict_x_m)
                    .push_bind(p.conflict_y_m)
                    .push_bind(p.first_through.0)
                    .push_bind(p.pet_s);
            });
            qb.build().execute(&mut *tx).await?;
        }

        tx.commit().await?;
        Ok(RecordingId(rec_id))
    }

    /// Deletes a recording and everything of it.
    pub async fn delete_recording(&self, id: RecordingId) -> Result<(), StoreError> {
        let n = sqlx::query("DELETE FROM recordings WHERE id = ?")
            .bind(id.0)
            .execute(&self.pool)
            .await?;
        if n.rows_affected() == 0 {
            return Err(StoreError::RecordingNotFound(id.0));
        }
        Ok(())
    }
}
