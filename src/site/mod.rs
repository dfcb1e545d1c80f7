//! The site model: an intersection as its centre, its arms (sections) and their lanes,
//! with the metres-per-pixel scale of the reference frame — read from a JSON site file
//! (`data/sites/*.json` has examples) or inferred from the tracks (`infer`). It gives every
//! world point its road coordinates (section, lane, s along the arm from the stop line,
//! d across it).
//!
//! Conventions (close to NGSIM's): section 0 is the intersection box, arms are sections
//! 1, 2, …; each arm's reference line runs from the centre outwards along `heading_deg`
//! (shifted sideways by `center_line_offset_m`): it is the centre line between the entry
//! lanes (on its left, d > 0, traffic towards the centre, as right-hand traffic drives)
//! and the exit lanes (on its right, d < 0). Entry lanes are numbered 1..=lanes_in from
//! the centre line outwards, exit lanes lanes_in+1..=lanes_in+lanes_out, also from the
//! centre line outwards; lane 0 is none (the box). s is measured from the stop line
//! outwards (negative inside the box, where the nearest arm's frame is used).

pub mod infer;

use crate::dataset::RoadPosition;
use crate::geometry::{Vec2, WorldFromRef, left_normal, unit, wrap_angle};
use crate::types::{LaneId, SectionId};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One arm of the intersection: a section of the road frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteArm {
    /// Section ID, ≥ 1 (0 is the intersection box).
    pub id: u32,
    /// Direction from the centre out along the arm, world frame, degrees CCW from +x.
    pub heading_deg: f64,
    /// Distance from the centre to the stop line along the arm, m.
    pub stop_line_m: f64,
    pub lanes_in: u32,
    pub lanes_out: u32,
    pub lane_width_m: f64,
    /// Sideways shift of the centre line from the line through the centre, m (positive
    /// towards the entry side).
    #[serde(default)]
    pub center_line_offset_m: f64,
}

/// A whole site.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteModel {
    pub name: String,
    /// Metres per reference-frame pixel.
    pub m_per_px: f64,
    /// The intersection centre in reference-frame pixels (the world frame's origin).
    pub center_ref_px: [f64; 2],
    pub arms: Vec<SiteArm>,
    /// The road's outline in reference-frame pixels, when known (detections off it are
    /// dropped).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub road_polygon_ref_px: Option<Vec<[f64; 2]>>,
    /// How the model was made: "file", or what inference assumed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum SiteError {
    #[error("cannot read site file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("site file {path} is not a valid site: {source}")]
    Json {
        path: String,
        source: serde_json::Error,
    },
    #[error("site {what}: {field} {problem}")]
    Invalid {
        what: String,
        field: String,
        problem: String,
    },
}

impl SiteArm {
    /// Unit vector from the centre out along the arm.
    pub fn u(&self) -> Vec2 {
        unit(self.heading_deg.to_radians())
    }
    /// Unit normal towards the entry side.
    pub fn n(&self) -> Vec2 {
        left_normal(self.u())
    }
    pub fn heading_rad(&self) -> f64 {
        self.heading_deg.to_radians()
    }
    /// (r along the arm from the centre, d across it from the centre line), m.
    pub fn local(&self, p: Vec2) -> (f64, f64) {
        (
            p.dot(&self.u()),
            p.dot(&self.n()) - self.center_line_offset_m,
        )
    }
    /// The world point at `r` along the arm and `d` across its centre line.
    pub fn point(&self, r: f64, d: f64) -> Vec2 {
        self.u() * r + self.n() * (d + self.center_line_offset_m)
    }
    /// The lane holding lateral offset `d` (clamped to the outermost lane).
    pub fn lane_at(&self, d: f64) -> LaneId {
        let k = ((d.abs() / self.lane_width_m).ceil() as u32).max(1);
        if d > 0.0 {
            LaneId(k.min(self.lanes_in.max(1)))
        } else {
            LaneId(self.lanes_in + k.min(self.lanes_out.max(1)))
        }
    }
    /// The lateral offset of the centre of entry lane `k` (1 = next to the centre line).
    pub fn entry_lane_center(&self, k: u32) -> f64 {
        (k as f64 - 0.5) * self.lane_width_m
    }
    /// The lateral offset of the centre of exit lane `k` (1 = next to the centre line).
    pub fn exit_lane_center(&self, k: u32) -> f64 {
        -(k as f64 - 0.5) * self.lane_width_m
    }
    fn half_widths(&self) -> (f64, f64) {
        (
            self.lanes_in as f64 * self.lane_width_m,
            self.lanes_out as f64 * self.lane_width_m,
        )
    }
}

/// How far outside its outer lanes a point still belongs to an arm, m.
const SHOULDER_M: f64 = 1.5;

