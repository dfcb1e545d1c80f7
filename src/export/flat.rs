//! Our own flat CSV: one row per stored point with every column of the database, in SI
//! units and the recording's world frame, plus the track's class, size and maneuver so a
//! spreadsheet needs no join. Rows come in frame order; empty cells are "none".

use super::{ExportError, FileSink, Frames, RecordingContext, speed};
use crate::store::Store;

pub const HEADER: &str = "recording_id,track_id,frame,time_s,x_m,y_m,vx_mps,vy_mps,ax_mps2,ay_mps2,heading_rad,speed_mps,section_id,lane_id,s_m,d_m,interpolated,class,length_m,width_m,maneuver";

/// Writes `contexts` as one CSV (`points.csv`).
pub async fn write<S: FileSink>(
    store: &Store,
    contexts: &[RecordingContext],
    sink: &mut S,
) -> Result<(), ExportError> {
    sink.start("points.csv")?;
    writeln!(sink.out(), "{HEADER}")?;
    for ctx in contexts {
        let mut frames = Frames::new(store, ctx.id);
        while let Some((frame, points)) = frames.next().await? {
            let out = sink.out();
            let t = frame as f64 / ctx.meta.fps;
            for p in &points {
                let Some(track) = ctx.tracks.get(&p.track_id) else {
                    continue;
                };
                let (section, lane, s, d) = match p.road {
                    Some(r) => (
                        r.section_id.0.to_string(),
                        r.lane_id.0.to_string(),
                        format!("{:.3}", r.s_m),
                        format!("{:.3}", r.d_m),
                    ),
                    None => Default::default(),
                };
                writeln!(
                    out,
                    "{},{},{},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.3},{},{},{},{},{},{},{:.3},{:.3},{}",
                    ctx.id,
                    p.track_id,
                    frame,
                    t,
                    p.x_m,
                    p.y_m,
                    p.vx_mps,
                    p.vy_mps,
                    p.ax_mps2,
                    p.ay_mps2,
                    p.heading_rad,
                    speed(p),
                    section,
                    lane,
                    s,
                    d,
                    p.interpolated as u8,
                    track.class,
                    track.length_m,
                    track.width_m,
                    track.maneuver.map_or("", |m| m.as_str()),
                )?;
            }
            sink.drain().await?;
        }
    }
    Ok(())
}
