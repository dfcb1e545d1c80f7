//! The SQLite store: opens (creating and migrating) the database, writes a whole
//! recording in one transaction, and reads it back.
//!
//! Settings follow the design: WAL journal (readers never block the one writer),
//! synchronous NORMAL, foreign keys on, a busy timeout. The API opens the file read-only.

pub mod jobs;
pub mod models;
mod query;
mod raw;
mod read;
mod write;

use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};
use std::path::{Path, PathBuf};
use std::time::Duration;

pub use query::*;

/// The migrations in `migrations/`, embedded in the binary.
pub static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");

/// How long a connection waits on a locked database before failing.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(10);

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database {path} does not exist")]
    NotFound { path: PathBuf },
    #[error("cannot create the database directory {path}: {source}")]
    CreateDir {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a readable UrbanFlow database ({detail})")]
    Corrupt { path: PathBuf, detail: String },
    #[error(
        "database {path} has schema version {found}, this build knows up to {known}; upgrade urbanflow"
    )]
    TooNew {
        path: PathBuf,
        found: i64,
        known: i64,
    },
    #[error(
        "database {path} is not migrated (schema version {found}, need {known}); run the ingest once or `urbanflow db migrate`"
    )]
    NotMigrated {
        path: PathBuf,
        found: i64,
        known: i64,
    },
    #[error("migrating {path}: {source}")]
    Migrate {
        path: PathBuf,
        #[source]
        source: sqlx::migrate::MigrateError,
    },
    #[error("recording {0} not found")]
    RecordingNotFound(i64),
    #[error("a recording of the video with hash {0} already exists")]
    DuplicateVideo(String),
    #[error("invalid recording: {0}")]
    Invalid(String),
    #[error("database error: {0}")]
    Sql(#[from] sqlx::Error),
}

/// A handle on one UrbanFlow database file.
#[derive(Debug, Clone)]
pub struct Store {
    pool: SqlitePool,
    path: PathBuf,
}

/// The highest migration version this build embeds.
pub fn schema_version_known() -> i64 {
    MIGRATOR.iter().map(|m| m.version).max().unwrap_or(0)
}

fn base_options(path: &Path) -> SqliteConnectOptions {
    SqliteConnectOptions::new()
        .filename(path)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
        .busy_timeout(BUSY_TIMEOUT)
}

/// Turns the first error on a fresh connection into a clear message.
fn open_error(path: &Path, e: sqlx::Error) -> StoreError {
    let detail = e.to_string();
    if detail.contains("not a database")
        || detail.contains("malformed")
        || detail.contains("unsupported file format")
    {
        StoreError::Corrupt {
            path: path.to_path_buf(),
            detail,
        }
    } else if detail.contains("unable to open") {
        StoreError::Corrupt {
            path: path.to_path_buf(),
            detail: format!("cannot open: {detail}"),
        }
    } else {
        StoreError::Sql(e)
    }
}

impl Store {
    /// Opens the database for writing, creating the file (and its directory) when missing
    /// and applying any pending migrations. One writer at a time: the pool has one
    /// connection.
    pub async fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| StoreError::CreateDir {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let store = Store::connect(path, base_options(path).create_if_missing(true), 1).await?;
        let found = store.schema_version().await?;
        if found > schema_version_known() {
            return Err(StoreError::TooNew {
                path: path.to_path_buf(),
                found,
                known: schema_version_known(),
            });
        }
        MIGRATOR
            .run(&store.pool)
            .await
            .map_err(|source| StoreError::Migrate {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(store)
    }

    /// Opens an existing, migrated database read-only (the API's way): it never writes,
    /// and serves while an ingest writes thanks to WAL.
    pub async fn open_read_only(path: &Path) -> Result<Store, StoreError> {
        if !path.is_file() {
            return Err(StoreError::NotFound {
                path: path.to_path_buf(),
            });
        }
        let opts = SqliteConnectOptions::new()
            .filename(path)
            .read_only(true)
            .foreign_keys(true)
            .busy_timeout(BUSY_TIMEOUT);
        let store = Store::connect(path, opts, 4).await?;
        let (found, known) = (store.schema_version().await?, schema_version_known());
        if found > known {
            return Err(StoreError::TooNew {
                path: path.to_path_buf(),
                found,
                known,
            });
        }
        if found < known {
            return Err(StoreError::NotMigrated {
                path: path.to_path_buf(),
                found,
                known,
            });
        }
        Ok(store)
    }

    /// A pool on `path`, checked to be a readable SQLite file.
    async fn connect(
        path: &Path,
        opts: SqliteConnectOptions,
        max_connections: u32,
    ) -> Result<Store, StoreError> {
        let pool = SqlitePoolOptions::new()
            .max_connections(max_connections)
            .connect_with(opts)
            .await
            .map_err(|e| open_error(path, e))?;
        let store = Store {
            pool,
            path: path.to_path_buf(),
        };
        store.check_readable().await?;
        Ok(store)
    }

    /// Reads the schema header so that a file that is not SQLite fails now, clearly.
    async fn check_readable(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT count(*) FROM sqlite_schema")
            .fetch_one(&self.pool)
            .await
            .map(|_| ())
            .map_err(|e| open_error(&self.path, e))
    }

    /// The highest applied migration, 0 for an empty database.
    pub async fn schema_version(&self) -> Result<i64, StoreError> {
        let has_table: i64 = sqlx::query_scalar(
            "SELECT count(*) FROM sqlite_schema WHERE type = 'table' AND name = '_sqlx_migrations'",
        )
        .fetch_one(&self.pool)
        .await?;
        if has_table == 0 {
            return Ok(0);
        }
        let v: Option<i64> =
            sqlx::query_scalar("SELECT max(version) FROM _sqlx_migrations WHERE success")
                .fetch_one(&self.pool)
                .await?;
        Ok(v.unwrap_or(0))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn pool(&self) -> &SqlitePool {
        &self.pool
    }

    /// Closes the pool, checkpointing the WAL.
    pub async fn close(self) {
        self.pool.close().await;
    }
}

#[cfg(test)]
mod tests;