impl SiteModel {
    /// A four-arm crossing for tests and examples: arms every 90° from the east, stop
    /// lines 12 m out, two entry lanes and one exit lane of 3.5 m each, 0.1 m/px around
    /// the centre of a 1920×1080 frame.
    pub fn example_cross() -> SiteModel {
        let arm = |id: u32, heading_deg: f64| SiteArm {
            id,
            heading_deg,
            stop_line_m: 12.0,
            lanes_in: 2,
            lanes_out: 1,
            lane_width_m: 3.5,
            center_line_offset_m: 0.0,
        };
        SiteModel {
            name: "cross".into(),
            m_per_px: 0.1,
            center_ref_px: [960.0, 540.0],
            arms: vec![arm(1, 0.0), arm(2, 90.0), arm(3, 180.0), arm(4, 270.0)],
            road_polygon_ref_px: None,
            notes: vec![],
        }
    }

    /// Reads and checks a site file.
    pub fn read(path: &Path) -> Result<SiteModel, SiteError> {
        let text = std::fs::read_to_string(path).map_err(|source| SiteError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let site: SiteModel = serde_json::from_str(&text).map_err(|source| SiteError::Json {
            path: path.display().to_string(),
            source,
        })?;
        site.validate(&path.display().to_string())?;
        Ok(site)
    }

    /// Writes the site as pretty JSON.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).expect("a site serializes");
        std::fs::write(path, text + "\n")
    }

    /// Checks the model, naming the first field that is wrong.
    pub fn validate(&self, what: &str) -> Result<(), SiteError> {
        let bad = |field: String, problem: String| SiteError::Invalid {
            what: what.to_string(),
            field,
            problem,
        };
        if !(self.m_per_px.is_finite() && self.m_per_px > 0.0 && self.m_per_px < 10.0) {
            return Err(bad(
                "m_per_px".into(),
                format!(
                    "must be a positive scale below 10 m/px, not {}",
                    self.m_per_px
                ),
            ));
        }
        if !self.center_ref_px.iter().all(|v| v.is_finite()) {
            return Err(bad(
                "center_ref_px".into(),
                "must be two finite numbers".into(),
            ));
        }
        if self.arms.len() < 2 {
            return Err(bad(
                "arms".into(),
                format!("needs at least 2 arms, has {}", self.arms.len()),
            ));
        }
        for (i, a) in self.arms.iter().enumerate() {
            let f = |name: &str| format!("arms[{i}].{name}");
            if a.id == 0 {
                return Err(bad(
                    f("id"),
                    "must be 1 or more (0 is the intersection box)".into(),
                ));
            }
            if self.arms[..i].iter().any(|b| b.id == a.id) {
                return Err(bad(f("id"), format!("{} is used twice", a.id)));
            }
            if !a.heading_deg.is_finite() {
                return Err(bad(f("heading_deg"), "must be a number".into()));
            }
            if !(a.stop_line_m.is_finite() && a.stop_line_m > 0.0 && a.stop_line_m <= 100.0) {
                return Err(bad(
                    f("stop_line_m"),
                    format!(
                        "must be between 0 and 100 m from the centre, not {} (the arm must meet the intersection)",
                        a.stop_line_m
                    ),
                ));
            }
            if a.lanes_in + a.lanes_out == 0 || a.lanes_in > 8 || a.lanes_out > 8 {
                return Err(bad(
                    f("lanes_in"),
                    format!(
                        "an arm needs 1 to 8 lanes each way and at least one in all, not {} in and {} out",
                        a.lanes_in, a.lanes_out
                    ),
                ));
            }
            if !(a.lane_width_m.is_finite() && (2.0..=6.0).contains(&a.lane_width_m)) {
                return Err(bad(
                    f("lane_width_m"),
                    format!("must be between 2 and 6 m, not {}", a.lane_width_m),
                ));
            }
            if !(a.center_line_offset_m.is_finite() && a.center_line_offset_m.abs() <= 20.0) {
                return Err(bad(
                    f("center_line_offset_m"),
                    format!("must be within 20 m, not {}", a.center_line_offset_m),
                ));
            }
            for (j, b) in self.arms[..i].iter().enumerate() {
                let gap = wrap_angle(a.heading_rad() - b.heading_rad())
                    .abs()
                    .to_degrees();
                if gap < 20.0 {
                    return Err(bad(
                        f("heading_deg"),
                        format!(
                            "is {gap:.0}° from arms[{j}]: two arms that close overlap instead of meeting at the centre"
                        ),
                    ));
                }
            }
        }
        if let Some(poly) = &self.road_polygon_ref_px
            && (poly.len() < 3 || poly.iter().flatten().any(|v| !v.is_finite()))
        {
            return Err(bad(
                "road_polygon_ref_px".into(),
                "must have at least 3 finite points".into(),
            ));
        }
        Ok(())
    }

    /// The world frame of the site.
    pub fn world(&self) -> WorldFromRef {
        WorldFromRef {
            m_per_px: self.m_per_px,
            center_ref_px: Vec2::new(self.center_ref_px[0], self.center_ref_px[1]),
        }
    }

