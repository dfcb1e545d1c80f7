//! Prediction samples from the stored interacting pairs: at a moment `t0` before either
//! vehicle has passed the conflict point, the recent history of a target vehicle and of
//! its counterpart at 10 Hz, the target's future positions over the horizon, its
//! direction (the maneuver it made) and whether it went through the conflict point first.
//!
//! Every pair gives samples with each of its vehicles as the target, every `stride_s`
//! from the first moment both have a full history. Recordings are split whole into
//! training and test sets ([`split_of`]), never windows of one track.

use crate::dataset::{InteractionPair, Recording, TrackPoint};
use crate::types::{Maneuver, RecordingId, TrackId};

/// The rate of histories and futures, Hz.
pub const RATE_HZ: f64 = 10.0;
/// The step between two states of a history or a future, s.
pub const DT_S: f64 = 1.0 / RATE_HZ;

/// How samples are cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleConfig {
    /// Length of the observed history, s (states every 0.1 s, `t0` included).
    pub history_s: f64,
    /// Length of the predicted future, s.
    pub horizon_s: f64,
    /// Time between two samples of the same pair and target, s.
    pub stride_s: f64,
}

impl Default for SampleConfig {
    fn default() -> Self {
        SampleConfig {
            history_s: 2.0,
            horizon_s: 3.0,
            stride_s: 0.5,
        }
    }
}

impl SampleConfig {
    /// States in a history (`t0` and the `history_s` before it).
    pub fn history_len(&self) -> usize {
        (self.history_s * RATE_HZ).round() as usize + 1
    }

    /// Positions in a future (after `t0`).
    pub fn horizon_len(&self) -> usize {
        (self.horizon_s * RATE_HZ).round() as usize
    }
}

/// One vehicle's state at one moment, world frame (metres from the intersection centre,
/// x east, y north).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub x_m: f64,
    pub y_m: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub heading_rad: f64,
}

impl State {
    fn of(p: &TrackPoint) -> State {
        State {
            x_m: p.x_m,
            y_m: p.y_m,
            vx_mps: p.vx_mps,
            vy_mps: p.vy_mps,
            heading_rad: p.heading_rad,
        }
    }

    /// Distance to the intersection centre, m.
    pub fn dist_center_m(&self) -> f64 {
        self.x_m.hypot(self.y_m)
    }

    pub fn speed_mps(&self) -> f64 {
        self.vx_mps.hypot(self.vy_mps)
    }
}

/// One sample: what is seen up to `t0` and what happened after.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub recording: RecordingId,
    /// The pair's index in its recording.
    pub pair_index: usize,
    pub target: TrackId,
    pub other: TrackId,
    /// The frame of `t0` (the last observed state).
    pub t0_frame: u32,
    /// Oldest first; the last is `t0`.
    pub target_history: Vec<State>,
    pub other_history: Vec<State>,
    /// The target's positions at `t0 + DT_S`, `t0 + 2 DT_S`, ….
    pub target_future: Vec<[f64; 2]>,
    /// The maneuver the target made.
    pub direction: Maneuver,
    /// Whether the target went through the conflict point first.
    pub target_first: bool,
    /// How far the target is from its entry's stop line at `t0`, m (positive before it;
    /// `None` once it is past it or off its entry section).
    pub to_stop_line_m: Option<f64>,
    pub conflict_m: [f64; 2],
}

impl Sample {
    pub fn t0(&self) -> &State {
        self.target_history.last().expect("a history has states")
    }
}

/// Which set a recording belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    Train,
    Test,
}

/// Recordings in id order, every `test_every`-th one (the 4th, 8th, … with 4) held out
/// for testing; with fewer than `test_every` recordings the last one is.
pub fn split_of(ids_in_order: &[RecordingId], test_every: usize) -> Vec<(RecordingId, Split)> {
    let n = ids_in_order.len();
    let k = test_every.max(2);
    ids_in_order
        .iter()
        .enumerate()
        .map(|(i, &id)| {
            let test = if n < k {
                i + 1 == n && n > 1
            } else {
                (i + 1) % k == 0
            };
            (id, if test { Split::Test } else { Split::Train })
        })
        .collect()
}

/// A track's points by frame.
struct TrackPoints<'a> {
    first: u32,
    points: &'a [TrackPoint],
}

impl TrackPoints<'_> {
    /// The point at `frame`, when the track has one there.
    fn at(&self, frame: u32) -> Option<&TrackPoint> {
        let guess = frame.checked_sub(self.first)? as usize;
        match self.points.get(guess) {
            Some(p) if p.frame == frame => Some(p),
            _ => self
                .points
                .binary_search_by_key(&frame, |p| p.frame)
                .ok()
                .map(|i| &self.points[i]),
        }
    }

    /// The frame at which the track comes nearest to `c`.
    fn nearest_to(&self, c: [f64; 2]) -> Option<u32> {
        self.points
            .iter()
            .min_by(|a, b| {
                let da = (a.x_m - c[0]).hypot(a.y_m - c[1]);
                let db = (b.x_m - c[0]).hypot(b.y_m - c[1]);
                da.total_cmp(&db)
            })
            .map(|p| p.frame)
    }
}

