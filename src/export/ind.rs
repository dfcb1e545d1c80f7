//! inD's files per recording (`NN_tracks.csv`, `NN_tracksMeta.csv`,
//! `NN_recordingMeta.csv`, `NN_background.png`), so that inD's own reader and visualiser
//! (drone-dataset-tools) open our recordings.
//!
//! Centres are in metres with +y up and the origin at the background image's top-left
//! corner, so that pixel = (xCenter / orthoPxToMeter, −yCenter / orthoPxToMeter) on the
//! full-resolution background we ship; headings in degrees in [0, 360), counter-clockwise
//! from +x; longitudinal/lateral components along and across the heading; frames from 0,
//! `trackLifetime` = frame − initialFrame. Classes: `car` (cars and vans), `truck_bus`,
//! `motorcycle`. Latitude, longitude and the UTM origin are 0 (a recording has no survey);
//! unknown speed limits are -1 and unknown dates empty cells.
//!
//! The export also writes `visualizer_params/visualizer_params.json` with a dataset entry
//! `urbanflow` of scale-down factor 1 and one relevant area per location covering the
//! whole image: `run_track_visualization.py --dataset urbanflow --visualizer_params_dir
//! <export>/visualizer_params/` draws our tracks on our background unchanged.

use super::{ExportError, FileSink, Frames, RecordingContext, civil_time, copy_file};
use crate::store::Store;
use crate::types::VehicleClass;
use std::collections::BTreeMap;
use std::path::Path;

pub const TRACKS_HEADER: &str = "recordingId,trackId,frame,trackLifetime,xCenter,yCenter,heading,width,length,xVelocity,yVelocity,xAcceleration,yAcceleration,lonVelocity,latVelocity,lonAcceleration,latAcceleration";
pub const TRACKS_META_HEADER: &str =
    "recordingId,trackId,initialFrame,finalFrame,numFrames,width,length,class";
pub const RECORDING_META_HEADER: &str = "recordingId,locationId,frameRate,speedLimit,weekday,startTime,duration,numTracks,numVehicles,numVRUs,latLocation,lonLocation,xUtmOrigin,yUtmOrigin,orthoPxToMeter";

/// The dataset name of our entry in the visualiser's parameter file.
pub const VISUALIZER_DATASET: &str = "urbanflow";

/// inD's class names.
pub fn class_name(c: VehicleClass) -> &'static str {
    match c {
        VehicleClass::Car | VehicleClass::Van => "car",
        VehicleClass::Truck | VehicleClass::Bus => "truck_bus",
        VehicleClass::Motorcycle => "motorcycle",
    }
}

/// Writes one recording's four inD files; the background comes from the ingest's
/// `recording=<id>/background.png` under `data_dir`.
pub async fn write<S: FileSink>(
    store: &Store,
    ctx: &RecordingContext,
    data_dir: &Path,
    sink: &mut S,
) -> Result<(), ExportError> {
    let prefix = ctx.prefix();
    // The background first: a recording without one fails before any CSV is written.
    copy_file(
        ctx,
        data_dir,
        "background.png",
        &format!("{prefix}_background.png"),
        sink,
    )
    .await?;

    sink.start(&format!("{prefix}_tracks.csv"))?;
    writeln!(sink.out(), "{TRACKS_HEADER}")?;
    let mut counts: BTreeMap<_, u32> = BTreeMap::new();
    let mut frames = Frames::new(store, ctx.id);
    while let Some((frame, points)) = frames.next().await? {
        let out = sink.out();
        for p in &points {
            let Some(t) = ctx.tracks.get(&p.track_id) else {
                continue;
            };
            *counts.entry(t.track_id).or_default() += 1;
            let img = ctx.image_m(p.x_m, p.y_m);
            let (c, s) = (p.heading_rad.cos(), p.heading_rad.sin());
            writeln!(
                out,
                "{},{},{},{},{:.5},{:.5},{:.5},{:.3},{:.3},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5}",
                ctx.id,
                ctx.vehicle_id(t.track_id),
                frame,
                frame.saturating_sub(t.first_frame),
                img.x,
                -img.y,
                p.heading_rad.to_degrees().rem_euclid(360.0),
                t.width_m,
                t.length_m,
                p.vx_mps,
                p.vy_mps,
                p.ax_mps2,
                p.ay_mps2,
                p.vx_mps * c + p.vy_mps * s,
                -p.vx_mps * s + p.vy_mps * c,
                p.ax_mps2 * c + p.ay_mps2 * s,
                -p.ax_mps2 * s + p.ay_mps2 * c,
            )?;
        }
        sink.drain().await?;
    }

    sink.start(&format!("{prefix}_tracksMeta.csv"))?;
    let out = sink.out();
    writeln!(out, "{TRACKS_META_HEADER}")?;
    for t in ctx.tracks.values() {
        writeln!(
            out,
            "{},{},{},{},{},{:.3},{:.3},{}",
            ctx.id,
            ctx.vehicle_id(t.track_id),
            t.first_frame,
            t.last_frame,
            counts.get(&t.track_id).copied().unwrap_or(0),
            t.width_m,
            t.length_m,
            class_name(t.class),
        )?;
    }

    sink.start(&format!("{prefix}_recordingMeta.csv"))?;
    let out = sink.out();
    writeln!(out, "{RECORDING_META_HEADER}")?;
    let (weekday, hour) = match ctx.meta.start_time_ms.map(civil_time) {
        Some(c) => (c.weekday.to_string(), c.hour.to_string()),
        None => Default::default(),
    };
    let fps = ctx.meta.fps;
    writeln!(
        out,
        "{},{},{:.3},-1,{},{},{:.3},{},{},0,0,0,0,0,{}",
        ctx.id,
        ctx.location_id,
        fps,
        weekday,
        hour,
        ctx.meta.n_frames as f64 / fps,
        ctx.tracks.len(),
        ctx.tracks.len(),
        ctx.meta.m_per_px,
    )?;
    sink.drain().await?;
    Ok(())
}

/// The visualiser's parameter file for the exported locations.
pub fn visualizer_params(contexts: &[RecordingContext]) -> serde_json::Value {
    let mut areas = serde_json::Map::new();
    for ctx in contexts {
        areas.insert(
            ctx.location_id.to_string(),
            serde_json::json!({
                "x_lim": [0, ctx.meta.width_px],
                "y_lim": [ctx.meta.height_px, 0],
            }),
        );
    }
    serde_json::json!({
        "datasets": {
            VISUALIZER_DATASET: {
                "scale_down_factor": 1,
                "relevant_areas": areas,
            }
        }
    })
}

pub fn write_visualizer_params<S: FileSink>(
    contexts: &[RecordingContext],
    sink: &mut S,
) -> Result<(), ExportError> {
    sink.start("visualizer_params/visualizer_params.json")?;
    let text = serde_json::to_string_pretty(&visualizer_params(contexts))
        .map_err(std::io::Error::other)?;
    writeln!(sink.out(), "{text}")?;
    Ok(())
}
