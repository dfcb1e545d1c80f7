//! highD's three CSVs per recording (`NN_tracks.csv`, `NN_tracksMeta.csv`,
//! `NN_recordingMeta.csv`), as the highD tools read them.
//!
//! Positions are the upper-left corner of the vehicle's axis-aligned bounding box in
//! metres of the reference image (x right, y down, origin at the image's top-left
//! corner); `width`/`height` its extent along x/y; velocities and accelerations in the
//! same axes. Frames and ids count from 1 (our frame + 1; our track ids). `dhw` is the
//! gap from our front bumper to the preceding vehicle's rear (m), `thw` that over our
//! speed, `ttc` that over the closing speed; all three 0 when there is no preceding
//! vehicle (or, for `ttc`, when it is not closing). Neighbours as in [`super::lanes`];
//! `laneId` is our lane (0 inside the box). tracksMeta's `width`/`height` are the
//! vehicle's length and width (highD's convention for vehicles driving along x);
//! `drivingDirection` 1 for vehicles moving towards -x on average, else 2; minima are
//! -1 when never defined. Unknown dates are empty cells.

use super::lanes::neighbours;
use super::{ExportError, FileSink, Frames, RecordingContext, civil_time, speed};
use crate::dataset::{Track, TrackPoint};
use crate::geometry::Vec2;
use crate::store::Store;
use crate::types::{TrackId, VehicleClass};
use std::collections::BTreeMap;
use std::io::Write;

pub const TRACKS_HEADER: &str = "frame,id,x,y,width,height,xVelocity,yVelocity,xAcceleration,yAcceleration,frontSightDistance,backSightDistance,dhw,thw,ttc,precedingXVelocity,precedingId,followingId,leftPrecedingId,leftAlongsideId,leftFollowingId,rightPrecedingId,rightAlongsideId,rightFollowingId,laneId";
pub const TRACKS_META_HEADER: &str = "id,width,height,initialFrame,finalFrame,numFrames,class,drivingDirection,traveledDistance,minXVelocity,maxXVelocity,meanXVelocity,minDHW,minTHW,minTTC,numLaneChanges";
pub const RECORDING_META_HEADER: &str = "id,frameRate,locationId,speedLimit,month,weekDay,startTime,duration,totalDrivenDistance,totalDrivenTime,numVehicles,numCars,numTrucks,upperLaneMarkings,lowerLaneMarkings";

/// highD's class names.
pub fn class_name(c: VehicleClass) -> &'static str {
    match c {
        VehicleClass::Car | VehicleClass::Van => "Car",
        VehicleClass::Truck | VehicleClass::Bus => "Truck",
        VehicleClass::Motorcycle => "Motorcycle",
    }
}

/// Distance from `c` along unit direction `d` to the border of the `size` image (m).
pub fn sight_distance(c: Vec2, d: Vec2, size: Vec2) -> f64 {
    let along = |p: f64, v: f64, hi: f64| {
        if v > 1e-12 {
            (hi - p) / v
        } else if v < -1e-12 {
            -p / v
        } else {
            f64::INFINITY
        }
    };
    along(c.x, d.x, size.x)
        .min(along(c.y, d.y, size.y))
        .max(0.0)
}

/// What tracksMeta needs, gathered while the tracks stream by.
#[derive(Debug, Clone)]
struct TrackStats {
    frames: u32,
    last_pos: Option<Vec2>,
    travelled_m: f64,
    min_vx: f64,
    max_vx: f64,
    sum_vx: f64,
    min_dhw: Option<f64>,
    min_thw: Option<f64>,
    min_ttc: Option<f64>,
    last_lane: Option<(u32, u32)>,
    lane_changes: u32,
}

impl Default for TrackStats {
    fn default() -> Self {
        TrackStats {
            frames: 0,
            last_pos: None,
            travelled_m: 0.0,
            min_vx: f64::INFINITY,
            max_vx: f64::NEG_INFINITY,
            sum_vx: 0.0,
            min_dhw: None,
            min_thw: None,
            min_ttc: None,
            last_lane: None,
            lane_changes: 0,
        }
    }
}