/// The samples of one recording.
pub fn samples_of(id: RecordingId, rec: &Recording, cfg: &SampleConfig) -> Vec<Sample> {
    let fps = rec.meta.fps;
    if fps.is_nan() || fps <= 0.0 {
        return Vec::new();
    }
    let tracks: std::collections::HashMap<TrackId, TrackPoints<'_>> =
        crate::dataset::runs_by_track(&rec.points)
            .into_iter()
            .filter_map(|run| {
                let first = run.first()?;
                Some((
                    first.track_id,
                    TrackPoints {
                        first: first.frame,
                        points: run,
                    },
                ))
            })
            .collect();
    let maneuvers: std::collections::HashMap<TrackId, Option<Maneuver>> = rec
        .tracks
        .iter()
        .map(|t| (t.track_id, t.maneuver))
        .collect();
    let frames_of = |s: f64| (s * fps).round() as i64;
    let (h, f) = (cfg.history_len(), cfg.horizon_len());
    let mut out = Vec::new();
    for (pair_index, pair) in rec.pairs.iter().enumerate() {
        let (Some(a), Some(b)) = (tracks.get(&pair.track_a), tracks.get(&pair.track_b)) else {
            continue;
        };
        let c = [pair.conflict_x_m, pair.conflict_y_m];
        // Samples end when the first vehicle reaches the conflict point: after it, who
        // goes first is no longer a prediction.
        let (Some(ta), Some(tb)) = (a.nearest_to(c), b.nearest_to(c)) else {
            continue;
        };
        let decided = ta.min(tb);
        for (target, other) in [(pair.track_a, pair.track_b), (pair.track_b, pair.track_a)] {
            let Some(Some(direction)) = maneuvers.get(&target).copied() else {
                continue;
            };
            let (tp, op) = (&tracks[&target], &tracks[&other]);
            let start = i64::from(tp.first.max(op.first)) + frames_of(cfg.history_s);
            let stride = frames_of(cfg.stride_s).max(1);
            let mut t0 = start;
            while t0 <= i64::from(decided) {
                if let Some(s) = sample_at(
                    pair, pair_index, id, target, other, direction, tp, op, t0, h, f, fps,
                ) {
                    out.push(s);
                }
                t0 += stride;
            }
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn sample_at(
    pair: &InteractionPair,
    pair_index: usize,
    recording: RecordingId,
    target: TrackId,
    other: TrackId,
    direction: Maneuver,
    tp: &TrackPoints<'_>,
    op: &TrackPoints<'_>,
    t0: i64,
    history_len: usize,
    horizon_len: usize,
    fps: f64,
) -> Option<Sample> {
    let frame = |k: i64| -> Option<u32> {
        let f = t0 + (k as f64 * fps / RATE_HZ).round() as i64;
        u32::try_from(f).ok()
    };
    let history = |tr: &TrackPoints<'_>| -> Option<Vec<State>> {
        (0..history_len as i64)
            .rev()
            .map(|back| tr.at(frame(-back)?).map(State::of))
            .collect()
    };
    let target_history = history(tp)?;
    let other_history = history(op)?;
    let target_future = (1..=horizon_len as i64)
        .map(|k| tp.at(frame(k)?).map(|p| [p.x_m, p.y_m]))
        .collect::<Option<Vec<_>>>()?;
    let now = tp.at(frame(0)?)?;
    let to_stop_line_m = now
        .road
        .filter(|r| r.section_id.0 != 0 && r.s_m > 0.0 && r.d_m > 0.0)
        .map(|r| r.s_m);
    Some(Sample {
        recording,
        pair_index,
        target,
        other,
        t0_frame: frame(0)?,
        target_history,
        other_history,
        target_future,
        direction,
        target_first: pair.first_through == target,
        to_stop_line_m,
        conflict_m: [pair.conflict_x_m, pair.conflict_y_m],
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dataset::{RecordingMeta, RoadPosition, Track};
    use crate::types::{LaneId, PairKind, SectionId, VehicleClass};

    /// Two cars at 10 m/s, 30 fps: car 1 eastbound along y = -2 from x = -60, car 2
    /// northbound along x = 2 from y = -80; their paths cross at (2, -2), car 1 first.
    pub(crate) fn crossing() -> Recording {
        let fps = 30.0;
        let mut points = Vec::new();
        let mut tracks = Vec::new();
        for (id, maneuver) in [(1, Maneuver::GoingStraight), (2, Maneuver::TurningLeft)] {
            for f in 0..300u32 {
                let d = 10.0 * f as f64 / fps;
                let (x, y, vx, vy, h) = if id == 1 {
                    (-60.0 + d, -2.0, 10.0, 0.0, 0.0)
                } else {
                    (2.0, -80.0 + d, 0.0, 10.0, std::f64::consts::FRAC_PI_2)
                };
                points.push(TrackPoint {
                    track_id: TrackId(id),
                    frame: f,
                    x_m: x,
                    y_m: y,
                    vx_mps: vx,
                    vy_mps: vy,
                    ax_mps2: 0.0,
                    ay_mps2: 0.0,
                    heading_rad: h,
                    road: Some(RoadPosition {
                        section_id: SectionId(id as u32),
                        lane_id: LaneId(1),
                        s_m: if id == 1 { -x - 10.0 } else { -y - 10.0 },
                        d_m: 1.5,
                    }),
                    interpolated: false,
                });
            }
            tracks.push(Track {
                track_id: TrackId(id),
                class: VehicleClass::Car,
                length_m: 4.5,
                width_m: 1.8,
                first_frame: 0,
                last_frame: 299,
                maneuver: Some(maneuver),
                entry_section: Some(SectionId(id as u32)),
                exit_section: None,
            });
        }
        Recording {
            meta: RecordingMeta {
                site: "s".into(),
                name: "n".into(),
                video_path: String::new(),
                video_sha256: "x".into(),
                fps,
                width_px: 100,
                height_px: 100,
                n_frames: 300,
                m_per_px: 0.1,
                center_ref_px: [50.0, 50.0],
                start_time_ms: None,
                tool_version: "t".into(),
                config: serde_json::Value::Null,
            },
            tracks,
            points,
            pairs: vec![InteractionPair {
                kind: PairKind::GsTl,
                track_a: TrackId(1),
                track_b: TrackId(2),
                conflict_x_m: 2.0,
                conflict_y_m: -2.0,
                first_through: TrackId(1),
                pet_s: 2.0,
            }],
        }
    }

    #[test]
    fn samples_cover_the_approach_until_the_first_reaches_the_conflict() {
        let rec = crossing();
        let cfg = SampleConfig::default();
        let s = samples_of(RecordingId(1), &rec, &cfg);
        // Car 1 reaches (2, -2) after 6.2 s (frame 186); histories need 2 s (frame 60);
        // a sample every 0.5 s (15 frames) from 60 to 180, for each car as the target.
        let per_target = (60..=186).step_by(15).count();
        assert_eq!(s.len(), 2 * per_target);
        let first = &s[0];
        assert_eq!((first.target, first.other), (TrackId(1), TrackId(2)));
        assert_eq!(first.t0_frame, 60);
        assert_eq!(first.target_history.len(), 21);
        assert_eq!(first.target_future.len(), 30);
        // 10 Hz: the history's states are 1 m apart at 10 m/s, the future's too.
        let h = &first.target_history;
        assert!((h[1].x_m - h[0].x_m - 1.0).abs() < 1e-9);
        assert!((h[20].x_m - (-60.0 + 20.0)).abs() < 1e-9);
        assert!((first.target_future[0][0] - (-39.0)).abs() < 1e-9);
        assert!((first.target_future[29][0] - (-10.0)).abs() < 1e-9);
        assert_eq!(first.direction, Maneuver::GoingStraight);
        assert!(first.target_first);
        assert_eq!(first.to_stop_line_m, Some(30.0));
        let second = s.iter().find(|x| x.target == TrackId(2)).unwrap();
        assert_eq!(second.direction, Maneuver::TurningLeft);
        assert!(!second.target_first);
        assert!(s.iter().all(|x| x.t0_frame <= 186));
    }

    #[test]
    fn a_track_too_short_for_the_horizon_gives_no_sample() {
        let mut rec = crossing();
        // Car 2 leaves the data at frame 100: no 3 s future after frame 10.
        rec.points
            .retain(|p| p.track_id == TrackId(1) || p.frame < 100);
        let s = samples_of(RecordingId(1), &rec, &SampleConfig::default());
        // Car 1 is still a target while car 2's history lasts (t0 = 60, 75, 90).
        let t0s: Vec<u32> = s.iter().map(|x| x.t0_frame).collect();
        assert_eq!(t0s, [60, 75, 90]);
        assert!(s.iter().all(|x| x.target == TrackId(1)));
    }

    #[test]
    fn recordings_are_split_whole() {
        let ids: Vec<RecordingId> = (1..=8).map(RecordingId).collect();
        let split = split_of(&ids, 4);
        let test: Vec<i64> = split
            .iter()
            .filter(|(_, s)| *s == Split::Test)
            .map(|(id, _)| id.0)
            .collect();
        assert_eq!(test, [4, 8]);
        let few = split_of(&ids[..3], 4);
        assert_eq!(few[2].1, Split::Test);
        assert_eq!(few[0].1, Split::Train);
        assert_eq!(split_of(&ids[..1], 4)[0].1, Split::Train);
    }
}
