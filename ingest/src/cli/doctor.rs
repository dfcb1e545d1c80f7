//! `doctor`: whether OpenCV's video I/O and the ONNX Runtime library work here.

use anyhow::Result;

pub fn run() -> Result<()> {
    println!("opencv: {}", opencv::core::get_version_string()?);
    let backends = opencv::videoio::get_writer_backends()?;
    let names: Vec<String> = backends
        .iter()
        .filter_map(|b| opencv::videoio::get_backend_name(b).ok())
        .collect();
    println!("video writer backends: {}", names.join(", "));
    println!(
        "onnxruntime: {}",
        urbanflow_ingest::ort_runtime::describe()?
    );
    Ok(())
}
