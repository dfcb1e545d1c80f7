-- Trained prediction models (`urbanflow train`): one row per model set (the intention
-- network and the trajectory variants), with its metadata (features, normalisation,
-- configuration, training data, held-out figures), the file it was written to and the
-- file's bytes, so that a server with only the database can load the newest model.
CREATE TABLE prediction_models (
    id INTEGER PRIMARY KEY,
    version TEXT NOT NULL UNIQUE,
    created_at TEXT NOT NULL,
    tool_version TEXT NOT NULL,
    file_path TEXT NOT NULL,
    metadata_json TEXT NOT NULL,
    model BLOB NOT NULL
);
