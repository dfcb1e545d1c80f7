//! Vehicles that stood in the background before they were first seen.
//!
//! A vehicle that waits most of the recording (a long red light at the start of the
//! video) is part of the background wherever the road under it was never seen: the
//! frames match the background there and the classical detector sees nothing. When it
//! drives off, it appears out of nowhere in the middle of the road. That is the tell: a
//! vehicle is born mid-road, away from the frame's border, where the background is not
//! the road, and then moves off along its axis. Before that moment it stood where it was
//! born, back to the last frame in which something else was detected on that spot (the
//! vehicle itself arriving, or whatever drove there before it), or that showed less
//! than half of the spot (a drifting drone).
//!
//! [`backfill`] adds those boxes to the detections of the recording. It works on the
//! detections alone plus one test of the background per candidate, so it runs after
//! the detection pass over the whole video.

use super::background::Background;
use urbanflow::detection::{Detection, class_from_size};
use urbanflow::geometry::{Homography, Vec2, convex_iou, point_in_convex, unit};

/// Tuning of the backfill.
#[derive(Debug, Clone, PartialEq)]
pub struct StandingConfig {
    /// Metres per reference-frame pixel.
    pub m_per_px: f64,
    /// A detection is a birth when nothing was detected near it in this many frames
    /// before it.
    pub quiet_frames: u32,
    /// After its birth the vehicle is followed this many frames...
    pub follow_frames: u32,
    /// ...and must move at least this far along its axis, m (a vehicle driving off;
    /// a flicker of a static structure stays put).
    pub min_departure_m: f64,
    /// Share of the box where the background is far from the typical road colour.
    pub min_vehicle_share: f64,
    /// Far from the typical road colour: a channel differs by more, levels.
    pub vehicle_levels: u8,
    /// Score of the boxes added (lower than what the detector saw).
    pub score: f32,
}

impl StandingConfig {
    pub fn new(m_per_px: f64) -> Self {
        StandingConfig {
            m_per_px,
            quiet_frames: 8,
            follow_frames: 100,
            min_departure_m: 0.5,
            min_vehicle_share: 0.6,
            vehicle_levels: 40,
            score: 0.3,
        }
    }
}

/// Adds, for every vehicle that stood in the background before its first detection, its
/// box at that spot in the earlier frames. `detections` are those of the whole
/// recording sorted by frame; `detected` says which frames the detector saw (the
/// unaligned ones get nothing); `background_vehicle(d)` is the share of box `d` where
/// the background is not the road; `corners_in_view(g, d)` how many of box `d`'s four
/// corners frame `g` shows. A vehicle born partly outside its frame is entering; going
/// back, the boxes stop at a frame that shows less than half of the spot (a drifting
/// drone): what stood there before is unknown. Returns the boxes added.
pub fn backfill(
    detections: &mut Vec<Detection>,
    detected: &dyn Fn(u32) -> bool,
    background_vehicle: &dyn Fn(&Detection) -> f64,
    corners_in_view: &dyn Fn(u32, &Detection) -> usize,
    cfg: &StandingConfig,
) -> usize {
    let Some(last) = detections.last().map(|d| d.frame) else {
        return 0;
    };
    let mut by_frame: Vec<Vec<usize>> = vec![Vec::new(); last as usize + 1];
    for (i, d) in detections.iter().enumerate() {
        by_frame[d.frame as usize].push(i);
    }
    let near = |a: &Detection, b: &Detection| {
        (a.center() - b.center()).norm() < 0.6 * a.length_px.max(b.length_px)
    };
    let overlaps = |a: &Detection, b: &Detection| convex_iou(&a.corners(), &b.corners()) > 0.05;
    let mut added = Vec::new();
    for d in detections.iter() {
        let f = d.frame;
        if f == 0 || d.truncated || d.axis_aligned {
            continue;
        }
        let quiet_from = f.saturating_sub(cfg.quiet_frames);
        let born = (quiet_from..f).all(|g| {
            by_frame[g as usize]
                .iter()
                .all(|&j| !near(d, &detections[j]))
        });
        if !born || corners_in_view(f, d) < 4 {
            continue;
        }
        let chain = follow(d, &by_frame, detections, cfg.follow_frames, cfg);
        if !departs(d, &chain, cfg) || background_vehicle(d) < cfg.min_vehicle_share {
            continue;
        }
        let stood = standing_box(d, &chain, cfg.quiet_frames, cfg.m_per_px);
        for g in (0..f).rev() {
            let idx = &by_frame[g as usize];
            if idx.iter().any(|&j| overlaps(&stood, &detections[j])) {
                break;
            }
            if !detected(g) {
                continue;
            }
            if corners_in_view(g, &stood) < 2 {
                break;
            }
            added.push(Detection {
                frame: g,
                score: cfg.score,
                ..stood.clone()
            });
        }
    }
    let n = added.len();
    detections.extend(added);
    detections.sort_by_key(|d| d.frame);
    n
}

