-- Jobs are claimed by one worker at a time: one job row per video (by content hash),
-- the worker's process id and a heartbeat it refreshes while it runs. A job whose
-- heartbeat is stale (its worker was killed) is taken over by the next worker.
ALTER TABLE jobs ADD COLUMN worker_pid INTEGER;
ALTER TABLE jobs ADD COLUMN heartbeat_at TEXT;
CREATE UNIQUE INDEX jobs_one_per_video ON jobs (video_sha256);
