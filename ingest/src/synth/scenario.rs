//! Scenario definitions: the intersection layout, the camera, the signal plan and the
//! traffic demand of each named synthetic world.

use std::fmt;

/// One approach arm of the synthetic intersection.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSpec {
    /// Direction from the centre out along the arm, world frame, degrees CCW from +x.
    pub heading_deg: f64,
    pub lanes_in: u32,
    pub lanes_out: u32,
    pub lane_width_m: f64,
    /// Signal group that controls the arm's entry.
    pub phase: usize,
    /// Arrivals per hour on the whole approach.
    pub flow_vph: f64,
    /// Whether the innermost entry lane is a left-turn bay (left turns only; through
    /// traffic uses the lanes beside it).
    pub left_bay: bool,
    /// Free speed of the approach, m/s.
    pub speed_mps: f64,
}

/// A signal phase: green, then yellow, then all-red.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseSpec {
    pub green_s: f64,
    pub yellow_s: f64,
    pub all_red_s: f64,
}

/// Drone motion amplitudes.
#[derive(Debug, Clone, PartialEq)]
pub struct DroneSpec {
    /// Slow drift of the image centre, px (peak).
    pub drift_px: f64,
    /// Slow rotation, degrees (peak).
    pub rotation_deg: f64,
    /// Slow relative change of scale (altitude), peak.
    pub scale: f64,
    /// Frame-to-frame jitter, px (standard deviation of the shake).
    pub jitter_px: f64,
}

/// A whole synthetic world.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: &'static str,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    pub m_per_px: f64,
    pub arms: Vec<ArmSpec>,
    pub phases: Vec<PhaseSpec>,
    /// Seconds into the cycle (phase 0 green starts at 0) at frame 0.
    pub cycle_time_at_start_s: f64,
    /// Shares of GS, TL, TR among the exits an arm offers (renormalised per arm).
    pub turn_shares: [f64; 3],
    pub drone: DroneSpec,
    /// Peak relative brightness drift.
    pub brightness_drift: f64,
    /// Standard deviation of the per-pixel sensor noise, grey levels.
    pub noise_sd: f64,
    /// Trees overhanging the road edge.
    pub n_trees: usize,
}

/// The scenario name did not match any known one.
#[derive(Debug, Clone, thiserror::Error)]
#[error("unknown scenario {0:?}; known: {known}", known = Scenario::NAMES.join(", "))]
pub struct UnknownScenario(pub String);

/// An arm with `lanes` lanes each way (plus a left-turn bay on entry when `bay`).
fn arm(
    heading_deg: f64,
    lanes: u32,
    bay: bool,
    phase: usize,
    flow_vph: f64,
    speed_mps: f64,
) -> ArmSpec {
    ArmSpec {
        heading_deg,
        lanes_in: lanes + bay as u32,
        lanes_out: lanes,
        lane_width_m: if lanes > 1 { 3.5 } else { 3.4 },
        phase,
        flow_vph,
        left_bay: bay,
        speed_mps,
    }
}

impl Scenario {
    pub const NAMES: &'static [&'static str] = &["four_way", "tee", "four_way_4k", "windy"];

    pub fn by_name(name: &str) -> Result<Scenario, UnknownScenario> {
        match name {
            "four_way" => Ok(Self::four_way()),
            "tee" => Ok(Self::tee()),
            "four_way_4k" => Ok(Self::four_way_4k()),
            "windy" => Ok(Self::windy()),
            other => Err(UnknownScenario(other.to_string())),
        }
    }

    /// Four arms, the main road 2+2 lanes with left-turn bays and the side road 1+1, the layout rotated 17°
    /// from the image axes and not quite orthogonal; 1080p at 30 fps, 0.1 m/px.
    pub fn four_way() -> Scenario {
        let rot = 17.0;
        Scenario {
            name: "four_way",
            width: 1920,
            height: 1080,
            fps: 30.0,
            m_per_px: 0.10,
            arms: vec![
                arm(rot, 2, true, 0, 720.0, 13.9),
                arm(rot + 93.0, 1, false, 1, 330.0, 11.1),
                arm(rot + 180.0, 2, true, 0, 720.0, 13.9),
                arm(rot + 272.0, 1, false, 1, 330.0, 11.1),
            ],
            phases: vec![
                PhaseSpec {
                    green_s: 26.0,
                    yellow_s: 3.5,
                    all_red_s: 2.0,
                },
                PhaseSpec {
                    green_s: 16.0,
                    yellow_s: 3.0,
                    all_red_s: 2.0,
                },
            ],
            // Frame 0 is 10 s into the main road's green: its queue has mostly gone, left
            // turns look for gaps, the yellow (16-19.5 s) lets waiting left-turners
            // clear, and the side road waits at red through the first 20 s.
            cycle_time_at_start_s: 10.0,
            turn_shares: [0.62, 0.24, 0.14],
            drone: DroneSpec {
                drift_px: 28.0,
                rotation_deg: 1.2,
                scale: 0.02,
                jitter_px: 0.6,
            },
            brightness_drift: 0.08,
            noise_sd: 4.0,
            n_trees: 7,
        }
    }

    /// Three arms (a side road on one side of the main road), 25 fps.
    pub fn tee() -> Scenario {
        let rot = -8.0;
        Scenario {
            name: "tee",
            width: 1920,
            height: 1080,
            fps: 25.0,
            m_per_px: 0.10,
            arms: vec![
                arm(rot, 2, true, 0, 1100.0, 13.9),
                arm(rot + 90.0, 1, false, 1, 360.0, 11.1),
                arm(rot + 180.0, 2, true, 0, 1100.0, 13.9),
            ],
            phases: vec![
                PhaseSpec {
                    green_s: 24.0,
                    yellow_s: 3.5,
                    all_red_s: 2.0,
                },
                PhaseSpec {
                    green_s: 14.0,
                    yellow_s: 3.0,
                    all_red_s: 2.0,
                },
            ],
            cycle_time_at_start_s: 40.0,
            turn_shares: [0.55, 0.25, 0.2],
            drone: DroneSpec {
                drift_px: 22.0,
                rotation_deg: 0.9,
                scale: 0.015,
                jitter_px: 0.5,
            },
            brightness_drift: 0.06,
            noise_sd: 4.0,
            n_trees: 6,
        }
    }

    /// The four-way layout filmed in 4K from higher up: small vehicles (about 30 px).
    pub fn four_way_4k() -> Scenario {
        let mut s = Self::four_way();
        s.name = "four_way_4k";
        s.width = 3840;
        s.height = 2160;
        s.m_per_px = 0.06;
        s.drone.drift_px = 50.0;
        s
    }

    /// The four-way layout on a gusty day: strong shake and faster drift.
    pub fn windy() -> Scenario {
        let mut s = Self::four_way();
        s.name = "windy";
        s.drone = DroneSpec {
            drift_px: 45.0,
            rotation_deg: 2.0,
            scale: 0.03,
            jitter_px: 2.5,
        };
        s.brightness_drift = 0.12;
        s
    }

    pub fn cycle_s(&self) -> f64 {
        self.phases
            .iter()
            .map(|p| p.green_s + p.yellow_s + p.all_red_s)
            .sum()
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}x{} @ {} fps, {} m/px, {} arms)",
            self.name,
            self.width,
            self.height,
            self.fps,
            self.m_per_px,
            self.arms.len()
        )
    }
}
