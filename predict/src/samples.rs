//! Prediction samples from the stored interacting pairs: at a moment `t0` before either
//! vehicle has passed the conflict point, the recent history of a target vehicle and of
//! its counterpart at 10 Hz, the target's future positions over the horizon, its
//! direction (the maneuver it made) and whether it went through the conflict point first.
//!
//! Every pair gives samples with each of its vehicles as the target, every `stride_s`
//! from the first moment both have a full history. Recordings are split whole into
//! training and test sets ([`split_of`]), never windows of one track.

use super::reference;
use urbanflow::dataset::{InteractionPair, Recording, RoadPosition, TrackPoint};
use urbanflow::geometry::Vec2;
use urbanflow::site::{SiteArm, SiteModel};
use urbanflow::types::{Maneuver, RecordingId, TrackId};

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

/// The directions the networks tell apart, in the order of their outputs.
pub const DIRECTIONS: [Maneuver; 3] = [
    Maneuver::GoingStraight,
    Maneuver::TurningLeft,
    Maneuver::TurningRight,
];

/// Points of a reference path given ahead of the target, and their spacing (m).
pub const REFERENCE_POINTS: usize = 10;
pub const REFERENCE_SPACING_M: f64 = 4.0;

/// One vehicle's state at one moment, world frame (metres from the intersection centre,
/// x east, y north), with its road coordinates when it is on the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub x_m: f64,
    pub y_m: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub heading_rad: f64,
    pub road: Option<RoadPosition>,
}

impl State {
    fn of(p: &TrackPoint) -> State {
        State {
            x_m: p.x_m,
            y_m: p.y_m,
            vx_mps: p.vx_mps,
            vy_mps: p.vy_mps,
            heading_rad: p.heading_rad,
            road: p.road,
        }
    }

    /// A state given by its world coordinates, located on `site`'s road.
    pub fn located(
        site: Option<&SiteModel>,
        [x_m, y_m]: [f64; 2],
        [vx_mps, vy_mps]: [f64; 2],
        heading_rad: f64,
    ) -> State {
        State {
            x_m,
            y_m,
            vx_mps,
            vy_mps,
            heading_rad,
            road: site.and_then(|s| s.road_position(Vec2::new(x_m, y_m))),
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
    /// Seconds from `t0` until the first of the two reached the conflict point (when who
    /// goes first was decided); `None` where it is not known (a request).
    pub to_conflict_s: Option<f64>,
    pub conflict_m: [f64; 2],
    /// The target's approach and reference paths.
    pub context: Context,
}

impl Sample {
    pub fn t0(&self) -> &State {
        self.target_history.last().expect("a history has states")
    }
}

/// What the site says of a target's approach.
#[derive(Debug, Clone, PartialEq)]
pub struct Context {
    /// The direction of travel on the target's approach arm (world frame, rad): the
    /// frame the networks see the scene in. Without a site, the target's first heading.
    pub travel_rad: f64,
    /// Entry and exit lanes of the approach arm (0 without a site).
    pub lanes_in: u32,
    pub lanes_out: u32,
    /// For each of [`DIRECTIONS`], [`REFERENCE_POINTS`] points of that direction's
    /// lane-centre path every [`REFERENCE_SPACING_M`] ahead of the target at `t0`, world
    /// metres; `None` without a site or where the site has no arm that way.
    pub references: [Option<Vec<[f64; 2]>>; 3],
    /// The approach lanes of the target and of its counterpart (`None` without a site).
    pub target_lane: Option<LaneKey>,
    pub other_lane: Option<LaneKey>,
}

/// An approach lane as the lane-use table ([`super::features::LaneUse`]) knows it: the
/// direction of travel on the arm (5° bins of the world frame, so one arm of one site),
/// the arm's entry and exit lanes, and the entry lane the vehicle was last seen in (0
/// when it was not seen in one).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
pub struct LaneKey {
    pub travel_deg5: u32,
    pub lanes_in: u32,
    pub lanes_out: u32,
    pub lane: u32,
}

/// A vehicle's approach arm on `site` (the arm its first state lies towards) and the
/// entry lane it was last seen in.
fn approach<'s>(site: &'s SiteModel, history: &[State]) -> Option<(&'s SiteArm, Option<u32>)> {
    let first = history.first()?;
    let arm = site.nearest_arm(Vec2::new(first.x_m, first.y_m))?;
    let lane = history.iter().rev().find_map(|s| {
        let (r, d) = arm.local(Vec2::new(s.x_m, s.y_m));
        (r >= arm.stop_line_m - 1.0 && d > 0.0)
            .then(|| ((d / arm.lane_width_m).ceil() as u32).clamp(1, arm.lanes_in.max(1)))
    });
    Some((arm, lane))
}

fn travel_rad(arm: &SiteArm) -> f64 {
    arm.heading_rad() + std::f64::consts::PI
}

/// The key of entry lane `lane` (`None`: not seen in one) of `arm`.
fn key_of(arm: &SiteArm, lane: Option<u32>) -> LaneKey {
    let deg = travel_rad(arm).to_degrees().rem_euclid(360.0);
    LaneKey {
        travel_deg5: (deg / 5.0).round() as u32 % 72,
        lanes_in: arm.lanes_in,
        lanes_out: arm.lanes_out,
        lane: lane.unwrap_or(0),
    }
}

/// The approach lane of a vehicle with `history` (oldest first) on `site`.
pub fn lane_key(site: Option<&SiteModel>, history: &[State]) -> Option<LaneKey> {
    let (arm, lane) = approach(site?, history)?;
    Some(key_of(arm, lane))
}

/// The context of a target with `history` (oldest first) and a counterpart with
/// `other` on `site`: the target's approach arm is the arm its first state lies
/// towards, its entry lane the last one it was seen in.
pub fn context_of(site: Option<&SiteModel>, history: &[State], other: &[State]) -> Context {
    let (Some(site), Some(now)) = (site, history.last()) else {
        return Context {
            travel_rad: history.first().map_or(0.0, |s| s.heading_rad),
            lanes_in: 0,
            lanes_out: 0,
            references: [None, None, None],
            target_lane: None,
            other_lane: None,
        };
    };
    let Some((arm, lane)) = approach(site, history) else {
        return context_of(None, history, other);
    };
    let p = Vec2::new(now.x_m, now.y_m);
    let references = DIRECTIONS.map(|dir| {
        reference::path(site, arm, lane.unwrap_or(1), dir).map(|path| {
            reference::ahead(&path, p, REFERENCE_POINTS, REFERENCE_SPACING_M)
                .iter()
                .map(|q| [q.x, q.y])
                .collect()
        })
    });
    Context {
        travel_rad: travel_rad(arm),
        lanes_in: arm.lanes_in,
        lanes_out: arm.lanes_out,
        references,
        target_lane: Some(key_of(arm, lane)),
        other_lane: lane_key(Some(site), other),
    }
}

/// `samples` thinned for training where their target stands or creeps: of each pair's
/// samples of one target (in time order), one is kept when the target has moved at least
/// `min_move_m` since the last one kept, or when `max_skip` in a row were left out. A
/// driver waiting 30 s at a red light gives 60 samples at 0.5 s that all say the same;
/// kept, they weigh the training set by how long lights were red and teach a network the
/// waiting drivers of the training recordings one by one.
pub fn thinned<'a>(samples: &[&'a Sample], min_move_m: f64, max_skip: usize) -> Vec<&'a Sample> {
    let mut out = Vec::with_capacity(samples.len());
    let mut last: Option<&Sample> = None;
    let mut skipped = 0;
    for &s in samples {
        let keep = match last {
            Some(l)
                if (l.recording, l.pair_index, l.target)
                    == (s.recording, s.pair_index, s.target) =>
            {
                let (a, b) = (l.t0(), s.t0());
                (a.x_m - b.x_m).hypot(a.y_m - b.y_m) >= min_move_m || skipped >= max_skip
            }
            _ => true,
        };
        if keep {
            out.push(s);
            last = Some(s);
            skipped = 0;
        } else {
            skipped += 1;
        }
    }
    out
}

