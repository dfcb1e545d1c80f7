//! The chain from detections to smoothed tracks, and its repairs, on detections made to
//! show each case.

use super::*;
use crate::tracking::mot::evaluate;
use crate::tracking::simulate::{DetectorNoise, detections_from_truth};
use crate::tracking::smooth::tests::ob;
use crate::tracking::tracker::FinishedTrack;
use crate::truth::TrackRow;
use crate::types::VehicleClass;

const FPS: f64 = 30.0;

/// A confident box along x, 1.8 m wide, in frame `f` at (x, y) m.
fn det_at(world: &WorldFromRef, f: u32, x_m: f64, y_m: f64, length_m: f64) -> Detection {
    let p = world.ref_from_world(Vec2::new(x_m, y_m));
    Detection {
        frame: f,
        x_ref_px: p.x,
        y_ref_px: p.y,
        axis_ref_rad: 0.0,
        length_px: length_m / world.m_per_px,
        width_px: 1.8 / world.m_per_px,
        score: 0.9,
        class: VehicleClass::Car,
        truncated: false,
        axis_aligned: false,
    }
}

/// A drives east, waits 20 s before the stop line and drives on; B drives north
/// through the junction while A waits; C waits the whole time (parked in its lane),
/// D drives up behind it and waits too (its motion tells which way C faces).
fn truth(world: &WorldFromRef) -> Vec<TrackRow> {
    let mut rows = Vec::new();
    let mut xa = -60.0;
    for f in 0..(40.0 * FPS) as u32 {
        let t = f as f64 / FPS;
        let va = if t < 4.0 {
            10.0
        } else if t < 5.0 {
            10.0 * (5.0 - t)
        } else if t < 25.0 {
            0.0
        } else {
            ((t - 25.0) * 2.0).min(10.0)
        };
        xa += va / FPS;
        let mut push = |id: i64, x: f64, y: f64, h: f64, v: f64| {
            let p = world.ref_from_world(Vec2::new(x, y));
            rows.push(TrackRow {
                frame: f,
                track_id: id,
                x_ref_px: p.x,
                y_ref_px: p.y,
                x_m: x,
                y_m: y,
                heading_rad: h,
                speed_mps: v,
                length_m: 4.6,
                width_m: 1.9,
                class: VehicleClass::Car,
                visible: 1,
            });
        };
        if xa < 60.0 {
            push(1, xa, -1.75, 0.0, va);
        }
        let yb = -60.0 + 9.0 * (t - 8.0);
        if (-60.0..60.0).contains(&yb) {
            push(2, 1.75, yb, std::f64::consts::FRAC_PI_2, 9.0);
        }
        push(3, -30.0, 1.75, std::f64::consts::PI, 0.0);
        // D comes up C's lane from the east and queues behind it.
        let xd = (60.0 - 8.0 * t).max(-23.5);
        let vd = if xd > -23.5 { 8.0 } else { 0.0 };
        push(4, xd, 1.75, std::f64::consts::PI, vd);
    }
    rows
}

#[test]
fn a_track_that_would_back_up_across_a_gap_is_cut() {
    let obs = |x: f64| TrackObservation {
        x_m: x,
        y_m: 0.0,
        length_m: 4.6,
        width_m: 1.8,
        class: VehicleClass::Car,
        score: 0.8,
        whole: true,
        axis_rad: Some(0.0),
    };
    let fps = 25.0;
    let cfg = TrackingConfig::default();
    // East at 1 m/s for 4 s, unseen for 2 s, then seen again at `x_after` and on
    // east from there.
    let run = |x_after: f64, end: u32| -> usize {
        let mut per_frame = vec![Vec::new(); 250];
        let mut frames = Vec::new();
        for f in 0..end {
            let x = match f {
                0..100 => Some(f as f64 / fps),
                100..150 => None,
                _ => Some(x_after + (f - 150) as f64 / fps),
            };
            frames.push((f, x.map(|_| 0)));
            if let Some(x) = x {
                per_frame[f as usize].push(obs(x));
            }
        }
        let ft = FinishedTrack { id: 1, frames };
        split_impossible_gaps(std::slice::from_ref(&ft), &per_frame, fps, &cfg).len()
    };
    assert_eq!(run(6.0, 250), 1, "on ahead: one vehicle");
    assert_eq!(
        run(-6.0, 250),
        2,
        "10 m behind where it was: the next vehicle"
    );
    // Seen once after the gap: the motion before it tells the direction.
    assert_eq!(run(-6.0, 151), 2);
    assert_eq!(run(6.0, 151), 1);
    // Seen only once before the gap: the motion after it tells the direction.
    let mut per_frame = vec![Vec::new(); 200];
    let mut frames = vec![(0u32, Some(0))];
    per_frame[0].push(obs(-10.0));
    for f in 1..200u32 {
        let seen = f >= 50;
        frames.push((f, seen.then_some(0)));
        if seen {
            per_frame[f as usize].push(obs(5.0 - (f - 50) as f64 / fps));
        }
    }
    let ft = FinishedTrack { id: 2, frames };
    assert_eq!(split_impossible_gaps(&[ft], &per_frame, fps, &cfg).len(), 2);
}

