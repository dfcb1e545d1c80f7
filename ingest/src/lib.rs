//! UrbanFlow ingest: everything that touches video pixels or model runtimes. This is the
//! only crate that links OpenCV and ONNX Runtime.
//!
//! - [`synth`]: the synthetic drone world with exact ground truth.
//! - [`ort_runtime`]: finding and loading the ONNX Runtime library.

pub mod ort_runtime;
pub mod synth;