    pub fn arm(&self, id: SectionId) -> Option<&SiteArm> {
        self.arms.iter().find(|a| a.id == id.0)
    }

    /// The arm whose direction is nearest to the direction of `p` from the centre
    /// (`None` for a site without arms, which validation refuses).
    pub fn nearest_arm(&self, p: Vec2) -> Option<&SiteArm> {
        let ang = p.y.atan2(p.x);
        self.arms.iter().min_by(|a, b| {
            let da = wrap_angle(ang - a.heading_rad()).abs();
            let db = wrap_angle(ang - b.heading_rad()).abs();
            da.total_cmp(&db)
        })
    }

    /// The road coordinates of world point `p` (m): on an arm past its stop line and
    /// within its lanes (plus a shoulder), that arm; inside the stop lines, the box
    /// (section 0, lane 0, in the nearest arm's frame); elsewhere (off the road) `None`.
    pub fn road_position(&self, p: Vec2) -> Option<RoadPosition> {
        for a in &self.arms {
            let (r, d) = a.local(p);
            let (w_in, w_out) = a.half_widths();
            if r >= a.stop_line_m && d <= w_in + SHOULDER_M && d >= -w_out - SHOULDER_M {
                return Some(RoadPosition {
                    section_id: SectionId(a.id),
                    lane_id: a.lane_at(d),
                    s_m: r - a.stop_line_m,
                    d_m: d,
                });
            }
        }
        // Inside the stop line of the arm it lies towards, and no farther out than the
        // corners of the box.
        let a = self.nearest_arm(p)?;
        let (r, d) = a.local(p);
        let corner = self
            .arms
            .iter()
            .map(|a| {
                let (w_in, w_out) = a.half_widths();
                a.stop_line_m.hypot(w_in.max(w_out) + SHOULDER_M)
            })
            .fold(0.0, f64::max);
        (r < a.stop_line_m && p.norm() <= corner).then_some(RoadPosition {
            section_id: SectionId::INTERSECTION,
            lane_id: LaneId::NONE,
            s_m: r - a.stop_line_m,
            d_m: d,
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn cross() -> SiteModel {
        SiteModel::example_cross()
    }

    #[test]
    fn points_get_their_section_lane_and_offsets() {
        let s = cross();
        // East arm, 20 m out, 5 m to the north: the second entry lane (westbound).
        let p = s.road_position(Vec2::new(20.0, 5.0)).unwrap();
        assert_eq!((p.section_id, p.lane_id), (SectionId(1), LaneId(2)));
        assert!((p.s_m - 8.0).abs() < 1e-9 && (p.d_m - 5.0).abs() < 1e-9);
        // South of the east arm's centre line: its exit lane, numbered after the entries.
        let p = s.road_position(Vec2::new(30.0, -1.0)).unwrap();
        assert_eq!((p.section_id, p.lane_id), (SectionId(1), LaneId(3)));
        // North arm (heading 90°): entry side is west of it.
        let p = s.road_position(Vec2::new(-1.0, 40.0)).unwrap();
        assert_eq!((p.section_id, p.lane_id), (SectionId(2), LaneId(1)));
        // The box.
        let p = s.road_position(Vec2::new(3.0, 2.0)).unwrap();
        assert_eq!(
            (p.section_id, p.lane_id),
            (SectionId::INTERSECTION, LaneId::NONE)
        );
        assert!(p.s_m < 0.0);
        // Off the road, between two arms.
        assert!(s.road_position(Vec2::new(30.0, 30.0)).is_none());
    }

    #[test]
    fn a_bad_site_names_the_field() {
        let mut s = cross();
        s.arms[2].lane_width_m = 12.0;
        let e = s.validate("x").unwrap_err().to_string();
        assert!(e.contains("arms[2].lane_width_m"), "{e}");
        let mut s = cross();
        s.arms[1].heading_deg = 5.0;
        let e = s.validate("x").unwrap_err().to_string();
        assert!(
            e.contains("arms[1].heading_deg") && e.contains("overlap"),
            "{e}"
        );
        let mut s = cross();
        s.arms[0].stop_line_m = -3.0;
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("arms[0].stop_line_m")
        );
        let mut s = cross();
        s.arms[3].id = 2;
        assert!(
            s.validate("x")
                .unwrap_err()
                .to_string()
                .contains("arms[3].id")
        );
        // Missing fields and bad JSON are named by the parser.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("site.json");
        std::fs::write(
            &p,
            r#"{"name": "x", "m_per_px": 0.1, "center_ref_px": [1, 2]}"#,
        )
        .unwrap();
        let e = SiteModel::read(&p).unwrap_err().to_string();
        assert!(e.contains("missing field `arms`"), "{e}");
        std::fs::write(&p, "{ not json").unwrap();
        assert!(
            SiteModel::read(&p)
                .unwrap_err()
                .to_string()
                .contains("site.json")
        );
        // A good one round-trips.
        cross().write(&p).unwrap();
        assert_eq!(SiteModel::read(&p).unwrap(), cross());
    }
}
