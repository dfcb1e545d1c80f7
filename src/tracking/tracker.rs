//! The online tracker: detections (world metres) become tracks with one identity from
//! entry to exit. Constant-velocity Kalman filters predict; a gated minimum-cost
//! assignment on the Mahalanobis distance matches, first with the confident detections,
//! then (as ByteTrack does) the remaining tracks with the weak ones; tracks live through
//! a lifecycle tentative → confirmed → lost → removed, coasting through missed frames
//! (trees, short occlusions), and a track that stood still when it was lost is kept for
//! a long while (a vehicle waiting at a red light that the detector stops seeing).

use super::assign::assign;
use super::kalman::{CvModel, Gaussian};
use nalgebra::Vector2;

/// Tuning of the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    pub model: CvModel,
    /// Detections at or above this score are confident.
    pub high_score: f32,
    /// Detections below this are ignored.
    pub low_score: f32,
    /// Squared Mahalanobis gate (chi-square, 2 dof; 13.8 is 99.9%).
    pub gate: f64,
    /// Hits in a row that confirm a tentative track.
    pub confirm_hits: u32,
    /// Unclaimed detections at or above this score start tentative tracks.
    pub birth_score: f32,
    /// Hits in a row that confirm a track born from a weak detection (below
    /// `high_score`): what stands weakly seen for long is a vehicle, a flicker is not.
    pub weak_confirm_hits: u32,
    /// A lost moving track is removed after this long unseen, s.
    pub max_lost_s: f64,
    /// A lost track that was standing (slower than `standing_mps`) is kept this long, s.
    pub max_lost_standing_s: f64,
    pub standing_mps: f64,
    /// The velocity uncertainty of a new track, m/s.
    pub birth_speed_sd: f64,
    /// The velocity uncertainty of a parked track (how fast it may pull away unseen), m/s.
    pub parked_start_sd_mps: f64,
    /// Cost of a length unlike the track's, per (ln ratio)²: a box twice as long as the
    /// vehicle (two vehicles merged in a queue) costs 0.48 × this, beyond the gate at 40.
    pub size_weight: f64,
    /// Whole boxes a track needs before its length counts.
    pub size_min_samples: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            model: CvModel::default(),
            high_score: 0.5,
            low_score: 0.1,
            gate: 13.8,
            confirm_hits: 3,
            birth_score: 0.25,
            weak_confirm_hits: 20,
            max_lost_s: 1.5,
            max_lost_standing_s: 90.0,
            standing_mps: 0.5,
            birth_speed_sd: 15.0,
            parked_start_sd_mps: 2.0,
            size_weight: 40.0,
            size_min_samples: 5,
        }
    }
}

/// One detection as the tracker sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub x_m: f64,
    pub y_m: f64,
    pub score: f32,
    /// The box's length, m, when it shows the whole vehicle (`None`: unknown, e.g. an
    /// axis-aligned box or one cut by the frame border).
    pub length_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackState {
    Tentative,
    Confirmed,
    Lost,
}

/// A track while it lives.
#[derive(Debug, Clone)]
pub struct Track {
    pub id: u64,
    pub state: TrackState,
    pub belief: Gaussian,
    hits: u32,
    /// Born from a weak detection: it needs `weak_confirm_hits` to be confirmed.
    weak_birth: bool,
    last_seen_t: f64,
    /// Lost while standing: held where it stood, its belief frozen (a waiting vehicle
    /// does not drift, and a belief left to grow for 30 s would take any detection).
    parked: bool,
    /// The lengths of the last whole boxes it took, m.
    lengths: Vec<f64>,
    /// (frame, index of the matched observation in that frame; None = coasted).
    pub history: Vec<(u32, Option<usize>)>,
}

impl Track {
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.belief.x[0], self.belief.x[1])
    }
    pub fn speed(&self) -> f64 {
        Vector2::new(self.belief.x[2], self.belief.x[3]).norm()
    }
    /// The median length of its recent whole boxes, once it has `min` of them.
    fn typical_length(&self, min: usize) -> Option<f64> {
        if self.lengths.len() < min.max(1) {
            return None;
        }
        let mut l = self.lengths.clone();
        l.sort_by(f64::total_cmp);
        Some(l[l.len() / 2])
    }
}

/// A finished track: its frames and which observation it took in each.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishedTrack {
    pub id: u64,
    /// Frames from the first to the last observation; `None` where it coasted.
    pub frames: Vec<(u32, Option<usize>)>,
}

