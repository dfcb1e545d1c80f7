//! Trained prediction models in the database: `urbanflow train` records each model set
//! (its version, metadata and the model file's bytes); the API loads the newest.

use super::{Store, StoreError};
use serde::Serialize;

/// A stored model set, without its bytes.
#[derive(Debug, Clone, PartialEq, Serialize, sqlx::FromRow)]
pub struct ModelRow {
    pub id: i64,
    pub version: String,
    pub created_at: String,
    pub tool_version: String,
    pub file_path: String,
    pub metadata_json: String,
}

/// What a new model row holds.
#[derive(Debug, Clone, Copy)]
pub struct NewModel<'a> {
    pub version: &'a str,
    pub created_at: &'a str,
    pub tool_version: &'a str,
    pub file_path: &'a str,
    pub metadata_json: &'a str,
    pub bytes: &'a [u8],
}

impl Store {
    /// Records a model set; returns its id.
    pub async fn insert_model(&self, m: &NewModel<'_>) -> Result<i64, StoreError> {
        let id: i64 = sqlx::query_scalar(
            "INSERT INTO prediction_models (version, created_at, tool_version, file_path, metadata_json, model) \
             VALUES (?, ?, ?, ?, ?, ?) RETURNING id",
        )
        .bind(m.version)
        .bind(m.created_at)
        .bind(m.tool_version)
        .bind(m.file_path)
        .bind(m.metadata_json)
        .bind(m.bytes)
        .fetch_one(&self.pool)
        .await?;
        Ok(id)
    }

    /// The id of the newest model set, if any (a cheap check before reloading).
    pub async fn newest_model_id(&self) -> Result<Option<i64>, StoreError> {
        Ok(sqlx::query_scalar("SELECT max(id) FROM prediction_models")
            .fetch_one(&self.pool)
            .await?)
    }

    /// The newest model set and its bytes.
    pub async fn newest_model(&self) -> Result<Option<(ModelRow, Vec<u8>)>, StoreError> {
        let row: Option<ModelRow> = sqlx::query_as(
            "SELECT id, version, created_at, tool_version, file_path, metadata_json \
             FROM prediction_models ORDER BY id DESC LIMIT 1",
        )
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let bytes: Vec<u8> = sqlx::query_scalar("SELECT model FROM prediction_models WHERE id = ?")
            .bind(row.id)
            .fetch_one(&self.pool)
            .await?;
        Ok(Some((row, bytes)))
    }

    /// Every model set, newest first, without bytes.
    pub async fn list_models(&self) -> Result<Vec<ModelRow>, StoreError> {
        Ok(sqlx::query_as(
            "SELECT id, version, created_at, tool_version, file_path, metadata_json \
             FROM prediction_models ORDER BY id DESC",
        )
        .fetch_all(&self.pool)
        .await?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn the_newest_model_is_the_last_recorded() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("m.db")).await.unwrap();
        assert_eq!(store.newest_model_id().await.unwrap(), None);
        assert!(store.newest_model().await.unwrap().is_none());
        for (v, b) in [("a", b"one".as_slice()), ("b", b"two".as_slice())] {
            store
                .insert_model(&NewModel {
                    version: v,
                    created_at: "2026-12-15T00:00:00Z",
                    tool_version: "t",
                    file_path: "f",
                    metadata_json: "{}",
                    bytes: b,
                })
                .await
                .unwrap();
        }
        let (row, bytes) = store.newest_model().await.unwrap().unwrap();
        assert_eq!(
            (row.version.as_str(), bytes.as_slice()),
            ("b", b"two".as_slice())
        );
        assert_eq!(store.newest_model_id().await.unwrap(), Some(row.id));
        assert_eq!(store.list_models().await.unwrap().len(), 2);
        // A version is recorded once.
        let again = store
            .insert_model(&NewModel {
                version: "a",
                created_at: "x",
                tool_version: "t",
                file_path: "f",
                metadata_json: "{}",
                bytes: b"",
            })
            .await;
        assert!(again.is_err());
    }
}
