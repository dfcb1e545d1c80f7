//! The fixed-time signal plan: phases in turn, each green, yellow, then all-red.

use super::scenario::Scenario;

/// What an approach's signal shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aspect {
    Green,
    Yellow,
    Red,
}

#[derive(Debug, Clone)]
pub struct SignalPlan {
    /// (green, yellow, all-red) per phase, s.
    phases: Vec<(f64, f64, f64)>,
    cycle_s: f64,
    /// Cycle time at simulation time 0 (frame 0).
    offset_s: f64,
}

impl SignalPlan {
    pub fn new(sc: &Scenario) -> Self {
        SignalPlan {
            phases: sc
                .phases
                .iter()
                .map(|p| (p.green_s, p.yellow_s, p.all_red_s))
                .collect(),
            cycle_s: sc.cycle_s(),
            offset_s: sc.cycle_time_at_start_s,
        }
    }

    /// The aspect shown to approaches of `phase` at time `t_s` (0 = frame 0).
    pub fn aspect(&self, phase: usize, t_s: f64) -> Aspect {
        let mut tc = (t_s + self.offset_s).rem_euclid(self.cycle_s);
        for (k, (g, y, r)) in self.phases.iter().enumerate() {
            let len = g + y + r;
            if tc < len {
                if k != phase {
                    return Aspect::Red;
                }
                return if tc < *g {
                    Aspect::Green
                } else if tc < g + y {
                    Aspect::Yellow
                } else {
                    Aspect::Red
                };
            }
            tc -= len;
        }
        Aspect::Red
    }

    /// A description for gt/meta.json.
    pub fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "type": "fixed_time",
            "cycle_s": self.cycle_s,
            "cycle_time_at_frame0_s": self.offset_s,
            "left_turns": "permissive (yield to opposing through and right-turning traffic)",
            "phases": self.phases.iter().enumerate().map(|(k, (g, y, r))| serde_json::json!({
                "phase": k, "green_s": g, "yellow_s": y, "all_red_s": r
            })).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_alternate_with_clearance() {
        let sc = Scenario::four_way();
        let plan = SignalPlan::new(&sc);
        let t0 = -sc.cycle_time_at_start_s;
        assert_eq!(plan.aspect(0, t0 + 1.0), Aspect::Green);
        assert_eq!(plan.aspect(1, t0 + 1.0), Aspect::Red);
        let g = sc.phases[0].green_s;
        assert_eq!(plan.aspect(0, t0 + g + 0.5), Aspect::Yellow);
        assert_eq!(
            plan.aspect(0, t0 + g + sc.phases[0].yellow_s + 0.5),
            Aspect::Red
        );
        assert_eq!(
            plan.aspect(1, t0 + g + sc.phases[0].yellow_s + 0.5),
            Aspect::Red,
            "all-red"
        );
        let p1 = g + sc.phases[0].yellow_s + sc.phases[0].all_red_s;
        assert_eq!(plan.aspect(1, t0 + p1 + 0.5), Aspect::Green);
        // Never two phases green at once.
        for i in 0..2000 {
            let t = i as f64 * 0.1 - 50.0;
            assert!(!(plan.aspect(0, t) == Aspect::Green && plan.aspect(1, t) == Aspect::Green));
        }
    }
}