/// The tracker over a sequence of frames.
pub struct Tracker {
    cfg: TrackerConfig,
    tracks: Vec<Track>,
    finished: Vec<FinishedTrack>,
    next_id: u64,
    last_t: Option<f64>,
}

impl Tracker {
    pub fn new(cfg: TrackerConfig) -> Self {
        Tracker {
            cfg,
            tracks: Vec::new(),
            finished: Vec::new(),
            next_id: 1,
            last_t: None,
        }
    }

    /// The tracks alive now.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Takes the observations of frame `frame` at time `t_s`; returns, per observation,
    /// the id of the track that took it (tentative tracks included), `None` where no track
    /// did (a weak detection no track needed, or one below `low_score`).
    pub fn step(&mut self, frame: u32, t_s: f64, obs: &[Observation]) -> Vec<Option<u64>> {
        let dt = self.last_t.map_or(0.0, |t| (t_s - t).max(0.0));
        self.last_t = Some(t_s);
        let model = self.cfg.model;
        for tr in &mut self.tracks {
            if !tr.parked {
                tr.belief = model.predict(&tr.belief, dt);
            }
        }
        let mut taken: Vec<Option<u64>> = vec![None; obs.len()];
        let mut matched_track = vec![false; self.tracks.len()];
        let high: Vec<usize> = (0..obs.len())
            .filter(|&i| obs[i].score >= self.cfg.high_score)
            .collect();
        let low: Vec<usize> = (0..obs.len())
            .filter(|&i| obs[i].score >= self.cfg.low_score && obs[i].score < self.cfg.high_score)
            .collect();
        let established: Vec<usize> = (0..self.tracks.len())
            .filter(|&k| self.tracks[k].state != TrackState::Tentative)
            .collect();
        // 1. Established tracks with confident detections; 2. the rest of them with weak
        // ones; 3. tentative tracks with the confident detections left.
        let rest = self.associate(
            &established,
            &high,
            obs,
            &mut taken,
            &mut matched_track,
            frame,
            t_s,
        );
        let left: Vec<usize> = established
            .iter()
            .copied()
            .filter(|&k| !matched_track[k])
            .collect();
        self.associate(&left, &low, obs, &mut taken, &mut matched_track, frame, t_s);
        let tentative: Vec<usize> = (0..self.tracks.len())
            .filter(|&k| self.tracks[k].state == TrackState::Tentative)
            .collect();
        // Weak detections nobody took may start tracks too (a vehicle that stood in the
        // background from the start is found only weakly until it drives off).
        let mut rest = rest;
        rest.extend(
            low.iter()
                .copied()
                .filter(|&i| taken[i].is_none() && obs[i].score >= self.cfg.birth_score),
        );
        let unclaimed = self.associate(
            &tentative,
            &rest,
            obs,
            &mut taken,
            &mut matched_track,
            frame,
            t_s,
        );
        // Unmatched tracks coast, get lost, or die.
        let mut keep = Vec::with_capacity(self.tracks.len());
        for (k, mut tr) in std::mem::take(&mut self.tracks).into_iter().enumerate() {
            if matched_track[k] {
                keep.push(tr);
                continue;
            }
            tr.history.push((frame, None));
            let unseen = t_s - tr.last_seen_t;
            let standing = tr.parked || tr.speed() < self.cfg.standing_mps;
            let limit = if standing {
                self.cfg.max_lost_standing_s
            } else {
                self.cfg.max_lost_s
            };
            match tr.state {
                TrackState::Tentative => {} // a tentative track missed is dropped
                _ if unseen > limit => self.finish(tr),
                _ => {
                    tr.state = TrackState::Lost;
                    if standing && !tr.parked {
                        tr.parked = true;
                        tr.belief = model.park(&tr.belief, self.cfg.parked_start_sd_mps);
                    }
                    keep.push(tr);
                }
            }
        }
        self.tracks = keep;
        // New tentative tracks from confident detections nobody took.
        for i in unclaimed {
            let o = obs[i];
            let id = self.next_id;
            self.next_id += 1;
            self.tracks.push(Track {
                id,
                state: TrackState::Tentative,
                belief: model.start(Vector2::new(o.x_m, o.y_m), self.cfg.birth_speed_sd),
                hits: 1,
                weak_birth: o.score < self.cfg.high_score,
                last_seen_t: t_s,
                parked: false,
                lengths: o.length_m.into_iter().collect(),
                history: vec![(frame, Some(i))],
            });
            taken[i] = Some(id);
        }
        taken
    }

