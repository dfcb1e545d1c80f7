//! The truth of a synthetic recording as a [`Recording`]: what a perfect pipeline would
//! store. It fills databases for benchmarks of the serving side (queries, exports) that
//! must not wait for video to be processed, and is the reference the pipeline's stored
//! recordings can be compared with.
//!
//! Positions, headings and speeds are the truth's; velocities are speed along the
//! heading, accelerations central differences of them; road coordinates come from the
//! site model, entry and exit sections from the labeller run on the true positions, and
//! maneuvers and pairs are the truth's own.

use crate::dataset::{InteractionPair, Recording, RecordingMeta, Track, TrackPoint};
use crate::labels::{label_tracks, locate_points};
use crate::site::SiteModel;
use crate::truth::Truth;
use crate::types::TrackId;
use std::collections::BTreeMap;

/// The recording the truth describes, with `meta`'s identity fields (name, video path
/// and hash, start time, tool version, config) and the truth's timing and geometry.
pub fn recording_from_truth(truth: &Truth, site: &SiteModel, identity: RecordingMeta) -> Recording {
    let m = &truth.meta;
    let meta = RecordingMeta {
        site: site.name.clone(),
        fps: m.fps,
        width_px: m.width,
        height_px: m.height,
        n_frames: m.n_frames,
        m_per_px: m.m_per_px,
        center_ref_px: m.center_ref_px,
        ..identity
    };
    let mut rows: Vec<_> = truth.tracks.iter().collect();
    rows.sort_by_key(|r| (r.track_id, r.frame));
    let mut points: Vec<TrackPoint> = rows
        .iter()
        .map(|r| TrackPoint {
            track_id: TrackId(r.track_id),
            frame: r.frame,
            x_m: r.x_m,
            y_m: r.y_m,
            vx_mps: r.speed_mps * r.heading_rad.cos(),
            vy_mps: r.speed_mps * r.heading_rad.sin(),
            ax_mps2: 0.0,
            ay_mps2: 0.0,
            heading_rad: r.heading_rad,
            road: None,
            interpolated: false,
        })
        .collect();
    accelerations(&mut points, m.fps);
    locate_points(site, &mut points);

    let mut sizes: BTreeMap<i64, (f64, f64)> = BTreeMap::new();
    for r in &truth.tracks {
        sizes.entry(r.track_id).or_insert((r.length_m, r.width_m));
    }
    let mut tracks: Vec<Track> = truth
        .tracks_meta
        .iter()
        .filter(|t| sizes.contains_key(&t.track_id))
        .map(|t| {
            let (length_m, width_m) = sizes[&t.track_id];
            Track {
                track_id: TrackId(t.track_id),
                class: t.class,
                length_m,
                width_m,
                first_frame: t.first_frame,
                last_frame: t.last_frame,
                maneuver: None,
                entry_section: None,
                exit_section: None,
            }
        })
        .collect();
    tracks.sort_by_key(|t| t.track_id);
    label_tracks(site, &mut tracks, &points);
    let true_maneuver: BTreeMap<i64, _> = truth
        .tracks_meta
        .iter()
        .map(|t| (t.track_id, t.maneuver))
        .collect();
    for t in &mut tracks {
        t.maneuver = true_maneuver.get(&t.track_id.0).copied();
    }
    let pairs = truth
        .pairs
        .iter()
        .filter(|p| sizes.contains_key(&p.track_a) && sizes.contains_key(&p.track_b))
        .map(|p| InteractionPair {
            kind: p.kind,
            track_a: TrackId(p.track_a),
            track_b: TrackId(p.track_b),
            conflict_x_m: p.conflict_x_m,
            conflict_y_m: p.conflict_y_m,
            first_through: TrackId(p.first_through),
            pet_s: p.pet_s,
        })
        .collect();
    Recording {
        meta,
        tracks,
        points,
        pairs,
    }
}

/// Central differences of the velocities within each track (one-sided at the ends).
fn accelerations(points: &mut [TrackPoint], fps: f64) {
    for run in points.chunk_by_mut(|a, b| a.track_id == b.track_id) {
        let n = run.len();
        if n < 2 {
            continue;
        }
        let v: Vec<(f64, f64, u32)> = run.iter().map(|p| (p.vx_mps, p.vy_mps, p.frame)).collect();
        for (i, p) in run.iter_mut().enumerate() {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let dt = f64::from(v[b].2 - v[a].2) / fps;
            p.ax_mps2 = (v[b].0 - v[a].0) / dt;
            p.ay_mps2 = (v[b].1 - v[a].1) / dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::truth::{Meta, TrackMetaRow, TrackRow};
    use crate::types::{Maneuver, VehicleClass};

    #[test]
    fn a_truth_track_becomes_a_located_labelled_track() {
        let site = crate::site::tests::cross();
        // West to east along the eastbound entry lane, 10 m/s, speeding up 1 m/s².
        let rows: Vec<TrackRow> = (0..100)
            .map(|f| {
                let t = f as f64 / 25.0;
                TrackRow {
                    frame: f,
                    track_id: 7,
                    x_ref_px: 0.0,
                    y_ref_px: 0.0,
                    x_m: -40.0 + 10.0 * t + 0.5 * t * t,
                    y_m: -1.75,
                    heading_rad: 0.0,
                    speed_mps: 10.0 + t,
                    length_m: 4.5,
                    width_m: 1.8,
                    class: VehicleClass::Car,
                    visible: 1,
                }
            })
            .collect();
        let truth = Truth {
            meta: Meta {
                scenario: "cross".into(),
                seed: 1,
                fps: 25.0,
                width: 1920,
                height: 1080,
                n_frames: 100,
                m_per_px: 0.1,
                center_ref_px: [960.0, 540.0],
                arms: vec![],
                signal: serde_json::Value::Null,
            },
            homographies: vec![],
            tracks: rows,
            tracks_meta: vec![TrackMetaRow {
                track_id: 7,
                class: VehicleClass::Car,
                entry_arm: 0,
                exit_arm: 2,
                maneuver: Maneuver::GoingStraight,
                first_frame: 0,
                last_frame: 99,
                stopped_frames: 0,
            }],
            pairs: vec![],
        };
        let identity = RecordingMeta {
            site: String::new(),
            name: "oracle".into(),
            video_path: String::new(),
            video_sha256: "ff".into(),
            fps: 0.0,
            width_px: 0,
            height_px: 0,
            n_frames: 0,
            m_per_px: 0.0,
            center_ref_px: [0.0, 0.0],
            start_time_ms: None,
            tool_version: "test".into(),
            config: serde_json::Value::Null,
        };
        let rec = recording_from_truth(&truth, &site, identity);
        rec.validate().unwrap();
        assert_eq!(rec.meta.n_frames, 100);
        assert_eq!(rec.points.len(), 100);
        assert_eq!(rec.tracks[0].maneuver, Some(Maneuver::GoingStraight));
        assert!(rec.tracks[0].entry_section.is_some());
        assert!((rec.points[50].ax_mps2 - 1.0).abs() < 1e-9);
        assert!((rec.points[0].ax_mps2 - 1.0).abs() < 1e-9);
        assert!(rec.points[0].road.is_some());
    }
}