#[test]
fn the_tracker_alone_keeps_every_identity_through_noise_dropouts_and_a_wait() {
    let world = WorldFromRef {
        m_per_px: 0.1,
        center_ref_px: Vec2::new(960.0, 540.0),
    };
    let rows = truth(&world);
    let noise = DetectorNoise {
        seed: 4,
        ..Default::default()
    };
    let dets = detections_from_truth(&rows, &world, &noise);
    let tracked = track_detections(&dets, &world, FPS, 1200, &TrackingConfig::default());
    let r = evaluate(&rows, &tracked, FPS, 0.5);
    assert_eq!(r.id_switches, 0, "{r:?}");
    assert_eq!(tracked.tracks.len(), 4, "{r:?}");
    assert!(r.mota >= 0.95 && r.idf1 >= 0.95, "{r:?}");
    assert!(r.pos_rmse_m < 0.1 && r.speed_rmse_mps < 0.3, "{r:?}");
    assert!(r.heading_rmse_deg < 3.0, "{r:?}");
    assert!(r.jerk_smoothed_mps3 < 0.01 * r.jerk_raw_mps3, "{r:?}");
    // Sizes come from the boxes.
    for t in &tracked.tracks {
        assert!((t.length_m - 4.6).abs() < 0.1 && (t.width_m - 1.9).abs() < 0.1);
    }
}

#[test]
fn a_vehicle_unseen_while_it_waits_stays_one_track_and_a_flickering_ghost_goes() {
    let world = WorldFromRef {
        m_per_px: 0.1,
        center_ref_px: Vec2::new(960.0, 540.0),
    };
    let det = |f: u32, x_m: f64, y_m: f64| det_at(&world, f, x_m, y_m, 4.5);
    let mut dets = Vec::new();
    for f in 0..(35.0 * FPS) as u32 {
        let t = f as f64 / FPS;
        // Arrives (seen), waits 25 s where the detector no longer sees it, leaves.
        let x = if t < 3.0 {
            -30.0 + 10.0 * t - 10.0 / 6.0 * t * t
        } else if t < 28.0 {
            -15.0
        } else {
            -15.0 + 5.0 * (t - 28.0).powi(2) / 2.0
        };
        if !(3.5..28.0).contains(&t) {
            dets.push(det(f, x, -1.75));
        }
        // A ghost on the other side, seen one frame in five for 20 s.
        if f % 5 == 0 && t < 20.0 {
            dets.push(det(f, 20.0, 1.75));
        }
    }
    let tracked = track_detections(
        &dets,
        &world,
        FPS,
        (35.0 * FPS) as u32,
        &TrackingConfig::default(),
    );
    assert_eq!(tracked.tracks.len(), 1, "{:?}", tracked.tracks);
    let pts: Vec<_> = tracked.points.iter().collect();
    assert!(
        pts.iter()
            .any(|p| p.interpolated && (p.x_m + 15.0).abs() < 0.5)
    );
    assert!(pts.iter().all(|p| (p.y_m + 1.75).abs() < 0.5));
}

#[test]
fn a_part_of_a_vehicle_boxed_on_its_own_is_no_second_vehicle() {
    let world = WorldFromRef {
        m_per_px: 0.1,
        center_ref_px: Vec2::new(960.0, 540.0),
    };
    let det = |f: u32, x_m: f64, y_m: f64, length_m: f64| det_at(&world, f, x_m, y_m, length_m);
    // A and B drive east side by side in two lanes 3.5 m apart; from 2 s to 8 s the
    // front of A is boxed on its own as well, 1.6 m ahead of its centre.
    let mut dets = Vec::new();
    for f in 0..300u32 {
        let x = -40.0 + 8.0 * f as f64 / FPS;
        dets.push(det(f, x, -1.75, 4.6));
        dets.push(det(f, x + 0.5, 1.75, 4.6));
        if (60..240).contains(&f) {
            dets.push(det(f, x + 1.6, -1.75, 1.4));
        }
    }
    let tracked = track_detections(&dets, &world, FPS, 300, &TrackingConfig::default());
    assert_eq!(tracked.tracks.len(), 2, "{:?}", tracked.tracks);
    let ids: Vec<i64> = tracked.tracks.iter().map(|t| t.track_id.0).collect();
    assert_eq!(ids, vec![1, 2], "renumbered");
    let no_dedup = TrackingConfig {
        duplicate_share: 2.0,
        ..TrackingConfig::default()
    };
    let tracked = track_detections(&dets, &world, FPS, 300, &no_dedup);
    assert_eq!(tracked.tracks.len(), 3, "the part has a track of its own");
}

