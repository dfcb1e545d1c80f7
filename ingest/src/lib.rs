//! UrbanFlow ingest: everything that touches video pixels or model runtimes. This is the
//! only crate that links OpenCV and ONNX Runtime.
//!
//! - [`synth`]: the synthetic drone world with exact ground truth.
//! - [`synth_db`]: databases of synthetic recordings from their truth alone (serving benchmarks).
//! - [`video`]: decoding video files, with clear errors for bad ones.
//! - [`stabilize`]: every frame registered to the reference frame.
//! - [`detect`]: vehicles as oriented boxes, classical (background) or ONNX models.
//! - [`parquet`]: a recording's tracks, points and pairs as Parquet files (polars).
//! - [`bench`]: every stage against the truth (`bench …` and `eval`), apart from the code it measures.
//! - [`ort_runtime`]: finding and loading the ONNX Runtime library.
//! - [`batch`]: `batch`, the cron worker over folders of videos (jobs, claims, heartbeats).
//! - [`worker`]: `run`, one video through every stage into the database and the data directory.
//! - [`cvmat`]: conversions between our geometry and OpenCV matrices.

pub mod batch;
pub mod bench;
pub mod cvmat;
pub mod detect;
pub mod ort_runtime;
pub mod parquet;
pub mod stabilize;
pub mod synth;
pub mod synth_db;
pub mod video;
pub mod worker;