/// The share of box `d`'s pixels where the background is far from the typical road
/// colour around (by more than `levels` in a channel): a vehicle the background holds.
/// Pixels whose typical colour is unknown count as road.
pub fn background_vehicle_share(bg: &Background, d: &Detection, levels: u8) -> f64 {
    let d = bg.canvas.to_canvas(d);
    let corners = d.corners();
    let (x0, y0, x1, y1) = d.bounds();
    let (w, h) = (bg.width as i64, bg.height as i64);
    let (mut n, mut far) = (0usize, 0usize);
    for y in (y0.floor() as i64).max(0)..=(y1.ceil() as i64).min(h - 1) {
        for x in (x0.floor() as i64).max(0)..=(x1.ceil() as i64).min(w - 1) {
            if !point_in_convex(&corners, Vec2::new(x as f64 + 0.5, y as f64 + 0.5)) {
                continue;
            }
            n += 1;
            let p = (y * w + x) as usize * 3;
            let t = &bg.road_typical[p..p + 3];
            if t != [0, 0, 0]
                && bg.image[p..p + 3]
                    .iter()
                    .zip(t)
                    .any(|(&a, &b)| a.abs_diff(b) > levels)
            {
                far += 1;
            }
        }
    }
    if n == 0 { 0.0 } else { far as f64 / n as f64 }
}

/// How many corners of box `d` (reference-frame pixels) a `width` × `height` frame
/// shows that `frame_from_ref` maps the reference frame to.
pub fn corners_in_frame(
    d: &Detection,
    frame_from_ref: &Homography,
    width: usize,
    height: usize,
) -> usize {
    d.corners()
        .iter()
        .filter(|&&c| {
            frame_from_ref.apply(c).is_some_and(|p| {
                p.x >= 0.0 && p.y >= 0.0 && p.x <= width as f64 && p.y <= height as f64
            })
        })
        .count()
}

/// The vehicle born as `d` followed frame by frame to the nearest detection in line
/// with it, for up to `frames` frames or until it is lost for more than three.
fn follow<'a>(
    d: &Detection,
    by_frame: &[Vec<usize>],
    all: &'a [Detection],
    frames: u32,
    cfg: &StandingConfig,
) -> Vec<&'a Detection> {
    let step_px = 0.3 * d.length_px + 1.0 / cfg.m_per_px;
    let mut at = d.center();
    let (mut missed, mut chain) = (0, Vec::new());
    let end = (d.frame + frames).min(by_frame.len() as u32 - 1);
    for g in d.frame + 1..=end {
        let next = by_frame[g as usize]
            .iter()
            .map(|&j| &all[j])
            .filter(|e| (e.center() - at).norm() < step_px)
            .min_by(|a, b| {
                (a.center() - at)
                    .norm()
                    .total_cmp(&(b.center() - at).norm())
            });
        match next {
            Some(e) => {
                at = e.center();
                missed = 0;
                chain.push(e);
            }
            None => {
                missed += 1;
                if missed > 3 {
                    break;
                }
            }
        }
    }
    chain
}

