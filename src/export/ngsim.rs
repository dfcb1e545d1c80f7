//! NGSIM's trajectory CSV (the 25 columns of the US-101/Lankershim files): feet, ft/s,
//! ft/s², Global_Time in ms since the epoch, 10 Hz frames, positions of the vehicle's
//! FRONT CENTRE.
//!
//! Our choices where NGSIM's columns do not map one to one:
//! - Local_X/Local_Y are the world frame of the recording (origin at the intersection
//!   centre, x right and y up in the reference image) in feet; Global_X/Global_Y repeat
//!   them, since a recording has no survey coordinates.
//! - Frames are resampled to 10 Hz (linear between the two nearest source frames; the
//!   heading along the shorter arc; section and lane from the nearer frame). Frame_ID
//!   counts 10 Hz frames from 1 at the recording's frame 0; Global_Time is the
//!   recording's start time (0 when unknown) plus 100 ms per frame.
//! - Section_ID is the arm (0 inside the intersection box), Int_ID 1 on the site's road
//!   and 0 off it; O_Zone/D_Zone the entry and exit sections (0 = none).
//! - Direction is the compass direction of travel at that moment with the image's up as
//!   north (1 EB, 2 NB, 3 WB, 4 SB); Movement 1 through, 2 left, 3 right, 0 for a U-turn
//!   or a track that never crosses the box.
//! - Preceding/Following are the nearest vehicles ahead/behind in the same section and
//!   lane (0 = none); Space_Headway is front to front (ft, 0 without a preceding
//!   vehicle), Time_Headway that over the speed (s; 9999.99 when stopped).
//! - A database-wide export numbers vehicles by their database-wide id.

use super::lanes::neighbours;
use super::{ExportError, FileSink, Frames, RecordingContext, angle_diff, lon_acc, speed};
use crate::dataset::{Track, TrackPoint};
use crate::store::Store;
use crate::types::{Maneuver, TrackId, VehicleClass};
use std::collections::BTreeMap;
use std::io::Write;

pub const HEADER: &str = "Vehicle_ID,Frame_ID,Total_Frames,Global_Time,Local_X,Local_Y,Global_X,Global_Y,v_length,v_Width,v_Class,v_Vel,v_Acc,Lane_ID,O_Zone,D_Zone,Int_ID,Section_ID,Direction,Movement,Preceding,Following,Space_Headway,Time_Headway,Location";

/// Feet per metre.
pub const FT_PER_M: f64 = 1.0 / 0.3048;
/// NGSIM's frame rate.
pub const RATE_HZ: f64 = 10.0;
/// Speeds below this count as stopped (Time_Headway 9999.99), m/s.
const STOPPED_MPS: f64 = 0.1;

/// The source of 10 Hz frame `k`: frame `f0` and the weight of `f0 + 1` (0 = exactly
/// `f0`).
pub fn source_of(k: u64, fps: f64) -> (u32, f64) {
    let x = k as f64 * fps / RATE_HZ;
    let f0 = (x + 1e-9).floor();
    let w = x - f0;
    (f0 as u32, if w < 1e-6 { 0.0 } else { w })
}

/// The step between the source frames that 10 Hz frames fall on exactly, when they all
/// do (`fps` a multiple of 10: 30 fps → 3); else `None` (some need two frames).
pub fn exact_step(fps: f64) -> Option<u32> {
    let ratio = fps / RATE_HZ;
    let step = ratio.round();
    ((ratio - step).abs() < 1e-9 && step >= 1.0).then_some(step as u32)
}

/// How many 10 Hz frames a track spanning source frames `first..=last` has.
pub fn frames_10hz(first: u32, last: u32, fps: f64) -> u32 {
    let mut k = ((first as f64 * RATE_HZ / fps) - 1.0).max(0.0).floor() as u64;
    let mut n = 0;
    loop {
        let (f0, w) = source_of(k, fps);
        if f0 > last {
            break;
        }
        let covered = if w == 0.0 {
            f0 >= first
        } else {
            f0 >= first && f0 < last
        };
        n += covered as u32;
        k += 1;
    }
    n
}