    /// Matches `tracks` (indices) with observations `cands`; updates the matched ones and
    /// returns the observations left.
    #[allow(clippy::too_many_arguments)]
    fn associate(
        &mut self,
        tracks: &[usize],
        cands: &[usize],
        obs: &[Observation],
        taken: &mut [Option<u64>],
        matched_track: &mut [bool],
        frame: u32,
        t_s: f64,
    ) -> Vec<usize> {
        let cands: Vec<usize> = cands
            .iter()
            .copied()
            .filter(|&i| taken[i].is_none())
            .collect();
        if tracks.is_empty() || cands.is_empty() {
            return cands;
        }
        let model = self.cfg.model;
        let mut cost = Vec::with_capacity(tracks.len() * cands.len());
        for &k in tracks {
            let length = self.tracks[k].typical_length(self.cfg.size_min_samples);
            for &i in &cands {
                let z = Vector2::new(obs[i].x_m, obs[i].y_m);
                let size_cost = match (length, obs[i].length_m) {
                    (Some(a), Some(b)) if a > 0.0 && b > 0.0 => {
                        self.cfg.size_weight * (b / a).ln().powi(2)
                    }
                    _ => 0.0,
                };
                cost.push(model.mahalanobis2(&self.tracks[k].belief, z) + size_cost);
            }
        }
        let pairs = assign(&cost, tracks.len(), cands.len(), self.cfg.gate);
        let mut used = vec![false; cands.len()];
        for (r, c) in pairs {
            let (k, i) = (tracks[r], cands[c]);
            used[c] = true;
            let tr = &mut self.tracks[k];
            let z = Vector2::new(obs[i].x_m, obs[i].y_m);
            tr.belief = model.update(&tr.belief, z);
            tr.hits += 1;
            tr.last_seen_t = t_s;
            tr.parked = false;
            if let Some(l) = obs[i].length_m {
                if tr.lengths.len() >= 30 {
                    tr.lengths.remove(0);
                }
                tr.lengths.push(l);
            }
            tr.history.push((frame, Some(i)));
            let needed = if tr.weak_birth {
                self.cfg.weak_confirm_hits
            } else {
                self.cfg.confirm_hits
            };
            tr.state = match tr.state {
                TrackState::Tentative if tr.hits < needed => TrackState::Tentative,
                _ => TrackState::Confirmed,
            };
            matched_track[k] = true;
            taken[i] = Some(tr.id);
        }
        cands
            .iter()
            .zip(used)
            .filter(|(_, u)| !u)
            .map(|(&i, _)| i)
            .collect()
    }

    fn finish(&mut self, mut tr: Track) {
        // Drop the coasted tail after the last sighting.
        while tr.history.last().is_some_and(|(_, m)| m.is_none()) {
            tr.history.pop();
        }
        self.finished.push(FinishedTrack {
            id: tr.id,
            frames: tr.history,
        });
    }

