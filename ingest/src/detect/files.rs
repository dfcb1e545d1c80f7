//! The files a detection run leaves: the detections CSV, the background and the road
//! mask (reference-frame pixels, PNG).

use super::VideoDetections;
use anyhow::{Context, Result};
use std::path::Path;

/// Writes `background.png` and `road_mask.png` of a run into `dir`.
pub fn write_images(dir: &Path, run: &VideoDetections) -> Result<()> {
    use opencv::imgcodecs;
    let params = opencv::core::Vector::<i32>::new();
    let bg = run.background.to_mat()?;
    imgcodecs::imwrite(dir.join("background.png"), &bg, &params)?;
    imgcodecs::imwrite(dir.join("road_mask.png"), &run.road_mask, &params)?;
    Ok(())
}

/// Writes the detections as CSV to `path`, whole or not at all (through a temporary
/// file beside it).
pub fn write_detections_atomically(path: &Path, run: &VideoDetections) -> Result<()> {
    let tmp = path.with_extension("csv.tmp");
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    urbanflow::detection::write_csv(file, &run.detections)?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Writes `detections.csv`, `background.png` and `road_mask.png` into `dir` (created).
pub fn save(dir: &Path, run: &VideoDetections) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    urbanflow::detection::write_csv(
        std::fs::File::create(dir.join("detections.csv"))?,
        &run.detections,
    )?;
    write_images(dir, run)
}