/// Turns frames in order into 10 Hz frames.
pub struct Resampler {
    fps: f64,
    next_k: u64,
    prev: Option<(u32, Vec<TrackPoint>)>,
}

impl Resampler {
    pub fn new(fps: f64) -> Resampler {
        Resampler {
            fps,
            next_k: 0,
            prev: None,
        }
    }

    /// Takes source frame `frame` (points by track id) and hands every 10 Hz frame it
    /// completes to `emit` (its number from 0 and its points, `frame` set to it).
    pub fn push(
        &mut self,
        frame: u32,
        points: Vec<TrackPoint>,
        mut emit: impl FnMut(u64, Vec<TrackPoint>),
    ) {
        loop {
            let k = self.next_k;
            let (f0, w) = source_of(k, self.fps);
            if w == 0.0 {
                if f0 > frame {
                    break;
                }
                if f0 == frame {
                    emit(k, with_frame(points.clone(), k));
                }
            } else {
                if f0 + 1 > frame {
                    break;
                }
                if f0 + 1 == frame
                    && let Some((pf, prev)) = &self.prev
                    && *pf == f0
                {
                    emit(k, interpolate(prev, &points, w, k));
                }
            }
            self.next_k += 1;
        }
        self.prev = Some((frame, points));
    }
}

fn with_frame(mut points: Vec<TrackPoint>, k: u64) -> Vec<TrackPoint> {
    for p in &mut points {
        p.frame = k as u32;
    }
    points
}

/// The vehicles of both frames (each sorted by track), `w` of the way from `a` to `b`.
fn interpolate(a: &[TrackPoint], b: &[TrackPoint], w: f64, k: u64) -> Vec<TrackPoint> {
    let lerp = |x: f64, y: f64| x + w * (y - x);
    let mut out = Vec::with_capacity(a.len().min(b.len()));
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let (p, q) = (&a[i], &b[j]);
        match p.track_id.cmp(&q.track_id) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                out.push(TrackPoint {
                    track_id: p.track_id,
                    frame: k as u32,
                    x_m: lerp(p.x_m, q.x_m),
                    y_m: lerp(p.y_m, q.y_m),
                    vx_mps: lerp(p.vx_mps, q.vx_mps),
                    vy_mps: lerp(p.vy_mps, q.vy_mps),
                    ax_mps2: lerp(p.ax_mps2, q.ax_mps2),
                    ay_mps2: lerp(p.ay_mps2, q.ay_mps2),
                    heading_rad: p.heading_rad + w * angle_diff(q.heading_rad, p.heading_rad),
                    road: if w < 0.5 { p.road } else { q.road },
                    interpolated: p.interpolated || q.interpolated,
                });
                i += 1;
                j += 1;
            }
        }
    }
    out
}

/// NGSIM's vehicle class: 1 motorcycle, 2 auto, 3 truck.
pub fn class_code(c: VehicleClass) -> u8 {
    match c {
        VehicleClass::Motorcycle => 1,
        VehicleClass::Car | VehicleClass::Van => 2,
        VehicleClass::Truck | VehicleClass::Bus => 3,
    }
}

/// NGSIM's Movement: 1 through, 2 left, 3 right; 0 for what it has no code for.
pub fn movement_code(m: Option<Maneuver>) -> u8 {
    match m {
        Some(Maneuver::GoingStraight) => 1,
        Some(Maneuver::TurningLeft) => 2,
        Some(Maneuver::TurningRight) => 3,
        Some(Maneuver::UTurn) | None => 0,
    }
}

/// NGSIM's Direction of a heading (rad, counter-clockwise from +x, +y = north):
/// 1 EB, 2 NB, 3 WB, 4 SB.
pub fn direction_code(heading_rad: f64) -> u8 {
    let deg = heading_rad.to_degrees().rem_euclid(360.0);
    match deg {
        d if !(45.0..315.0).contains(&d) => 1,
        d if d < 135.0 => 2,
        d if d < 225.0 => 3,
        _ => 4,
    }
}