fn keep_min(slot: &mut Option<f64>, v: f64) {
    if v > 0.0 {
        *slot = Some(slot.map_or(v, |m| m.min(v)));
    }
}

fn id_or_0(ctx: &RecordingContext, id: Option<TrackId>) -> i64 {
    id.map_or(0, |t| ctx.vehicle_id(t))
}

fn write_frame(
    out: &mut dyn Write,
    ctx: &RecordingContext,
    frame: u32,
    points: &[TrackPoint],
    stats: &mut BTreeMap<TrackId, TrackStats>,
) -> std::io::Result<()> {
    let vehicles: Vec<(&Track, &TrackPoint)> = points
        .iter()
        .filter_map(|p| ctx.tracks.get(&p.track_id).map(|t| (t, p)))
        .collect();
    let near = neighbours(&vehicles, ctx.site.as_ref());
    let size = ctx.image_size_m();
    for ((t, p), n) in vehicles.iter().zip(&near) {
        let c = ctx.image_m(p.x_m, p.y_m);
        let (cos, sin) = (p.heading_rad.cos(), p.heading_rad.sin());
        let ext_x = t.length_m * cos.abs() + t.width_m * sin.abs();
        let ext_y = t.length_m * sin.abs() + t.width_m * cos.abs();
        // Heading in image axes (y down).
        let d = Vec2::new(cos, -sin);
        let v = speed(p);
        let (dhw, thw, ttc, prec_vx) = match n.preceding {
            Some(o) => {
                let (pt, pp) = vehicles[o.index];
                let gap = (o.offset_m - 0.5 * (t.length_m + pt.length_m)).max(0.0);
                let thw = if v > 0.1 { gap / v } else { 0.0 };
                let v_prec = pp.vx_mps * cos + pp.vy_mps * sin;
                let closing = v - v_prec;
                let ttc = if closing > 0.1 { gap / closing } else { 0.0 };
                (gap, thw, ttc, pp.vx_mps)
            }
            None => (0.0, 0.0, 0.0, 0.0),
        };
        let lane = p.road.map_or(0, |r| r.lane_id.0);
        writeln!(
            out,
            "{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{},{},{}",
            frame + 1,
            ctx.vehicle_id(t.track_id),
            c.x - 0.5 * ext_x,
            c.y - 0.5 * ext_y,
            ext_x,
            ext_y,
            p.vx_mps,
            -p.vy_mps,
            p.ax_mps2,
            -p.ay_mps2,
            sight_distance(c, d, size),
            sight_distance(c, -d, size),
            dhw,
            thw,
            ttc,
            prec_vx,
            id_or_0(ctx, n.preceding.map(|o| o.id)),
            id_or_0(ctx, n.following.map(|o| o.id)),
            id_or_0(ctx, n.left[0]),
            id_or_0(ctx, n.left[1]),
            id_or_0(ctx, n.left[2]),
            id_or_0(ctx, n.right[0]),
            id_or_0(ctx, n.right[1]),
            id_or_0(ctx, n.right[2]),
            lane,
        )?;
        let s = stats.entry(t.track_id).or_default();
        s.frames += 1;
        let pos = Vec2::new(p.x_m, p.y_m);
        if let Some(last) = s.last_pos {
            s.travelled_m += (pos - last).norm();
        }
        s.last_pos = Some(pos);
        s.min_vx = s.min_vx.min(p.vx_mps);
        s.max_vx = s.max_vx.max(p.vx_mps);
        s.sum_vx += p.vx_mps;
        if n.preceding.is_some() {
            keep_min(&mut s.min_dhw, dhw);
            keep_min(&mut s.min_thw, thw);
            keep_min(&mut s.min_ttc, ttc);
        }
        if let Some(r) = p.road.filter(|r| r.lane_id.0 > 0) {
            let now = (r.section_id.0, r.lane_id.0);
            if let Some(before) = s.last_lane
                && before.0 == now.0
                && before.1 != now.1
            {
                s.lane_changes += 1;
            }
            s.last_lane = Some(now);
        }
    }
    Ok(())
}

