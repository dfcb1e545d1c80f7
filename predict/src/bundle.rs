//! A trained model set as one versioned file: the intention network and the three
//! trajectory networks with everything needed to use and to trust them (features,
//! normalisation, sample and training configuration, the recordings trained on, the
//! losses and the held-out figures).
//!
//! Layout: the 8 bytes `UFPMODL1`, the metadata's length (u64, little-endian) and the
//! metadata as JSON, then each network's weights (burn's binary record at full
//! precision) as a length (u64, little-endian) and the bytes, in the order of
//! `metadata.networks`.

use super::evaluate::{Models, TrainConfig};
use super::features::{Normalisation, feature_names};
use super::intent::IntentModel;
use super::samples::SampleConfig;
use super::trajectory::{TrajectoryModel, Variant};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use urbanflow::types::RecordingId;

const MAGIC: &[u8; 8] = b"UFPMODL1";
/// The file name extension of model sets.
pub const EXTENSION: &str = "ufpm";

/// What a model file says of itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelMetadata {
    /// A name unique to this training run: UTC time and seed.
    pub version: String,
    pub tool_version: String,
    pub created_at: String,
    pub features: Vec<String>,
    pub normalisation: Normalisation,
    pub sample: SampleMeta,
    pub train: TrainConfig,
    /// "intention", then the trajectory variants.
    pub networks: Vec<String>,
    pub horizon_len: usize,
    pub train_recordings: Vec<RecordingId>,
    pub test_recordings: Vec<RecordingId>,
    pub train_samples: usize,
    pub test_samples: usize,
    pub train_seconds: f64,
    /// Mean training loss per epoch, per network (in `networks` order).
    pub losses: Vec<Vec<f32>>,
    /// The held-out figures at training time (the report of `evaluate-prediction`).
    pub metrics: serde_json::Value,
    /// The intention network's [`IntentModel::direction_shrink`] (1 in files from
    /// before it was chosen).
    #[serde(default = "all_kept")]
    pub direction_shrink: f32,
    /// Its [`IntentModel::direction_shrink_in_box`] (absent in files from before it was
    /// chosen apart: `direction_shrink` held there too).
    #[serde(default)]
    pub direction_shrink_in_box: Option<f32>,
}

fn all_kept() -> f32 {
    1.0
}

/// The sample configuration, as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SampleMeta {
    pub history_s: f64,
    pub horizon_s: f64,
    pub stride_s: f64,
    pub test_every: usize,
}