/// The index of each target's first sample (its earliest moment, over all its pairs)
/// among the `samples` that pass `keep`: accuracy per driver, as Phillips et al. plot it.
pub fn first_per_target(samples: &[&Sample], keep: impl Fn(&Sample) -> bool) -> Vec<usize> {
    let mut first = std::collections::BTreeMap::<(RecordingId, i64), usize>::new();
    for (i, s) in samples.iter().enumerate().filter(|(_, s)| keep(s)) {
        let e = first.entry((s.recording, s.target.0)).or_insert(i);
        if s.t0_frame < samples[*e].t0_frame {
            *e = i;
        }
    }
    first.into_values().collect()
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

    /// The frame `k` steps of 0.1 s from `t0` (negative: before it).
    fn frame(t0: i64, fps: f64, k: i64) -> Option<u32> {
        u32::try_from(t0 + (k as f64 * fps / RATE_HZ).round() as i64).ok()
    }

    /// `len` states every 0.1 s up to `t0`, oldest first; `None` unless all are there.
    fn history(&self, t0: i64, fps: f64, len: usize) -> Option<Vec<State>> {
        (0..len as i64)
            .rev()
            .map(|back| self.at(Self::frame(t0, fps, -back)?).map(State::of))
            .collect()
    }

    /// Up to `len` positions every 0.1 s after `t0`, as far as the track goes.
    fn future(&self, t0: i64, fps: f64, len: usize) -> Vec<[f64; 2]> {
        (1..=len as i64)
            .map_while(|k| self.at(Self::frame(t0, fps, k)?).map(|p| [p.x_m, p.y_m]))
            .collect()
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

/// A track's `len` states every 0.1 s up to frame `t0` (its points in frame order),
/// oldest first; `None` unless the track has them all.
pub fn history_at(points: &[TrackPoint], fps: f64, t0: u32, len: usize) -> Option<Vec<State>> {
    let first = points.first()?.frame;
    TrackPoints { first, points }.history(i64::from(t0), fps, len)
}

/// A track's positions every 0.1 s after frame `t0`, at most `len`, as far as it goes.
pub fn future_at(points: &[TrackPoint], fps: f64, t0: u32, len: usize) -> Vec<[f64; 2]> {
    let Some(first) = points.first().map(|p| p.frame) else {
        return Vec::new();
    };
    TrackPoints { first, points }.future(i64::from(t0), fps, len)
}

/// The samples of one recording.
pub fn samples_of(id: RecordingId, rec: &Recording, cfg: &SampleConfig) -> Vec<Sample> {
    let fps = rec.meta.fps;
    if fps.is_nan() || fps <= 0.0 {
        return Vec::new();
    }
    let tracks: std::collections::HashMap<TrackId, TrackPoints<'_>> =
        urbanflow::dataset::runs_by_track(&rec.points)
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
    let site: Option<SiteModel> = rec
        .meta
        .config
        .get("site_model")
        .and_then(|v| serde_json::from_value(v.clone()).ok());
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
                    pair,
                    pair_index,
                    id,
                    target,
                    other,
                    direction,
                    tp,
                    op,
                    t0,
                    h,
                    f,
                    fps,
                    site.as_ref(),
                    decided,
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
    site: Option<&SiteModel>,
    decided: u32,
) -> Option<Sample> {
    let frame = |k: i64| TrackPoints::frame(t0, fps, k);
    let target_history = tp.history(t0, fps, history_len)?;
    let other_history = op.history(t0, fps, history_len)?;
    let target_future = tp.future(t0, fps, horizon_len);
    if target_future.len() < horizon_len {
        return None;
    }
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
        target_future,
        direction,
        target_first: pair.first_through == target,
        to_stop_line_m,
        to_conflict_s: Some((i64::from(decided) - t0) as f64 / fps),
        conflict_m: [pair.conflict_x_m, pair.conflict_y_m],
        context: context_of(site, &target_history, &other_history),
        target_history,
        other_history,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use urbanflow::dataset::{RecordingMeta, Track};
    use urbanflow::types::{PairKind, SectionId, VehicleClass};

    /// The core's four-arm test crossing.
    pub(crate) fn cross() -> SiteModel {
        SiteModel::example_cross()
    }

    /// Two cars at 10 m/s, 30 fps: car 1 eastbound along y = -2 from x = -60, car 2
    /// northbound along x = 2 from y = -80; their paths cross at (2, -2), car 1 first.
    pub(crate) fn crossing() -> Recording {
        let fps = 30.0;
        // Four arms, stop lines 12 m out: car 1 comes from the west arm (section 3), car 2
        // from the south arm (section 4), both in entry lane 1.
        let site = cross();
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
                    road: None,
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
        urbanflow::labels::locate_points(&site, &mut points);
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
                config: serde_json::json!({ "site_model": site }),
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
        assert_eq!(first.to_stop_line_m, Some(28.0));
        // Car 1 is on the conflict point at frame 186, 4.2 s after frame 60.
        assert!((first.to_conflict_s.unwrap() - 4.2).abs() < 1e-9);
        assert!(s.last().unwrap().to_conflict_s.unwrap() < 0.5);
        // The approach: travelling east on the west arm; the straight path ahead lies
        // along the lane (y = -1.75), every 4 m.
        assert!(first.context.travel_rad.cos() > 0.999);
        assert_eq!(first.context.lanes_in, 2);
        let gs = first.context.references[0].as_ref().unwrap();
        assert_eq!(gs.len(), REFERENCE_POINTS);
        assert!(
            (gs[0][0] - (-36.0)).abs() < 1e-6 && (gs[0][1] + 1.75).abs() < 1e-6,
            "{gs:?}"
        );
        let tl = first.context.references[1].as_ref().unwrap();
        assert!(
            tl[9][1] > gs[9][1] - 1e-9,
            "the left turn bends north: {tl:?}"
        );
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
    fn thinning_keeps_moving_targets_and_one_in_a_while_of_standing_ones() {
        let owned = samples_of(RecordingId(1), &crossing(), &SampleConfig::default());
        let all: Vec<&Sample> = owned.iter().collect();
        // Both cars drive 10 m/s: 5 m between samples, every one kept.
        assert_eq!(thinned(&all, 2.0, 6).len(), all.len());
        // Each target's first sample is always kept; standing (nobody moves 100 m in
        // 0.5 s), one in seven after it.
        let mut standing = thinned(&all, 100.0, 6);
        let per_target = |v: &[&Sample], t: TrackId| v.iter().filter(|s| s.target == t).count();
        for t in [TrackId(1), TrackId(2)] {
            let n = per_target(&all, t);
            assert_eq!(per_target(&standing, t), n.div_ceil(7), "{t:?} of {n}");
        }
        standing.retain(|s| s.target == TrackId(1));
        let frames: Vec<u32> = standing.iter().map(|s| s.t0_frame).collect();
        assert!(
            frames.windows(2).all(|w| w[1] - w[0] == 7 * 15),
            "{frames:?}"
        );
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