#[test]
fn a_vehicle_lost_for_a_moment_is_one_track_but_the_next_one_is_not() {
    let obs = |x: f64, length_m: f64| ob(x, 0.0, length_m);
    let fps = 30.0;
    // East at 8 m/s: seen in frames 0..60, lost for 10 frames, seen from 70 on.
    let run = |frames: std::ops::Range<u32>, x0: f64, length_m: f64| -> Piece {
        frames
            .map(|f| (f, Some(obs(x0 + 8.0 * f as f64 / fps, length_m))))
            .collect()
    };
    let cfg = TrackingConfig::default();
    let linked = link_fragments(
        vec![(0, run(0..60, 0.0, 4.5)), (1, run(70..150, 0.0, 4.5))],
        fps,
        &cfg,
    );
    assert_eq!(linked.len(), 1);
    assert_eq!(linked[0].len(), 150, "the gap filled frame by frame");
    assert!(linked[0][65].1.is_none());
    // The one found 6 m behind is the next vehicle of the queue; one starting at
    // 3 m/s is no vehicle that drove 8 m/s a third of a second before.
    let behind = link_fragments(
        vec![(0, run(0..60, 0.0, 4.5)), (1, run(70..150, -6.0, 4.5))],
        fps,
        &cfg,
    );
    assert_eq!(behind.len(), 2);
    let slow: Piece = (70..150u32)
        .map(|f| (f, Some(obs(18.7 + 3.0 * (f - 70) as f64 / fps, 4.5))))
        .collect();
    let slower = link_fragments(vec![(0, run(0..60, 0.0, 4.5)), (1, slow)], fps, &cfg);
    assert_eq!(slower.len(), 2);
    // Pieces cut from one track stay apart.
    let same = link_fragments(
        vec![(0, run(0..60, 0.0, 4.5)), (0, run(70..150, 0.0, 4.5))],
        fps,
        &cfg,
    );
    assert_eq!(same.len(), 2);
}

#[test]
fn a_vehicle_whose_boxes_held_its_ghost_as_it_drove_off_is_one_track() {
    let fps = 30.0;
    // A car 4.5 m long waits at x = 0 for 2 s, then drives east at 4 m/s. For its
    // first second on the move its boxes also hold the ghost it left (their back
    // stays at -2.25 m, their front is the car's): their centres lag by half the
    // distance driven and move at half its speed. Then its own boxes are a new track.
    let x = |f: u32| 4.0 * (f.saturating_sub(60)) as f64 / fps;
    let mut waited: Piece = (0..60u32).map(|f| (f, Some(ob(0.0, 0.0, 4.5)))).collect();
    waited.extend((60..90u32).map(|f| (f, Some(ob(x(f) / 2.0, 0.0, 4.5 + x(f))))));
    let drove: Piece = (90..150u32)
        .map(|f| (f, Some(ob(x(f), 0.0, 4.5))))
        .collect();
    let cfg = TrackingConfig::default();
    let linked = link_fragments(vec![(0, waited.clone()), (1, drove)], fps, &cfg);
    assert_eq!(linked.len(), 1, "the boxes' fronts continue the car");
    assert_eq!(linked[0].len(), 150);
    // A car that starts 6 m beyond where the fronts went is another one.
    let beyond: Piece = (90..150u32)
        .map(|f| (f, Some(ob(x(f) + 6.0, 0.0, 4.5))))
        .collect();
    assert_eq!(
        link_fragments(vec![(0, waited), (1, beyond)], fps, &cfg).len(),
        2
    );
}