/// Whether the vehicle born as `d` moves off along its axis: one of the detections that
/// follow it (within `cfg.follow_frames`) lies at least `min_departure_m` from where it
/// was born, along its axis.
fn departs(d: &Detection, chain: &[&Detection], cfg: &StandingConfig) -> bool {
    let axis = unit(d.axis_ref_rad);
    let need_px = cfg.min_departure_m / cfg.m_per_px;
    chain
        .iter()
        .take_while(|e| e.frame <= d.frame + cfg.follow_frames)
        .any(|e| {
            let moved = e.center() - d.center();
            let along = moved.dot(&axis).abs();
            along >= need_px && along >= 0.8 * moved.norm()
        })
}

/// The box of the vehicle born as `d` where it stood: the median centre, length and
/// width of the birth box and of the detections that follow it within `frames` frames,
/// while it has barely moved. One frame's box is at the mercy of a few pixels (at its
/// birth, a vehicle that creeps off shows only the part that left the background's copy
/// of it), and every earlier frame gets this box.
fn standing_box(d: &Detection, chain: &[&Detection], frames: u32, k: f64) -> Detection {
    let first: Vec<&Detection> = std::iter::once(d)
        .chain(chain.iter().copied())
        .filter(|e| !e.truncated && e.frame <= d.frame + frames)
        .collect();
    let median = |f: fn(&Detection) -> f64| {
        let mut v: Vec<f64> = first.iter().map(|e| f(e)).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (length, width) = (median(|e| e.length_px), median(|e| e.width_px));
    Detection {
        x_ref_px: median(|e| e.x_ref_px),
        y_ref_px: median(|e| e.y_ref_px),
        length_px: length,
        width_px: width,
        class: class_from_size(length * k, width * k),
        ..d.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use urbanflow::types::VehicleClass;

    fn det(frame: u32, x: f64, y: f64) -> Detection {
        Detection {
            frame,
            x_ref_px: x,
            y_ref_px: y,
            axis_ref_rad: 0.0,
            length_px: 46.0,
            width_px: 18.0,
            score: 0.9,
            class: VehicleClass::Car,
            truncated: false,
            axis_aligned: false,
        }
    }

    /// A car stands at x = 200 from the start, unseen, and drives off (+x) at frame 50;
    /// another car passes over x = 500 at frames 0..20 and stands there from frame 30
    /// (it is seen arriving). A flicker at x = 800 from frame 60 never moves.
    fn scene() -> Vec<Detection> {
        let mut v = Vec::new();
        for f in 50..100 {
            v.push(det(f, 200.0 + 0.5 * (f - 50) as f64, 100.0));
        }
        for f in 0..20 {
            v.push(det(f, 420.0 + 4.0 * f as f64, 100.0));
        }
        for f in 30..100 {
            v.push(det(f, 500.0, 100.0));
        }
        for f in (60..100).step_by(3) {
            v.push(det(f, 800.0, 100.0));
        }
        v.sort_by_key(|d| d.frame);
        v
    }

    fn in_background(d: &Detection) -> f64 {
        // The background holds a vehicle at x = 200 and the static thing at x = 800.
        if (d.x_ref_px - 200.0).abs() < 10.0 || (d.x_ref_px - 800.0).abs() < 10.0 {
            1.0
        } else {
            0.0
        }
    }

    #[test]
    fn a_vehicle_that_drives_off_mid_road_stood_there_before() {
        let mut v = scene();
        let before = v.len();
        let cfg = StandingConfig::new(0.1);
        let n = backfill(&mut v, &|f| f != 10, &in_background, &|_, _| 4, &cfg);
        // Frames 0..50 at x = 200, less the unaligned frame 10.
        assert_eq!(n, 49);
        assert_eq!(v.len(), before + 49);
        let added: Vec<&Detection> = v.iter().filter(|d| d.score == cfg.score).collect();
        // Where it stood: the median of its first boxes (x 200 .. 204 over frames 50..=58).
        assert!(added.iter().all(|d| d.x_ref_px == 202.0 && d.frame < 50));
        assert!(added.iter().all(|d| d.frame != 10));
        assert!(v.windows(2).all(|w| w[0].frame <= w[1].frame));
    }

    #[test]
    fn a_standing_vehicle_gets_the_median_of_its_first_boxes() {
        // A car of 46 px stood at x = 200 (in the background); its birth box is short
        // (30 px, only its front showed in that frame), the boxes after it whole, as it
        // creeps off at 0.5 px per frame.
        let mut v = vec![Detection {
            x_ref_px: 208.0,
            length_px: 30.0,
            ..det(50, 0.0, 100.0)
        }];
        for f in 51..150 {
            v.push(det(f, 200.0 + 0.5 * (f - 50) as f64, 100.0));
        }
        let in_background = |d: &Detection| f64::from(u8::from((d.x_ref_px - 204.0).abs() < 10.0));
        let cfg = StandingConfig::new(0.1);
        let n = backfill(&mut v, &|_| true, &in_background, &|_, _| 4, &cfg);
        assert_eq!(n, 50);
        let added: Vec<&Detection> = v.iter().filter(|d| d.score == cfg.score).collect();
        for d in added {
            assert_eq!((d.length_px, d.width_px), (46.0, 18.0));
            // Frames 50..=58: x 208, 200.5 .. 204.0; the median 202.5.
            assert!((d.x_ref_px - 202.5).abs() < 1e-9, "centre {}", d.x_ref_px);
        }
    }

    #[test]
    fn no_backfill_without_departure_background_vehicle_or_away_from_the_border() {
        let cfg = StandingConfig::new(0.1);
        // The background is road everywhere: nothing stood unseen.
        let mut v = scene();
        assert_eq!(backfill(&mut v, &|_| true, &|_| 0.0, &|_, _| 4, &cfg), 0);
        // At the frame's border: it drove in.
        let mut v = scene();
        assert_eq!(
            backfill(&mut v, &|_| true, &in_background, &|_, _| 3, &cfg),
            0
        );
        // The flicker at x = 800 (in the background, born at 60) never moves; only the
        // car at x = 200 is backfilled.
        let mut v = scene();
        let n = backfill(&mut v, &|_| true, &in_background, &|_, _| 4, &cfg);
        assert_eq!(n, 50);
        assert!(
            v.iter()
                .all(|d| d.score != cfg.score || d.x_ref_px == 202.0)
        );
    }

    #[test]
    fn the_backfill_stops_where_something_else_was_detected_on_the_spot() {
        let cfg = StandingConfig::new(0.1);
        // Something drove over x = 200 at frames 20..22: the car came after it.
        let mut v = scene();
        for f in 20..23 {
            v.push(det(f, 190.0 + f as f64, 100.0));
        }
        v.sort_by_key(|d| d.frame);
        let n = backfill(&mut v, &|_| true, &in_background, &|_, _| 4, &cfg);
        assert_eq!(n, 27, "frames 23..50");
    }

    #[test]
    fn the_backfill_stops_at_a_frame_that_does_not_show_the_spot() {
        let cfg = StandingConfig::new(0.1);
        // The drone drifted: frames 20..30 show only x < 200 of the reference frame,
        // one end of the car at x = 200 (still there); frames before 20 show x < 100.
        let view = |g: u32, d: &Detection| {
            let frame_from_ref = if g < 20 {
                Homography::translation(900.0, 0.0)
            } else if g < 30 {
                Homography::translation(800.0, 0.0)
            } else {
                Homography::identity()
            };
            corners_in_frame(d, &frame_from_ref, 1000, 400)
        };
        let mut v = scene();
        let n = backfill(&mut v, &|_| true, &in_background, &view, &cfg);
        assert_eq!(n, 30, "frames 20..50");
    }

    #[test]
    fn corners_in_frame_maps_the_corners_into_the_frame() {
        let d = det(0, 100.0, 100.0); // 46 x 18 px: x 77..123, y 91..109
        let f = |tx: f64, ty: f64| corners_in_frame(&d, &Homography::translation(tx, ty), 200, 200);
        assert_eq!(f(0.0, 0.0), 4);
        assert_eq!(f(-80.0, 0.0), 2, "x -3..43: the left end is out");
        assert_eq!(f(70.0, 95.0), 2, "y 186..204: the bottom side is out");
        assert_eq!(f(90.0, 95.0), 1, "and x 167..213");
        assert_eq!(f(0.0, 300.0), 0);
        assert_eq!(f(70.0, 0.0), 4);
    }
}