/// Writes one recording's three highD files.
pub async fn write<S: FileSink>(
    store: &Store,
    ctx: &RecordingContext,
    sink: &mut S,
) -> Result<(), ExportError> {
    let prefix = ctx.prefix();
    sink.start(&format!("{prefix}_tracks.csv"))?;
    writeln!(sink.out(), "{TRACKS_HEADER}")?;
    let mut stats: BTreeMap<TrackId, TrackStats> = BTreeMap::new();
    let mut frames = Frames::new(store, ctx.id);
    while let Some((frame, points)) = frames.next().await? {
        write_frame(sink.out(), ctx, frame, &points, &mut stats)?;
        sink.drain().await?;
    }

    sink.start(&format!("{prefix}_tracksMeta.csv"))?;
    let out = sink.out();
    writeln!(out, "{TRACKS_META_HEADER}")?;
    let fps = ctx.meta.fps;
    let (mut total_m, mut total_s) = (0.0, 0.0);
    let (mut cars, mut trucks) = (0, 0);
    for t in ctx.tracks.values() {
        let s = stats.get(&t.track_id).cloned().unwrap_or_default();
        let n = s.frames.max(1) as f64;
        let mean_vx = s.sum_vx / n;
        total_m += s.travelled_m;
        total_s += s.frames as f64 / fps;
        match class_name(t.class) {
            "Car" => cars += 1,
            "Truck" => trucks += 1,
            _ => {}
        }
        let or_none = |v: Option<f64>| v.map_or("-1".to_string(), |v| format!("{v:.3}"));
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        writeln!(
            out,
            "{},{:.3},{:.3},{},{},{},{},{},{:.3},{:.3},{:.3},{:.3},{},{},{},{}",
            ctx.vehicle_id(t.track_id),
            t.length_m,
            t.width_m,
            t.first_frame + 1,
            t.last_frame + 1,
            s.frames,
            class_name(t.class),
            if mean_vx < 0.0 { 1 } else { 2 },
            s.travelled_m,
            finite(s.min_vx),
            finite(s.max_vx),
            mean_vx,
            or_none(s.min_dhw),
            or_none(s.min_thw),
            or_none(s.min_ttc),
            s.lane_changes,
        )?;
    }

    sink.start(&format!("{prefix}_recordingMeta.csv"))?;
    let out = sink.out();
    writeln!(out, "{RECORDING_META_HEADER}")?;
    let (month, weekday, start) = match ctx.meta.start_time_ms.map(civil_time) {
        Some(c) => (
            c.month.to_string(),
            c.weekday.to_string(),
            format!("{:02}:{:02}", c.hour, c.minute),
        ),
        None => Default::default(),
    };
    writeln!(
        out,
        "{},{:.3},{},-1,{},{},{},{:.3},{:.3},{:.3},{},{},{},,",
        ctx.id,
        fps,
        ctx.location_id,
        month,
        weekday,
        start,
        ctx.meta.n_frames as f64 / fps,
        total_m,
        total_s,
        ctx.tracks.len(),
        cars,
        trucks,
    )?;
    sink.drain().await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sight_runs_to_the_image_border() {
        let size = Vec2::new(100.0, 50.0);
        let c = Vec2::new(30.0, 20.0);
        assert!((sight_distance(c, Vec2::new(1.0, 0.0), size) - 70.0).abs() < 1e-9);
        assert!((sight_distance(c, Vec2::new(-1.0, 0.0), size) - 30.0).abs() < 1e-9);
        assert!((sight_distance(c, Vec2::new(0.0, 1.0), size) - 30.0).abs() < 1e-9);
        let diag = Vec2::new(1.0, -1.0) / 2f64.sqrt();
        assert!((sight_distance(c, diag, size) - 20.0 * 2f64.sqrt()).abs() < 1e-9);
    }
}