#[test]
fn a_vehicle_whose_last_boxes_merged_with_a_neighbour_beside_it_is_one_track() {
    let fps = 30.0;
    // A van creeping east at 0.3 m/s. For its last 25 frames the online track took
    // boxes merged with a car turning past beside it: 4.5 m wide, their centres 1.5 m
    // ahead and 1 m to the side and running away at 2.4 m/s; then the van's own box
    // is a new track.
    let at = |f: u32| 0.3 * f as f64 / fps;
    let mut first: Piece = (0..60u32).map(|f| (f, Some(ob(at(f), 0.0, 5.0)))).collect();
    first.extend((60..85u32).map(|f| {
        let mut o = ob(at(f) + 1.5 + 2.4 * (f - 60) as f64 / fps, 1.0, 8.0);
        o.width_m = 4.5;
        (f, Some(o))
    }));
    let second: Piece = (85..160u32)
        .map(|f| (f, Some(ob(at(f), 0.0, 5.0))))
        .collect();
    let cfg = TrackingConfig::default();
    let linked = link_fragments(vec![(0, first.clone()), (1, second.clone())], fps, &cfg);
    assert_eq!(linked.len(), 1);
    assert_eq!(linked[0].len(), 160);
    // The merged boxes are not the van's: dropped, the frames left to fill.
    assert!(linked[0][60..85].iter().all(|(_, o)| o.is_none()));
    // Boxes as wide throughout are the vehicle's own (a truck with its shadow): its
    // end is its last box, and a start far from where that went is not it.
    let wide = |p: &Piece| -> Piece {
        p.iter()
            .map(|&(f, o)| {
                (
                    f,
                    o.map(|mut o| {
                        o.width_m = 4.5;
                        o
                    }),
                )
            })
            .collect()
    };
    let apart = link_fragments(vec![(0, wide(&first)), (1, wide(&second))], fps, &cfg);
    assert_eq!(apart.len(), 2);
}

#[test]
fn a_track_that_takes_over_from_another_on_one_vehicle_continues_it() {
    let obs = |x: f64, y: f64| ob(x, y, 4.5);
    let fps = 30.0;
    let cfg = TrackingConfig::default();
    // East at 8 m/s. Track A follows it over frames 0..100; B is born on it at 70
    // (0.8 m ahead: the front part's box) and goes on to 150. In the overlap each
    // frame's box went to one of them.
    let x = |f: u32| 8.0 * f as f64 / fps;
    let piece = |frames: std::ops::Range<u32>, keep: &dyn Fn(u32) -> bool, dx: f64, y: f64| {
        frames
            .map(|f| (f, keep(f).then(|| obs(x(f) + dx, y))))
            .collect::<Piece>()
    };
    let a = piece(0..100, &|f| f < 70 || f % 2 == 0, 0.0, 0.0);
    let b = piece(70..150, &|f| f >= 100 || f % 2 == 1, 0.8, 0.0);
    let joined = take_over(vec![a.clone(), b.clone()], fps, &cfg);
    assert_eq!(joined.len(), 1);
    let j = &joined[0];
    assert_eq!((j[0].0, j[j.len() - 1].0, j.len()), (0, 149, 150));
    assert!(
        j[..70].iter().zip(&a).all(|(p, q)| p == q),
        "A up to B's start"
    );
    assert!(
        j[70..].iter().zip(&b).all(|(p, q)| p == q),
        "B from its start"
    );
    // A vehicle in the next lane (3.5 m over) is another one.
    let beside = piece(70..150, &|f| f >= 100 || f % 2 == 1, 0.8, 3.5);
    assert_eq!(take_over(vec![a.clone(), beside], fps, &cfg).len(), 2);
    // Along it, boxes of one vehicle touch or overlap: the 6 m and 4 m parts of a bus
    // 4.5 m apart are one vehicle; 6.3 m apart, two cars of a queue (1.8 m between them) are
    // two, and so is a box of two vehicles merged side by side (3.2 m wide) 4 m
    // ahead, however long.
    let sized = |frames: std::ops::Range<u32>, first: bool, dx: f64, l: f64, w: f64| {
        frames
            .map(|f| {
                let seen = if first {
                    f < 70 || f % 2 == 0
                } else {
                    f >= 100 || f % 2 == 1
                };
                let o = TrackObservation {
                    width_m: w,
                    ..ob(x(f) + dx, 0.0, l)
                };
                (f, seen.then_some(o))
            })
            .collect::<Piece>()
    };
    let parts = vec![
        sized(0..100, true, 0.0, 6.0, 2.5),
        sized(70..150, false, 4.5, 4.0, 2.5),
    ];
    assert_eq!(take_over(parts, fps, &cfg).len(), 1);
    let queue = vec![
        sized(0..100, true, 0.0, 4.5, 1.8),
        sized(70..150, false, 6.3, 4.5, 1.8),
    ];
    assert_eq!(take_over(queue, fps, &cfg).len(), 2);
    let merged = vec![
        sized(0..100, true, 0.0, 4.5, 1.8),
        sized(70..150, false, 4.0, 9.0, 3.2),
    ];
    assert_eq!(take_over(merged, fps, &cfg).len(), 2);
    // A track born on A that ends before it is a duplicate, not a takeover.
    let inside = piece(70..90, &|f| f % 2 == 1, 0.8, 0.0);
    assert_eq!(take_over(vec![a, inside], fps, &cfg).len(), 2);
}
