//! Who drives ahead of, behind and beside whom in one frame: the neighbours NGSIM
//! (Preceding/Following, headways) and highD (the eight surrounding vehicles) record.
//!
//! Two vehicles are in the same lane when their points have the same section and lane
//! (inside the intersection box, lane 0, nobody has neighbours). "Ahead" is along the
//! subject's own heading; the distance is the centre-to-centre offset along it. The lanes
//! to the left and right are the next lanes of the same direction in the site model
//! (lanes count from the centre line: entry lanes `1..=lanes_in`, exit lanes after them).

use crate::dataset::{Track, TrackPoint};
use crate::site::SiteModel;
use crate::types::TrackId;
use std::collections::BTreeMap;

/// Another vehicle and its offset along the subject's heading (m, centre to centre;
/// positive ahead).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Other {
    pub id: TrackId,
    pub offset_m: f64,
    /// Index of the other vehicle in the frame's slice.
    pub index: usize,
}

/// The neighbours of one vehicle in one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Neighbours {
    pub preceding: Option<Other>,
    pub following: Option<Other>,
    /// Preceding, alongside and following in the lane to the left.
    pub left: [Option<TrackId>; 3],
    /// The same in the lane to the right.
    pub right: [Option<TrackId>; 3],
}

/// The lanes left and right of `lane` in `section` that carry the same direction.
pub fn side_lanes(site: Option<&SiteModel>, section: u32, lane: u32) -> (Option<u32>, Option<u32>) {
    let Some(arm) = site.and_then(|s| s.arms.iter().find(|a| a.id == section)) else {
        return (None, None);
    };
    let (n_in, n_out) = (arm.lanes_in, arm.lanes_out);
    if lane == 0 {
        (None, None)
    } else if lane <= n_in {
        // Entry lanes: 1 is next to the centre line, on the driver's left.
        (
            (lane > 1).then(|| lane - 1),
            (lane < n_in).then(|| lane + 1),
        )
    } else {
        let k = lane - n_in;
        ((k > 1).then(|| lane - 1), (k < n_out).then(|| lane + 1))
    }
}