impl SampleMeta {
    pub fn config(&self) -> SampleConfig {
        SampleConfig {
            history_s: self.history_s,
            horizon_s: self.horizon_s,
            stride_s: self.stride_s,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum BundleError {
    #[error("cannot read model file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{what} is not an UrbanFlow model file ({why})")]
    Format { what: String, why: String },
    #[error(
        "model {version} was trained with {found} features, this build has {known}; retrain it with `urbanflow train`"
    )]
    Features {
        version: String,
        found: usize,
        known: usize,
    },
    #[error("no model file (*.{EXTENSION}) in {0}; train one with `urbanflow train`")]
    NoneIn(PathBuf),
    #[error("cannot write model weights: {0}")]
    Record(#[from] burn::record::RecorderError),
}

/// A model set ready to predict.
pub struct Bundle {
    pub meta: ModelMetadata,
    pub intent: IntentModel,
    /// In [`Variant::ALL`] order.
    pub trajectory: Vec<TrajectoryModel>,
}

impl Bundle {
    /// The trajectory network of `variant`.
    pub fn variant(&self, variant: Variant) -> Option<&TrajectoryModel> {
        self.trajectory.iter().find(|t| t.variant == variant)
    }

    /// The models as the report sees them (`train_seconds` as recorded).
    pub fn as_models(self) -> Models {
        Models {
            intent: self.intent,
            trajectory: self.trajectory,
            train_seconds: self.meta.train_seconds,
        }
    }
}

/// The bytes of a model file for `models` described by `meta` (whose `networks`,
/// `losses`, `features` and `normalisation` are filled in here).
pub fn to_bytes(models: &Models, meta: &mut ModelMetadata) -> Result<Vec<u8>, BundleError> {
    if models
        .trajectory
        .iter()
        .any(|t| t.norm != models.intent.norm)
    {
        // One normalisation is saved for every network.
        return Err(BundleError::Format {
            what: "this model set".into(),
            why: "its networks were trained with different normalisations".into(),
        });
    }
    meta.features = feature_names();
    meta.normalisation = models.intent.norm.clone();
    meta.direction_shrink = models.intent.direction_shrink;
    meta.direction_shrink_in_box = Some(models.intent.direction_shrink_in_box);
    meta.networks = std::iter::once("intention".to_string())
        .chain(models.trajectory.iter().map(|t| variant_key(t.variant)))
        .collect();
    meta.losses = std::iter::once(models.intent.losses.clone())
        .chain(models.trajectory.iter().map(|t| t.losses.clone()))
        .collect();
    let json = serde_json::to_vec(meta).map_err(|e| BundleError::Format {
        what: "the metadata".into(),
        why: e.to_string(),
    })?;
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    let mut push = |w: Vec<u8>| {
        out.extend_from_slice(&(w.len() as u64).to_le_bytes());
        out.extend_from_slice(&w);
    };
    push(models.intent.weights()?);
    for t in &models.trajectory {
        push(t.weights()?);
    }
    Ok(out)
}

/// A trajectory network's name in `networks`: `trajectory_` and the variant.
fn variant_key(v: Variant) -> String {
    let name = serde_json::to_value(v)
        .ok()
        .and_then(|j| j.as_str().map(str::to_string))
        .unwrap_or_default();
    format!("trajectory_{name}")
}

/// Reads the bytes of a model file (`what` names it in errors).
pub fn from_bytes(bytes: &[u8], what: &str) -> Result<Bundle, BundleError> {
    let bad = |why: &str| BundleError::Format {
        what: what.to_string(),
        why: why.to_string(),
    };
    let mut rest = bytes
        .strip_prefix(MAGIC.as_slice())
        .ok_or_else(|| bad("it does not start with UFPMODL1"))?;
    let take = |rest: &mut &[u8]| -> Result<Vec<u8>, BundleError> {
        let (len, tail) = rest
            .split_first_chunk::<8>()
            .ok_or_else(|| bad("it is truncated"))?;
        let len =
            usize::try_from(u64::from_le_bytes(*len)).map_err(|_| bad("a length overflows"))?;
        if tail.len() < len {
            return Err(bad("it is truncated"));
        }
        let (body, tail) = tail.split_at(len);
        *rest = tail;
        Ok(body.to_vec())
    };
    let meta: ModelMetadata = serde_json::from_slice(&take(&mut rest)?)
        .map_err(|e| bad(&format!("its metadata: {e}")))?;
    if !meta.normalisation.fits() || meta.features != feature_names() {
        return Err(BundleError::Features {
            version: meta.version.clone(),
            found: meta.features.len(),
            known: feature_names().len(),
        });
    }
    if meta.networks.first().map(String::as_str) != Some("intention") {
        return Err(bad("its first network is not the intention network"));
    }
    let intent = IntentModel::from_weights(
        take(&mut rest)?,
        meta.normalisation.clone(),
        meta.train.intent,
        meta.direction_shrink,
        meta.direction_shrink_in_box
            .unwrap_or(meta.direction_shrink),
    )
    .map_err(|e| bad(&format!("the intention network: {e}")))?;
    let mut trajectory = Vec::new();
    for key in &meta.networks[1..] {
        let variant: Variant = key
            .strip_prefix("trajectory_")
            .and_then(|v| serde_json::from_value(serde_json::Value::String(v.into())).ok())
            .ok_or_else(|| bad(&format!("unknown network {key:?}")))?;
        let t = TrajectoryModel::from_weights(
            take(&mut rest)?,
            variant,
            meta.normalisation.clone(),
            meta.train.trajectory,
            meta.horizon_len,
        )
        .map_err(|e| bad(&format!("network {key}: {e}")))?;
        trajectory.push(t);
    }
    if !rest.is_empty() {
        return Err(bad("it has bytes after its last network"));
    }
    Ok(Bundle {
        meta,
        intent,
        trajectory,
    })
}

/// Writes a model file named after its version into `dir` (created when missing), and
/// its metadata beside it as `<version>.json`; returns the model file's path.
pub fn write(
    dir: &Path,
    version: &str,
    bytes: &[u8],
    meta: &ModelMetadata,
) -> Result<PathBuf, BundleError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| BundleError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join(format!("{version}.{EXTENSION}"));
    let tmp = dir.join(format!(".{version}.{EXTENSION}.tmp"));
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io(&path))?;
    let json = dir.join(format!("{version}.json"));
    let pretty = serde_json::to_vec_pretty(meta).unwrap_or_default();
    std::fs::write(&json, pretty).map_err(io(&json))?;
    Ok(path)
}

