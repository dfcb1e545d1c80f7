//! Ingest jobs: one row per video (by content hash) with its state — queued, running
//! (with the worker's pid and a heartbeat), done (with its recording), failed (with its
//! error) — its attempts and per-stage timings. Claims are single SQL statements, so two
//! workers (two cron runs) never take the same video; a running job whose heartbeat is
//! older than the stale limit (its worker died) is taken over.

use super::{Store, StoreError};
use crate::types::RecordingId;
use serde::Serialize;

/// What a claim found.
#[derive(Debug, Clone, PartialEq)]
pub enum Claim {
    /// This worker now runs the job.
    Claimed(i64),
    /// The video is a recording already.
    AlreadyIngested(RecordingId),
    /// Another worker runs it (its heartbeat is fresh).
    RunningElsewhere { pid: Option<i64> },
    /// It failed before (and retrying was not asked for).
    FailedBefore(String),
}

/// A job as listed.
#[derive(Debug, Clone, Serialize, sqlx::FromRow)]
pub struct JobRow {
    pub id: i64,
    pub video_path: String,
    pub video_sha256: String,
    pub status: String,
    pub error: Option<String>,
    pub attempts: i64,
    pub recording_id: Option<i64>,
    pub stage_timings_json: String,
    pub worker_pid: Option<i64>,
    pub heartbeat_at: Option<String>,
}

/// Who claims which video.
#[derive(Debug, Clone, Copy)]
pub struct ClaimRequest<'a> {
    pub path: &'a str,
    pub sha: &'a str,
    pub tool_version: &'a str,
    pub config_json: &'a str,
    /// The claiming process.
    pub pid: i64,
    /// A running job silent for this long has lost its worker, s.
    pub stale_s: u32,
    pub retry_failed: bool,
}

#[derive(sqlx::FromRow)]
struct JobState {
    status: String,
    error: Option<String>,
    worker_pid: Option<i64>,
    recording_id: Option<i64>,
}