/// Writes the rows of one 10 Hz frame.
fn write_frame(
    out: &mut dyn Write,
    ctx: &RecordingContext,
    totals: &BTreeMap<TrackId, u32>,
    k: u64,
    points: &[TrackPoint],
    location: &str,
) -> std::io::Result<()> {
    let vehicles: Vec<(&Track, &TrackPoint)> = points
        .iter()
        .filter_map(|p| ctx.tracks.get(&p.track_id).map(|t| (t, p)))
        .collect();
    let near = neighbours(&vehicles, ctx.site.as_ref());
    let time_ms =
        ctx.meta.start_time_ms.unwrap_or(0) + (k as f64 * 1000.0 / RATE_HZ).round() as i64;
    for ((t, p), n) in vehicles.iter().zip(&near) {
        let half = 0.5 * t.length_m;
        let fx = (p.x_m + half * p.heading_rad.cos()) * FT_PER_M;
        let fy = (p.y_m + half * p.heading_rad.sin()) * FT_PER_M;
        let v = speed(p);
        let (section, lane, int_id) = match p.road {
            Some(r) => (r.section_id.0, r.lane_id.0, 1),
            None => (0, 0, 0),
        };
        let (preceding, space_ft, time_s) = match n.preceding {
            Some(o) => {
                let thw = if v < STOPPED_MPS {
                    9999.99
                } else {
                    o.offset_m / v
                };
                (ctx.vehicle_id(o.id), o.offset_m * FT_PER_M, thw)
            }
            None => (0, 0.0, 0.0),
        };
        let following = n.following.map_or(0, |o| ctx.vehicle_id(o.id));
        writeln!(
            out,
            "{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{:.3},{:.3},{},{},{},{},{},{},{},{},{},{:.3},{:.2},{}",
            ctx.vehicle_id(t.track_id),
            k + 1,
            totals.get(&t.track_id).copied().unwrap_or(0),
            time_ms,
            fx,
            fy,
            fx,
            fy,
            t.length_m * FT_PER_M,
            t.width_m * FT_PER_M,
            class_code(t.class),
            v * FT_PER_M,
            lon_acc(p) * FT_PER_M,
            lane,
            t.entry_section.map_or(0, |s| s.0),
            t.exit_section.map_or(0, |s| s.0),
            int_id,
            section,
            direction_code(p.heading_rad),
            movement_code(t.maneuver),
            preceding,
            following,
            space_ft,
            time_s,
            location,
        )?;
    }
    Ok(())
}

/// The CSV-safe location name of a recording.
fn location(ctx: &RecordingContext) -> String {
    let name = if ctx.meta.site.is_empty() {
        format!("recording-{}", ctx.id)
    } else {
        ctx.meta.site.clone()
    };
    name.replace([',', '"', '\n', '\r'], " ")
}

/// Writes `contexts` as one NGSIM CSV (`ngsim.csv`).
pub async fn write<S: FileSink>(
    store: &Store,
    contexts: &[RecordingContext],
    sink: &mut S,
) -> Result<(), ExportError> {
    sink.start("ngsim.csv")?;
    writeln!(sink.out(), "{HEADER}")?;
    for ctx in contexts {
        let fps = ctx.meta.fps;
        let totals: BTreeMap<TrackId, u32> = ctx
            .tracks
            .values()
            .map(|t| (t.track_id, frames_10hz(t.first_frame, t.last_frame, fps)))
            .collect();
        let location = location(ctx);
        let mut resampler = Resampler::new(fps);
        // At 30 fps only every third frame lands in the file: the others are not read.
        let mut frames = Frames::every(store, ctx.id, exact_step(fps).unwrap_or(1));
        while let Some((frame, points)) = frames.next().await? {
            let mut result = Ok(());
            resampler.push(frame, points, |k, pts| {
                if result.is_ok() {
                    result = write_frame(sink.out(), ctx, &totals, k, &pts, &location);
                }
            });
            result?;
            sink.drain().await?;
        }
    }
    Ok(())
}