/// Reads a model file, or the newest one (by version, which starts with its UTC time)
/// in a folder.
pub fn read(path: &Path) -> Result<Bundle, BundleError> {
    let io = |p: &Path| {
        let path = p.to_path_buf();
        move |source| BundleError::Io { path, source }
    };
    let file = if path.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(io(path))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == EXTENSION))
            .collect();
        files.sort();
        files
            .pop()
            .ok_or_else(|| BundleError::NoneIn(path.to_path_buf()))?
    } else {
        path.to_path_buf()
    };
    let bytes = std::fs::read(&file).map_err(io(&file))?;
    from_bytes(&bytes, &file.display().to_string())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::evaluate::train_models;
    use crate::intent::IntentTrainConfig;
    use crate::samples::{Sample, samples_of, tests::crossing};
    use crate::trajectory::TrajectoryTrainConfig;

    /// Networks of 8 units trained for 2 epochs: quick, for the tests of what is done
    /// with a model rather than of what it learns.
    pub(crate) fn tiny_config() -> TrainConfig {
        TrainConfig {
            intent: IntentTrainConfig {
                hidden: 8,
                epochs: 2,
                batch: 8,
                ..IntentTrainConfig::default()
            },
            trajectory: TrajectoryTrainConfig {
                hidden: 8,
                epochs: 2,
                batch: 8,
                ..TrajectoryTrainConfig::default()
            },
        }
    }

    pub(crate) fn tiny_models() -> (Vec<Sample>, Models) {
        let owned = samples_of(RecordingId(1), &crossing(), &SampleConfig::default());
        let refs: Vec<&Sample> = owned.iter().collect();
        let models = train_models(&refs, &tiny_config(), 30);
        (owned, models)
    }

    pub(crate) fn meta_for(models: &Models) -> ModelMetadata {
        ModelMetadata {
            version: "20261215T000000Z-seed7".into(),
            tool_version: urbanflow::VERSION.into(),
            created_at: "2026-12-15T00:00:00Z".into(),
            features: Vec::new(),
            normalisation: models.intent.norm.clone(),
            sample: SampleMeta {
                history_s: 2.0,
                horizon_s: 3.0,
                stride_s: 0.5,
                test_every: 4,
            },
            train: TrainConfig {
                intent: models.intent.config,
                trajectory: models.trajectory[0].config,
            },
            networks: Vec::new(),
            horizon_len: 30,
            train_recordings: vec![RecordingId(1)],
            test_recordings: vec![],
            train_samples: 18,
            test_samples: 0,
            train_seconds: models.train_seconds,
            losses: Vec::new(),
            metrics: serde_json::json!({}),
            direction_shrink: models.intent.direction_shrink,
            direction_shrink_in_box: Some(models.intent.direction_shrink_in_box),
        }
    }

    #[test]
    fn a_model_file_round_trips_and_bad_files_are_named() {
        let (owned, models) = tiny_models();
        let s: Vec<&Sample> = owned.iter().collect();
        let mut meta = meta_for(&models);
        let bytes = to_bytes(&models, &mut meta).unwrap();
        assert_eq!(
            meta.networks,
            [
                "intention",
                "trajectory_plain",
                "trajectory_intention",
                "trajectory_intention_reference"
            ]
        );
        let dir = tempfile::tempdir().unwrap();
        let path = write(dir.path(), &meta.version, &bytes, &meta).unwrap();
        assert!(path.ends_with("20261215T000000Z-seed7.ufpm"));
        let back = read(dir.path()).unwrap();
        assert_eq!(back.meta, meta);
        // Every float of the metadata (normalisation, timings) comes back bit for bit.
        let mut odd = meta.clone();
        let mut x = 0.123_456_789_f64;
        for i in 0..2000 {
            x = (x * 1.618_033 + f64::from(i) * 1e-3).fract() * 500.0;
            odd.train_seconds = x;
            let json = serde_json::to_vec(&odd).unwrap();
            let again: ModelMetadata = serde_json::from_slice(&json).unwrap();
            assert_eq!(again.train_seconds.to_bits(), x.to_bits(), "{x}");
        }
        assert_eq!(back.intent.predict(&s), models.intent.predict(&s));
        let dirs = vec![1; s.len()];
        for (a, b) in back.trajectory.iter().zip(&models.trajectory) {
            assert_eq!(a.predict(&s, &dirs, 30), b.predict(&s, &dirs, 30));
        }
        // A file from before the share in the box was chosen apart: its one share holds
        // there too.
        let mut v = serde_json::to_value(&meta).unwrap();
        v["direction_shrink"] = serde_json::json!(0.0);
        v.as_object_mut().unwrap().remove("direction_shrink_in_box");
        let json = serde_json::to_vec(&v).unwrap();
        let at = MAGIC.len();
        let len = u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize;
        let mut old = MAGIC.to_vec();
        old.extend_from_slice(&(json.len() as u64).to_le_bytes());
        old.extend_from_slice(&json);
        old.extend_from_slice(&bytes[at + 8 + len..]);
        let old = from_bytes(&old, "old.ufpm").unwrap();
        assert_eq!(old.meta.direction_shrink_in_box, None);
        assert_eq!(
            (
                old.intent.direction_shrink,
                old.intent.direction_shrink_in_box
            ),
            (0.0, 0.0)
        );
        // Truncated, not a model, an empty folder: clear errors.
        let cut = from_bytes(&bytes[..bytes.len() - 10], "cut.ufpm")
            .err()
            .unwrap();
        assert!(cut.to_string().contains("truncated"), "{cut}");
        let junk = from_bytes(b"PK\x03\x04 a zip", "junk.ufpm").err().unwrap();
        assert!(
            junk.to_string()
                .contains("junk.ufpm is not an UrbanFlow model file"),
            "{junk}"
        );
        let empty = tempfile::tempdir().unwrap();
        let none = read(empty.path()).err().unwrap();
        assert!(none.to_string().contains("no model file"), "{none}");
    }
}
