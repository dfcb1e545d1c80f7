-- UrbanFlow schema, version 1.
-- Units are SI (m, s, m/s, m/s², rad); positions are in the recording's world frame
-- (metres, origin at the intersection centre, x right and y up in the reference image).
-- Frames are 0-based. Never edit this file once it has landed: add a new migration.

-- A surveyed or inferred intersection (its site model as JSON; see docs of the site file).
CREATE TABLE sites (
    id          INTEGER PRIMARY KEY,
    name        TEXT    NOT NULL UNIQUE,
    config_json TEXT    NOT NULL DEFAULT '{}',
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- One processed video. A recording exists only once all of its tracks, points and pairs
-- are committed: the store writes them in the same transaction.
CREATE TABLE recordings (
    id               INTEGER PRIMARY KEY,
    site_id          INTEGER REFERENCES sites (id) ON DELETE RESTRICT,
    name             TEXT    NOT NULL,
    video_path       TEXT    NOT NULL,
    video_sha256     TEXT    NOT NULL UNIQUE,
    fps              REAL    NOT NULL CHECK (fps > 0),
    width_px         INTEGER NOT NULL CHECK (width_px > 0),
    height_px        INTEGER NOT NULL CHECK (height_px > 0),
    n_frames         INTEGER NOT NULL CHECK (n_frames >= 0),
    m_per_px         REAL    NOT NULL CHECK (m_per_px > 0),
    center_x_ref_px  REAL    NOT NULL,
    center_y_ref_px  REAL    NOT NULL,
    -- Wall-clock time of frame 0 in ms since the Unix epoch, when known.
    start_time_ms    INTEGER,
    tool_version     TEXT    NOT NULL,
    config_json      TEXT    NOT NULL DEFAULT '{}',
    created_at       TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

-- One vehicle from entry to exit.
CREATE TABLE tracks (
    recording_id   INTEGER NOT NULL REFERENCES recordings (id) ON DELETE CASCADE,
    track_id       INTEGER NOT NULL,
    class          TEXT    NOT NULL CHECK (class IN ('car', 'van', 'truck', 'bus', 'motorcycle')),
    length_m       REAL    NOT NULL CHECK (length_m > 0),
    width_m        REAL    NOT NULL CHECK (width_m > 0),
    first_frame    INTEGER NOT NULL,
    last_frame     INTEGER NOT NULL,
    -- NULL when the track does not cross the intersection.
    maneuver       TEXT    CHECK (maneuver IN ('GS', 'TL', 'TR', 'U')),
    entry_section  INTEGER,
    exit_section   INTEGER,
    PRIMARY KEY (recording_id, track_id),
    CHECK (last_frame >= first_frame)
) WITHOUT ROWID;

CREATE INDEX tracks_by_maneuver ON tracks (recording_id, maneuver);

-- The smoothed state of one vehicle in one frame, with its road-frame coordinates.
CREATE TABLE track_points (
    recording_id  INTEGER NOT NULL,
    track_id      INTEGER NOT NULL,
    frame         INTEGER NOT NULL,
    x_m           REAL    NOT NULL,
    y_m           REAL    NOT NULL,
    vx_mps        REAL    NOT NULL,
    vy_mps        REAL    NOT NULL,
    ax_mps2       REAL    NOT NULL,
    ay_mps2       REAL    NOT NULL,
    heading_rad   REAL    NOT NULL,
    -- Road frame: section 0 is the intersection box, lanes count from 1 at the centre
    -- line (0 = none); s along the section's reference line from the stop line, d across.
    section_id    INTEGER,
    lane_id       INTEGER,
    s_m           REAL,
    d_m           REAL,
    -- 1 where the point fills a gap between detections rather than following one.
    interpolated  INTEGER NOT NULL DEFAULT 0 CHECK (interpolated IN (0, 1)),
    PRIMARY KEY (recording_id, track_id, frame),
    FOREIGN KEY (recording_id, track_id)
        REFERENCES tracks (recording_id, track_id) ON DELETE CASCADE
) WITHOUT ROWID;

CREATE INDEX track_points_by_frame ON track_points (recording_id, frame);

-- Two vehicles from opposite approaches whose paths cross within 10 s of each other.
CREATE TABLE pairs (
    id             INTEGER PRIMARY KEY,
    recording_id   INTEGER NOT NULL REFERENCES recordings (id) ON DELETE CASCADE,
    kind           TEXT    NOT NULL CHECK (kind IN ('GS-TL', 'TL-TR', 'OTHER')),
    track_a        INTEGER NOT NULL,
    track_b        INTEGER NOT NULL,
    conflict_x_m   REAL    NOT NULL,
    conflict_y_m   REAL    NOT NULL,
    first_through  INTEGER NOT NULL,
    -- Post-encroachment time: first vehicle leaving the conflict point to the second
    -- reaching it, seconds.
    pet_s          REAL    NOT NULL,
    UNIQUE (recording_id, track_a, track_b),
    CHECK (track_a <> track_b),
    CHECK (first_through IN (track_a, track_b)),
    FOREIGN KEY (recording_id, track_a) REFERENCES tracks (recording_id, track_id) ON DELETE CASCADE,
    FOREIGN KEY (recording_id, track_b) REFERENCES tracks (recording_id, track_id) ON DELETE CASCADE
);

CREATE INDEX pairs_by_kind ON pairs (kind, recording_id);

-- One ingest of one video file: the worker's queue and its history.
CREATE TABLE jobs (
    id                  INTEGER PRIMARY KEY,
    video_path          TEXT    NOT NULL,
    video_sha256        TEXT    NOT NULL,
    status              TEXT    NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed')),
    error               TEXT,
    attempts            INTEGER NOT NULL DEFAULT 0,
    tool_version        TEXT    NOT NULL,
    config_json         TEXT    NOT NULL DEFAULT '{}',
    stage_timings_json  TEXT    NOT NULL DEFAULT '{}',
    recording_id        INTEGER REFERENCES recordings (id) ON DELETE SET NULL,
    created_at          TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    started_at          TEXT,
    finished_at         TEXT
);

CREATE INDEX jobs_by_hash ON jobs (video_sha256);
CREATE INDEX jobs_by_status ON jobs (status);
