//! Labels against the truth: maneuvers of the truth vehicles that cross the box within
//! the recording, section and lane of the matched points, and the interacting pairs
//! (precision, recall, who went first, PET).
//!
//! Each track stands for the truth vehicle it matched most often (CLEAR-MOT matches), and
//! each truth vehicle is represented by the track that stood for it most often: what a
//! broken track costs is counted by the tracking figures, not twice here.
//!
//! Sections and lanes of the truth come from the true site (a synthetic recording's
//! `site.json`) applied to the truth positions; our arms are matched to the true ones by
//! direction (within 25°), since section numbers are names, not facts.

use crate::dataset::{InteractionPair, Track, TrackPoint};
use crate::geometry::{Vec2, wrap_angle};
use crate::site::SiteModel;
use crate::tracking::mot::Matches;
use crate::truth::{TrackRow, Truth};
use crate::types::{LaneId, SectionId, TrackId};
use serde::Serialize;
use std::collections::HashMap;

#[derive(Debug, Clone, Default, Serialize)]
pub struct LabelReport {
    pub maneuver_accuracy: f64,
    /// Truth vehicles that crossed the box within the recording (what maneuver accuracy
    /// counts).
    pub crossing_vehicles: usize,
    pub section_accuracy: f64,
    pub lane_accuracy: f64,
    /// Matched points that section and lane accuracy count.
    pub matched_points: usize,
    pub pair_precision: f64,
    pub pair_recall: f64,
    pub first_through_accuracy: f64,
    pub pet_mae_s: f64,
    pub truth_pairs: usize,
    pub pairs: usize,
    pub matched_pairs: usize,
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

/// Our section ids as the truth's: each of our arms to the true arm within 25° of it.
fn section_map(ours: &SiteModel, truth: &SiteModel) -> HashMap<SectionId, SectionId> {
    let mut m = HashMap::from([(SectionId::INTERSECTION, SectionId::INTERSECTION)]);
    for a in &ours.arms {
        if let Some(t) = truth.arms.iter().min_by(|x, y| {
            let dx = wrap_angle(x.heading_rad() - a.heading_rad()).abs();
            let dy = wrap_angle(y.heading_rad() - a.heading_rad()).abs();
            dx.total_cmp(&dy)
        }) && wrap_angle(t.heading_rad() - a.heading_rad()).abs() < 25f64.to_radians()
        {
            m.insert(SectionId(a.id), SectionId(t.id));
        }
    }
    m
}

/// Our lane numbers as the truth's: the same side of the centre line and the same count
/// from it (the two sites may number a different count of lanes).
fn lane_as_truth(
    lane: LaneId,
    ours: Option<&crate::site::SiteArm>,
    truth: Option<&crate::site::SiteArm>,
) -> LaneId {
    match (ours, truth) {
        (Some(o), Some(t)) if lane.0 > o.lanes_in => LaneId(t.lanes_in + (lane.0 - o.lanes_in)),
        _ => lane,
    }
}

/// Whether located points reach an arm, then the box, then an arm: the vehicle drove
/// through the intersection within the recording.
fn crosses_box(points: &[TrackPoint]) -> bool {
    let sec: Vec<SectionId> = points
        .iter()
        .filter_map(|p| p.road.map(|r| r.section_id))
        .collect();
    match (
        sec.iter().position(|s| *s == SectionId::INTERSECTION),
        sec.iter().rposition(|s| *s == SectionId::INTERSECTION),
    ) {
        (Some(a), Some(b)) => a > 0 && b + 1 < sec.len(),
        _ => false,
    }
}

/// Scores labelled tracks, their located points (in our site's world frame) and pairs.
/// `matches` pairs truth vehicles and tracks (from [`crate::tracking::mot`]).
pub fn evaluate(
    truth: &Truth,
    true_site: &SiteModel,
    site: &SiteModel,
    tracks: &[Track],
    points: &[TrackPoint],
    pairs: &[InteractionPair],
    matches: &Matches,
) -> LabelReport {
    let ids = Identities::of(matches);
    let (crossing, right) = score_maneuvers(truth, true_site, tracks, &ids);
    let (n, sec_ok, lane_ok) = score_road_positions(truth, true_site, site, points, matches);
    let (matched, first_ok, pet_err) = score_pairs(truth, pairs, &ids);
    LabelReport {
        maneuver_accuracy: ratio(right, crossing),
        crossing_vehicles: crossing,
        section_accuracy: ratio(sec_ok, n),
        lane_accuracy: ratio(lane_ok, n),
        matched_points: n,
        pair_precision: ratio(matched, pairs.len()),
        pair_recall: ratio(matched, truth.pairs.len()),
        first_through_accuracy: ratio(first_ok, matched),
        pet_mae_s: if matched == 0 {
            0.0
        } else {
            pet_err / matched as f64
        },
        truth_pairs: truth.pairs.len(),
        pairs: pairs.len(),
        matched_pairs: matched,
    }
}

/// Which truth vehicle each track stands for, and which track represents each truth
/// vehicle.
struct Identities {
    /// Each track stands for the truth vehicle it matched most often.
    truth_of: HashMap<TrackId, i64>,
    /// Each truth vehicle is represented by the track that stood for it most often (a
    /// vehicle whose track broke keeps the piece that followed it longest).
    representative: HashMap<i64, (TrackId, usize)>,
}

impl Identities {
    fn of(matches: &Matches) -> Identities {
        let mut counts: HashMap<(TrackId, i64), usize> = HashMap::new();
        for (_, g, h) in &matches.rows {
            *counts.entry((*h, *g)).or_default() += 1;
        }
        let mut truth_of: HashMap<TrackId, (i64, usize)> = HashMap::new();
        for (&(h, g), &n) in &counts {
            let e = truth_of.entry(h).or_insert((g, 0));
            if n > e.1 || (n == e.1 && g < e.0) {
                *e = (g, n);
            }
        }
        let mut representative: HashMap<i64, (TrackId, usize)> = HashMap::new();
        for (&h, &(g, n)) in &truth_of {
            let e = representative.entry(g).or_insert((h, 0));
            if n > e.1 || (n == e.1 && h < e.0) {
                *e = (h, n);
            }
        }
        let truth_of = truth_of.into_iter().map(|(h, (g, _))| (h, g)).collect();
        Identities {
            truth_of,
            representative,
        }
    }
}

/// Maneuvers: of the truth vehicles whose visible path crosses the box, (how many, how
/// many whose representative track has their maneuver).
fn score_maneuvers(
    truth: &Truth,
    true_site: &SiteModel,
    tracks: &[Track],
    ids: &Identities,
) -> (usize, usize) {
    let track_of: HashMap<TrackId, &Track> = tracks.iter().map(|t| (t.track_id, t)).collect();
    let mut rows_by_track: HashMap<i64, Vec<&TrackRow>> = HashMap::new();
    for r in truth.tracks.iter().filter(|r| r.visible == 1) {
        rows_by_track.entry(r.track_id).or_default().push(r);
    }
    let as_points = |rows: &[&TrackRow]| -> Vec<TrackPoint> {
        rows.iter()
            .map(|r| TrackPoint {
                track_id: TrackId(r.track_id),
                frame: r.frame,
                x_m: r.x_m,
                y_m: r.y_m,
                vx_mps: 0.0,
                vy_mps: 0.0,
                ax_mps2: 0.0,
                ay_mps2: 0.0,
                heading_rad: r.heading_rad,
                road: true_site.road_position(Vec2::new(r.x_m, r.y_m)),
                interpolated: false,
            })
            .collect()
    };
    let (mut crossing, mut right) = (0usize, 0usize);
    for m in &truth.tracks_meta {
        let Some(rows) = rows_by_track.get_mut(&m.track_id) else {
            continue;
        };
        rows.sort_by_key(|r| r.frame);
        if !crosses_box(&as_points(rows)) {
            continue;
        }
        crossing += 1;
        let ours = ids
            .representative
            .get(&m.track_id)
            .and_then(|(h, _)| track_of.get(h))
            .and_then(|t| t.maneuver);
        if ours == Some(m.maneuver) {
            right += 1;
        }
    }
    (crossing, right)
}

/// Sections and lanes on matched rows: (rows with a true road position, right
/// section, right section and lane).
fn score_road_positions(
    truth: &Truth,
    true_site: &SiteModel,
    site: &SiteModel,
    points: &[TrackPoint],
    matches: &Matches,
) -> (usize, usize, usize) {
    let sections = section_map(site, true_site);
    let truth_row: HashMap<(u32, i64), &TrackRow> = truth
        .tracks
        .iter()
        .map(|r| ((r.frame, r.track_id), r))
        .collect();
    let point_at: HashMap<(u32, TrackId), &TrackPoint> =
        points.iter().map(|p| ((p.frame, p.track_id), p)).collect();
    let (mut n, mut sec_ok, mut lane_ok) = (0usize, 0usize, 0usize);
    for (frame, g, h) in &matches.rows {
        let (Some(r), Some(p)) = (truth_row.get(&(*frame, *g)), point_at.get(&(*frame, *h))) else {
            continue;
        };
        let Some(want) = true_site.road_position(Vec2::new(r.x_m, r.y_m)) else {
            continue;
        };
        n += 1;
        let Some(got) = p.road else {
            continue;
        };
        let sec = sections.get(&got.section_id).copied();
        if sec == Some(want.section_id) {
            sec_ok += 1;
            let lane = lane_as_truth(
                got.lane_id,
                site.arm(got.section_id),
                true_site.arm(want.section_id),
            );
            if lane == want.lane_id {
                lane_ok += 1;
            }
        }
    }
    (n, sec_ok, lane_ok)
}

/// Pairs: (truth pairs found, of them with the right first through, the sum of their
/// PET errors, s).
fn score_pairs(truth: &Truth, pairs: &[InteractionPair], ids: &Identities) -> (usize, usize, f64) {
    let truth_of = &ids.truth_of;
    let key = |a: i64, b: i64| (a.min(b), a.max(b));
    let truth_pairs: HashMap<(i64, i64), &crate::truth::PairRow> = truth
        .pairs
        .iter()
        .map(|p| (key(p.track_a, p.track_b), p))
        .collect();
    let (mut matched, mut first_ok, mut pet_err) = (0usize, 0usize, 0.0);
    let mut found = std::collections::HashSet::new();
    for p in pairs {
        let (Some(&a), Some(&b)) = (truth_of.get(&p.track_a), truth_of.get(&p.track_b)) else {
            continue;
        };
        let Some(t) = truth_pairs.get(&key(a, b)) else {
            continue;
        };
        // A truth pair found twice (by two pieces of one vehicle's track) counts once.
        if !found.insert(key(a, b)) {
            continue;
        }
        matched += 1;
        if truth_of.get(&p.first_through) == Some(&t.first_through) {
            first_ok += 1;
        }
        pet_err += (p.pet_s - t.pet_s).abs();
    }
    (matched, first_ok, pet_err)
}
