//! `urbanflow train`: the samples of every stored recording split by recording, the
//! networks trained on the training recordings with a fixed seed, scored on the held-out
//! ones, written as a versioned model file and recorded in the database.

use super::bundle::{self, BundleError, ModelMetadata, SampleMeta};
use super::evaluate::{self, PredictionReport, TrainConfig};
use super::samples::{Sample, SampleConfig};
use std::path::{Path, PathBuf};
use urbanflow::store::models::NewModel;
use urbanflow::store::{Store, StoreError};

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Bundle(#[from] BundleError),
    #[error(
        "no training samples: the database needs recordings with interacting pairs ({train} for training, {test} held out)"
    )]
    NoSamples { train: usize, test: usize },
}

/// What `urbanflow train` did.
pub struct Trained {
    pub path: PathBuf,
    pub model_id: i64,
    pub meta: ModelMetadata,
    pub report: PredictionReport,
}

/// A version name: the UTC time to the second and the seed.
pub fn version_name(unix_ms: i64, seed: u64) -> String {
    let c = urbanflow::export::civil_time(unix_ms);
    let sec = unix_ms.div_euclid(1000).rem_euclid(60);
    format!(
        "{:04}{:02}{:02}T{:02}{:02}{sec:02}Z-seed{seed}",
        c.year, c.month, c.day, c.hour, c.minute
    )
}

fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

/// Trains on `store`'s recordings (every `test_every`-th held out), writes the model
/// file into `out_dir` and records it in `store`.
pub async fn train_and_record(
    store: &Store,
    out_dir: &Path,
    sample: &SampleConfig,
    test_every: usize,
    cfg: &TrainConfig,
) -> Result<Trained, TrainError> {
    let sets = evaluate::sample_sets(store, sample, test_every).await?;
    if sets.train.is_empty() {
        return Err(TrainError::NoSamples {
            train: sets.train.len(),
            test: sets.test.len(),
        });
    }
    let train: Vec<&Sample> = sets.train.iter().collect();
    let models = evaluate::train_models(&train, cfg, sample.horizon_len());
    let report = evaluate::report(&sets, sample, Some(&models));
    let ms = now_ms();
    let c = urbanflow::export::civil_time(ms);
    let mut meta = ModelMetadata {
        version: version_name(ms, cfg.intent.seed),
        tool_version: urbanflow::VERSION.to_string(),
        created_at: format!(
            "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}Z",
            c.year,
            c.month,
            c.day,
            c.hour,
            c.minute,
            ms.div_euclid(1000).rem_euclid(60)
        ),
        features: Vec::new(),
        normalisation: models.intent.norm.clone(),
        sample: SampleMeta {
            history_s: sample.history_s,
            horizon_s: sample.horizon_s,
            stride_s: sample.stride_s,
            test_every,
        },
        train: *cfg,
        networks: Vec::new(),
        horizon_len: sample.horizon_len(),
        train_recordings: sets.train_recordings.clone(),
        test_recordings: sets.test_recordings.clone(),
        train_samples: sets.train.len(),
        test_samples: sets.test.len(),
        train_seconds: models.train_seconds,
        losses: Vec::new(),
        metrics: serde_json::to_value(&report).unwrap_or_default(),
        direction_shrink: models.intent.direction_shrink,
        direction_shrink_in_box: Some(models.intent.direction_shrink_in_box),
    };
    let bytes = bundle::to_bytes(&models, &mut meta)?;
    let path = bundle::write(out_dir, &meta.version, &bytes, &meta)?;
    let metadata_json = serde_json::to_string(&meta).unwrap_or_default();
    let model_id = store
        .insert_model(&NewModel {
            version: &meta.version,
            created_at: &meta.created_at,
            tool_version: &meta.tool_version,
            file_path: &path.display().to_string(),
            metadata_json: &metadata_json,
            bytes: &bytes,
        })
        .await?;
    Ok(Trained {
        path,
        model_id,
        meta,
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_name_the_time_and_the_seed() {
        // 2024-05-07 08:30:00 UTC and 15 s.
        assert_eq!(version_name(1_715_070_615_000, 7), "20240507T083015Z-seed7");
    }

    #[tokio::test]
    async fn training_writes_a_model_file_and_records_it() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("t.db")).await.unwrap();
        for hash in ["a", "b"] {
            let mut rec = crate::samples::tests::crossing();
            rec.meta.video_sha256 = hash.into();
            store.write_recording(&rec).await.unwrap();
        }
        let cfg = crate::bundle::tests::tiny_config();
        let out = dir.path().join("models");
        let t = train_and_record(&store, &out, &SampleConfig::default(), 4, &cfg)
            .await
            .unwrap();
        assert!(t.path.starts_with(&out) && t.path.exists());
        assert_eq!(t.meta.train_recordings.len(), 1);
        assert_eq!(t.meta.test_recordings.len(), 1);
        assert!(t.meta.metrics["variants"].is_array());
        let (row, bytes) = store.newest_model().await.unwrap().unwrap();
        assert_eq!(
            (row.id, row.version.as_str()),
            (t.model_id, t.meta.version.as_str())
        );
        assert_eq!(bytes, std::fs::read(&t.path).unwrap());
        let loaded = bundle::read(&out).unwrap();
        assert_eq!(loaded.meta.version, t.meta.version);
        assert_eq!(loaded.meta.losses, t.meta.losses);
        assert_eq!(loaded.meta.train_recordings, t.meta.train_recordings);
        // A database without pairs has nothing to train on.
        let empty = Store::open(&dir.path().join("e.db")).await.unwrap();
        let e = train_and_record(&empty, &out, &SampleConfig::default(), 4, &cfg)
            .await
            .err()
            .unwrap();
        assert!(e.to_string().contains("no training samples"), "{e}");
    }
}