impl Store {
    /// Records a video as queued unless it has a job already.
    pub async fn queue_job(
        &self,
        path: &str,
        sha: &str,
        tool_version: &str,
    ) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO jobs (video_path, video_sha256, status, tool_version) VALUES (?, ?, 'queued', ?) \
             ON CONFLICT (video_sha256) DO NOTHING",
        )
        .bind(path)
        .bind(sha)
        .bind(tool_version)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Claims the job of a video for this process: a queued job, a failed one when
    /// `retry_failed`, a running one whose heartbeat is older than `stale_s`, or a new
    /// one.
    pub async fn claim_job(&self, req: &ClaimRequest<'_>) -> Result<Claim, StoreError> {
        let ClaimRequest {
            path,
            sha,
            tool_version,
            config_json,
            pid,
            stale_s,
            retry_failed,
        } = *req;
        let rec: Option<i64> =
            sqlx::query_scalar("SELECT id FROM recordings WHERE video_sha256 = ?")
                .bind(sha)
                .fetch_optional(&self.pool)
                .await?;
        if let Some(id) = rec {
            // A job left running when its worker died after the commit is done.
            sqlx::query(
                "UPDATE jobs SET status = 'done', recording_id = ?, finished_at = COALESCE(finished_at, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')) \
                 WHERE video_sha256 = ? AND status != 'done'",
            )
            .bind(id)
            .bind(sha)
            .execute(&self.pool)
            .await?;
            return Ok(Claim::AlreadyIngested(RecordingId(id)));
        }
        for _ in 0..3 {
            let claimed: Option<i64> = sqlx::query_scalar(
                "UPDATE jobs SET status = 'running', attempts = attempts + 1, error = NULL, \
                 video_path = ?, tool_version = ?, config_json = ?, worker_pid = ?, \
                 started_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), heartbeat_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), finished_at = NULL \
                 WHERE video_sha256 = ? AND (status = 'queued' \
                   OR (status = 'failed' AND ?) \
                   OR (status = 'running' AND (heartbeat_at IS NULL OR heartbeat_at < strftime('%Y-%m-%dT%H:%M:%fZ', 'now', ?)))) \
                 RETURNING id",
            )
            .bind(path)
            .bind(tool_version)
            .bind(config_json)
            .bind(pid)
            .bind(sha)
            .bind(retry_failed)
            .bind(format!("-{stale_s} seconds"))
            .fetch_optional(&self.pool)
            .await?;
            if let Some(id) = claimed {
                return Ok(Claim::Claimed(id));
            }
            let row: Option<JobState> = sqlx::query_as(
                "SELECT status, error, worker_pid, recording_id FROM jobs WHERE video_sha256 = ?",
            )
            .bind(sha)
            .fetch_optional(&self.pool)
            .await?;
            match row {
                Some(j) if j.status == "running" => {
                    return Ok(Claim::RunningElsewhere { pid: j.worker_pid });
                }
                Some(j) if j.status == "failed" => {
                    return Ok(Claim::FailedBefore(j.error.unwrap_or_default()));
                }
                Some(JobState {
                    recording_id: Some(r),
                    ..
                }) => {
                    return Ok(Claim::AlreadyIngested(RecordingId(r)));
                }
                Some(_) => {}
                None => {
                    let id: Option<i64> = sqlx::query_scalar(
                        "INSERT INTO jobs (video_path, video_sha256, status, attempts, tool_version, config_json, \
                         worker_pid, started_at, heartbeat_at) VALUES (?, ?, 'running', 1, ?, ?, ?, strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), strftime('%Y-%m-%dT%H:%M:%fZ', 'now')) \
                         ON CONFLICT (video_sha256) DO NOTHING RETURNING id",
                    )
                    .bind(path)
                    .bind(sha)
                    .bind(tool_version)
                    .bind(config_json)
                    .bind(pid)
                    .fetch_optional(&self.pool)
                    .await?;
                    if let Some(id) = id {
                        return Ok(Claim::Claimed(id));
                    }
                }
            }
        }
        Ok(Claim::RunningElsewhere { pid: None })
    }

    /// Takes over the running job of a video whose worker `dead_pid` is known to be gone
    /// (the caller checked), for `pid`. Only one claimant can win: the condition names
    /// the dead worker.
    pub async fn take_over_job(
        &self,
        sha: &str,
        dead_pid: i64,
        pid: i64,
    ) -> Result<Option<i64>, StoreError> {
        Ok(sqlx::query_scalar(
            "UPDATE jobs SET worker_pid = ?, attempts = attempts + 1, \
             started_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now'), heartbeat_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') \
             WHERE video_sha256 = ? AND status = 'running' AND worker_pid = ? RETURNING id",
        )
        .bind(pid)
        .bind(sha)
        .bind(dead_pid)
        .fetch_optional(&self.pool)
        .await?)
    }

    /// Refreshes a running job's heartbeat.
    pub async fn heartbeat(&self, job: i64) -> Result<(), StoreError> {
        sqlx::query(
            "UPDATE jobs SET heartbeat_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') WHERE id = ? AND status = 'running'",
        )
        .bind(job)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Ends a job: done with its recording, or failed with its error.
    pub async fn finish_job(
        &self,
        job: i64,
        outcome: Result<RecordingId, String>,
        stage_timings_json: &str,
    ) -> Result<(), StoreError> {
        let (status, rec, err) = match outcome {
            Ok(r) => ("done", Some(r.0), None),
            Err(e) => ("failed", None, Some(e)),
        };
        sqlx::query(
            "UPDATE jobs SET status = ?, recording_id = ?, error = ?, stage_timings_json = ?, \
             finished_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now') WHERE id = ?",
        )
        .bind(status)
        .bind(rec)
        .bind(err)
        .bind(stage_timings_json)
        .bind(job)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Every job, newest first.
    pub async fn list_jobs(&self) -> Result<Vec<JobRow>, StoreError> {
        Ok(sqlx::query_as::<_, JobRow>(
            "SELECT id, video_path, video_sha256, status, error, attempts, recording_id, \
             stage_timings_json, worker_pid, heartbeat_at FROM jobs ORDER BY id DESC",
        )
        .fetch_all(&self.pool)
        .await?)
    }
}
