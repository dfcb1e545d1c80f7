//! A recording's Parquet files, written through polars next to its other files under
//! `recording=<id>/` (Hive partitioning: DuckDB, Spark, Trino or Polars read the whole
//! data directory as one table each, the recording id coming from the folder name):
//!
//! - `tracks.parquet`: track_id, class, length_m, width_m, first_frame, last_frame,
//!   maneuver (GS/TL/TR/U, null when unknown), entry_section, exit_section;
//! - `points.parquet`: track_id, frame, t_s, x_m, y_m, vx_mps, vy_mps, ax_mps2, ay_mps2,
//!   heading_rad, section_id, lane_id, s_m, d_m (null off the road), interpolated;
//! - `pairs.parquet`: kind, track_a, track_b, conflict_x_m, conflict_y_m,
//!   first_through, pet_s.

use anyhow::{Context as _, Result};
use polars::prelude::*;
use std::path::Path;
use urbanflow::dataset::Recording;

fn write(path: &Path, mut df: DataFrame) -> Result<()> {
    let f =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    ParquetWriter::new(f)
        .finish(&mut df)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    Ok(())
}

/// Writes the three files of `rec` into `dir`.
pub fn write_recording(dir: &Path, rec: &Recording) -> Result<()> {
    let t = &rec.tracks;
    let tracks = df!(
        "track_id" => t.iter().map(|x| x.track_id.0).collect::<Vec<i64>>(),
        "class" => t.iter().map(|x| x.class.as_str()).collect::<Vec<&str>>(),
        "length_m" => t.iter().map(|x| x.length_m).collect::<Vec<f64>>(),
        "width_m" => t.iter().map(|x| x.width_m).collect::<Vec<f64>>(),
        "first_frame" => t.iter().map(|x| x.first_frame).collect::<Vec<u32>>(),
        "last_frame" => t.iter().map(|x| x.last_frame).collect::<Vec<u32>>(),
        "maneuver" => t.iter().map(|x| x.maneuver.map(|m| m.as_str())).collect::<Vec<Option<&str>>>(),
        "entry_section" => t.iter().map(|x| x.entry_section.map(|s| s.0)).collect::<Vec<Option<u32>>>(),
        "exit_section" => t.iter().map(|x| x.exit_section.map(|s| s.0)).collect::<Vec<Option<u32>>>(),
    )?;
    write(&dir.join("tracks.parquet"), tracks)?;
    let p = &rec.points;
    let fps = rec.meta.fps;
    let points = df!(
        "track_id" => p.iter().map(|x| x.track_id.0).collect::<Vec<i64>>(),
        "frame" => p.iter().map(|x| x.frame).collect::<Vec<u32>>(),
        "t_s" => p.iter().map(|x| x.frame as f64 / fps).collect::<Vec<f64>>(),
        "x_m" => p.iter().map(|x| x.x_m).collect::<Vec<f64>>(),
        "y_m" => p.iter().map(|x| x.y_m).collect::<Vec<f64>>(),
        "vx_mps" => p.iter().map(|x| x.vx_mps).collect::<Vec<f64>>(),
        "vy_mps" => p.iter().map(|x| x.vy_mps).collect::<Vec<f64>>(),
        "ax_mps2" => p.iter().map(|x| x.ax_mps2).collect::<Vec<f64>>(),
        "ay_mps2" => p.iter().map(|x| x.ay_mps2).collect::<Vec<f64>>(),
        "heading_rad" => p.iter().map(|x| x.heading_rad).collect::<Vec<f64>>(),
        "section_id" => p.iter().map(|x| x.road.map(|r| r.section_id.0)).collect::<Vec<Option<u32>>>(),
        "lane_id" => p.iter().map(|x| x.road.map(|r| r.lane_id.0)).collect::<Vec<Option<u32>>>(),
        "s_m" => p.iter().map(|x| x.road.map(|r| r.s_m)).collect::<Vec<Option<f64>>>(),
        "d_m" => p.iter().map(|x| x.road.map(|r| r.d_m)).collect::<Vec<Option<f64>>>(),
        "interpolated" => p.iter().map(|x| x.interpolated).collect::<Vec<bool>>(),
    )?;
    write(&dir.join("points.parquet"), points)?;
    let q = &rec.pairs;
    let pairs = df!(
        "kind" => q.iter().map(|x| x.kind.as_str()).collect::<Vec<&str>>(),
        "track_a" => q.iter().map(|x| x.track_a.0).collect::<Vec<i64>>(),
        "track_b" => q.iter().map(|x| x.track_b.0).collect::<Vec<i64>>(),
        "conflict_x_m" => q.iter().map(|x| x.conflict_x_m).collect::<Vec<f64>>(),
        "conflict_y_m" => q.iter().map(|x| x.conflict_y_m).collect::<Vec<f64>>(),
        "first_through" => q.iter().map(|x| x.first_through.0).collect::<Vec<i64>>(),
        "pet_s" => q.iter().map(|x| x.pet_s).collect::<Vec<f64>>(),
    )?;
    write(&dir.join("pairs.parquet"), pairs)?;
    Ok(())
}