    /// Ends the sequence: every confirmed or lost track is finished, tentative ones are
    /// dropped. Returns all finished tracks by id.
    pub fn finish_all(mut self) -> Vec<FinishedTrack> {
        for tr in std::mem::take(&mut self.tracks) {
            if tr.state != TrackState::Tentative {
                self.finish(tr);
            }
        }
        self.finished.sort_by_key(|t| t.id);
        self.finished
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SimRng;

    const FPS: f64 = 30.0;

    fn run(frames: &[Vec<Observation>]) -> Vec<FinishedTrack> {
        let mut t = Tracker::new(TrackerConfig::default());
        for (f, obs) in frames.iter().enumerate() {
            t.step(f as u32, f as f64 / FPS, obs);
        }
        t.finish_all()
    }

    fn ob(x: f64, y: f64) -> Observation {
        Observation {
            x_m: x,
            y_m: y,
            score: 0.9,
            length_m: Some(4.5),
        }
    }

    #[test]
    fn a_vehicle_that_waits_30_s_and_drives_on_keeps_its_identity() {
        let mut rng = SimRng::new(1);
        let mut frames = Vec::new();
        let mut x = -40.0;
        for f in 0..(50.0 * FPS) as usize {
            let t = f as f64 / FPS;
            // 10 m/s, braking to a stop at t = 4 s, waiting until 34 s, then away.
            let v = if t < 3.0 {
                10.0
            } else if t < 4.0 {
                10.0 * (4.0 - t)
            } else if t < 34.0 {
                0.0
            } else {
                (t - 34.0).min(1.0) * 8.0
            };
            x += v / FPS;
            // The detector loses it now and then (a tree, a missed frame).
            if f % 17 == 5 {
                frames.push(vec![]);
                continue;
            }
            frames.push(vec![ob(
                x + rng.gauss(0.0, 0.15),
                2.0 + rng.gauss(0.0, 0.15),
            )]);
        }
        let tracks = run(&frames);
        assert_eq!(
            tracks.len(),
            1,
            "{:?}",
            tracks.iter().map(|t| t.id).collect::<Vec<_>>()
        );
        assert_eq!(tracks[0].frames.len(), frames.len());
    }

    #[test]
    fn a_vehicle_waiting_unseen_is_held_and_found_again() {
        // Seen while it arrives, unseen for 25 s while it waits (it became background),
        // seen again when it leaves: one track.
        let mut frames = Vec::new();
        for f in 0..(40.0 * FPS) as usize {
            let t = f as f64 / FPS;
            let x = if t < 2.0 {
                -10.0 + 5.0 * t
            } else if t < 30.0 {
                0.0
            } else {
                6.0 * (t - 30.0)
            };
            let seen = !(3.0..28.0).contains(&t);
            frames.push(if seen { vec![ob(x, 0.0)] } else { vec![] });
        }
        let tracks = run(&frames);
        assert_eq!(tracks.len(), 1);
    }

    #[test]
    fn two_vehicles_crossing_paths_keep_theirs() {
        // One going east, one going north through the same point at the same moment.
        let mut frames = Vec::new();
        for f in 0..(6.0 * FPS) as usize {
            let t = f as f64 / FPS;
            let a = ob(-30.0 + 10.0 * t, 0.0);
            let b = ob(0.0, -24.0 + 8.0 * t);
            frames.push(if f % 2 == 0 { vec![a, b] } else { vec![b, a] });
        }
        let tracks = run(&frames);
        assert_eq!(tracks.len(), 2);
        // Each track takes the same vehicle throughout: its observations' x never jumps.
        let mut t = Tracker::new(TrackerConfig::default());
        let mut owner: std::collections::HashMap<u64, char> = Default::default();
        for (f, obs) in frames.iter().enumerate() {
            let ids = t.step(f as u32, f as f64 / FPS, obs);
            // The frames list them as (a, b) on even frames and (b, a) on odd ones.
            let who = if f % 2 == 0 { ['a', 'b'] } else { ['b', 'a'] };
            for (w, id) in who.iter().zip(ids) {
                if let Some(id) = id {
                    assert_eq!(*owner.entry(id).or_insert(*w), *w, "frame {f}");
                }
            }
        }
    }

    #[test]
    fn a_lone_false_alarm_makes_no_track_and_weak_detections_only_extend() {
        let mut frames: Vec<Vec<Observation>> =
            (0..90).map(|f| vec![ob(f as f64 * 0.3, 0.0)]).collect();
        frames[40].push(ob(50.0, 50.0)); // once, far away
        // A weak detection alone never starts a track...
        frames[60].push(Observation {
            x_m: -50.0,
            y_m: 0.0,
            score: 0.3,
            length_m: None,
        });
        // ...but keeps an existing one going.
        frames[70][0].score = 0.3;
        let tracks = run(&frames);
        assert_eq!(tracks.len(), 1);
        assert!(tracks[0].frames.iter().all(|(_, m)| m.is_some()));
    }

    #[test]
    fn a_vehicle_seen_only_weakly_for_long_gets_a_track_and_a_weak_flicker_does_not() {
        let weak = |x: f64, y: f64| Observation {
            score: 0.3,
            ..ob(x, y)
        };
        // A vehicle standing from the start, weakly seen (it was in the background), that
        // drives off after 10 s; a weak false alarm somewhere else, 10 frames running.
        let frames: Vec<Vec<Observation>> = (0..450)
            .map(|f| {
                let t = f as f64 / FPS;
                let x = if t < 10.0 {
                    0.0
                } else {
                    3.0 * (t - 10.0).powi(2)
                };
                let mut v = vec![if t < 10.0 { weak(x, 0.0) } else { ob(x, 0.0) }];
                if (100..110).contains(&f) {
                    v.push(weak(30.0, 30.0));
                }
                v
            })
            .collect();
        let tracks = run(&frames);
        assert_eq!(tracks.len(), 1);
        assert_eq!(tracks[0].frames.len(), 450);
    }
}