/// The neighbours of every vehicle of a frame (`vehicles[i]` with its track).
pub fn neighbours(vehicles: &[(&Track, &TrackPoint)], site: Option<&SiteModel>) -> Vec<Neighbours> {
    // Vehicles by (section, lane), lane 0 excluded.
    let mut by_lane: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
    for (i, (_, p)) in vehicles.iter().enumerate() {
        if let Some(r) = p.road.filter(|r| r.section_id.0 > 0 && r.lane_id.0 > 0) {
            by_lane
                .entry((r.section_id.0, r.lane_id.0))
                .or_default()
                .push(i);
        }
    }
    let offset = |i: usize, j: usize| {
        let (a, b) = (vehicles[i].1, vehicles[j].1);
        (b.x_m - a.x_m) * a.heading_rad.cos() + (b.y_m - a.y_m) * a.heading_rad.sin()
    };
    let nearest = |i: usize, lane: &[usize], ahead: bool| -> Option<Other> {
        lane.iter()
            .filter(|&&j| j != i)
            .map(|&j| (j, offset(i, j)))
            .filter(|&(_, o)| if ahead { o > 0.0 } else { o < 0.0 })
            .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .map(|(j, o)| Other {
                id: vehicles[j].1.track_id,
                offset_m: o,
                index: j,
            })
    };
    let beside = |i: usize, lane: Option<&Vec<usize>>| -> [Option<TrackId>; 3] {
        let Some(lane) = lane else {
            return [None; 3];
        };
        let len_i = vehicles[i].0.length_m;
        let overlaps = |j: usize| offset(i, j).abs() < 0.5 * (len_i + vehicles[j].0.length_m);
        let alongside = lane
            .iter()
            .filter(|&&j| overlaps(j))
            .min_by(|&&a, &&b| offset(i, a).abs().total_cmp(&offset(i, b).abs()))
            .map(|&j| vehicles[j].1.track_id);
        let rest: Vec<usize> = lane.iter().copied().filter(|&j| !overlaps(j)).collect();
        [
            nearest(i, &rest, true).map(|o| o.id),
            alongside,
            nearest(i, &rest, false).map(|o| o.id),
        ]
    };
    vehicles
        .iter()
        .enumerate()
        .map(|(i, (_, p))| {
            let Some(r) = p.road.filter(|r| r.section_id.0 > 0 && r.lane_id.0 > 0) else {
                return Neighbours::default();
            };
            let (section, lane) = (r.section_id.0, r.lane_id.0);
            let same = &by_lane[&(section, lane)];
            let (left, right) = side_lanes(site, section, lane);
            Neighbours {
                preceding: nearest(i, same, true),
                following: nearest(i, same, false),
                left: beside(i, left.and_then(|l| by_lane.get(&(section, l)))),
                right: beside(i, right.and_then(|l| by_lane.get(&(section, l)))),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::RoadPosition;
    use crate::types::{LaneId, SectionId, VehicleClass};

    fn track(id: i64) -> Track {
        Track {
            track_id: TrackId(id),
            class: VehicleClass::Car,
            length_m: 4.0,
            width_m: 1.8,
            first_frame: 0,
            last_frame: 10,
            maneuver: None,
            entry_section: None,
            exit_section: None,
        }
    }

    fn at(id: i64, x: f64, lane: u32) -> TrackPoint {
        TrackPoint {
            track_id: TrackId(id),
            frame: 0,
            x_m: x,
            y_m: 0.0,
            vx_mps: -5.0,
            vy_mps: 0.0,
            ax_mps2: 0.0,
            ay_mps2: 0.0,
            // Driving towards -x, as on an entry lane of an arm to the east.
            heading_rad: std::f64::consts::PI,
            road: Some(RoadPosition {
                section_id: SectionId(1),
                lane_id: LaneId(lane),
                s_m: x,
                d_m: 0.0,
            }),
            interpolated: false,
        }
    }

    #[test]
    fn the_vehicle_ahead_is_along_the_heading() {
        let tracks: Vec<Track> = (1..=4).map(track).collect();
        // Lane 1: vehicle 1 at x 20 drives towards -x behind vehicle 2 at x 10; vehicle 3
        // at x 30 follows. Vehicle 4 in lane 2 is beside vehicle 1.
        let points = [
            at(1, 20.0, 1),
            at(2, 10.0, 1),
            at(3, 30.0, 1),
            at(4, 21.0, 2),
        ];
        let v: Vec<(&Track, &TrackPoint)> = tracks.iter().zip(points.iter()).collect();
        let site = crate::site::tests::cross();
        let n = neighbours(&v, Some(&site));
        assert_eq!(n[0].preceding.map(|o| o.id), Some(TrackId(2)));
        assert!((n[0].preceding.unwrap().offset_m - 10.0).abs() < 1e-9);
        assert_eq!(n[0].following.map(|o| o.id), Some(TrackId(3)));
        assert_eq!(n[1].preceding, None);
        assert_eq!(n[2].following, None);
        // Lane 2 is to the right of entry lane 1 (lanes count from the centre line).
        assert_eq!(n[0].right, [None, Some(TrackId(4)), None]);
        assert_eq!(n[0].left, [None; 3]);
        assert_eq!(
            n[3].left,
            [Some(TrackId(2)), Some(TrackId(1)), Some(TrackId(3))]
        );
    }

    #[test]
    fn side_lanes_keep_to_one_direction() {
        let site = crate::site::tests::cross(); // 2 entry lanes, 1 exit lane
        assert_eq!(side_lanes(Some(&site), 1, 1), (None, Some(2)));
        assert_eq!(side_lanes(Some(&site), 1, 2), (Some(1), None));
        assert_eq!(side_lanes(Some(&site), 1, 3), (None, None));
        assert_eq!(side_lanes(None, 1, 1), (None, None));
        assert_eq!(side_lanes(Some(&site), 9, 1), (None, None));
    }
}
