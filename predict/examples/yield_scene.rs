//! Offline analysis of the yield target (README, "Prediction"): every prediction sample of
//! a database with the pair's state and the scene around it at the sample's moment (the
//! queue and leader of each vehicle, its approach's speed, the box, the cross traffic,
//! the vehicles between the counterpart and the conflict point, how long each stood),
//! one CSV row per sample, for `scripts/analysis/yield_scene.py`.
//!
//! `cargo run -p urbanflow-predict --example yield_scene -- DB OUT.csv`
use std::collections::HashMap;
use std::io::Write;
use urbanflow::dataset::{Recording, TrackPoint};
use urbanflow::store::Store;
use urbanflow::types::RecordingId;
use urbanflow_predict::samples::{Sample, SampleConfig, Split, samples_of, split_of};

/// The per-vehicle columns, once for the target (`t_`) and once for the counterpart
/// (`o_`), in the order [`vehicle_features`] returns them.
const PER_VEHICLE: [&str; 15] = [
    "dconf",
    "speed",
    "ax",
    "s",
    "inbox",
    "lane",
    "sec",
    "nlane",
    "gap",
    "lspeed",
    "narm",
    "appr_v",
    "appr_stop",
    "appr_n",
    "ttc",
];

fn speed(p: &TrackPoint) -> f64 {
    p.vx_mps.hypot(p.vy_mps)
}

/// Distance from `p` to the world point `c`, m.
fn to(p: &TrackPoint, c: [f64; 2]) -> f64 {
    (p.x_m - c[0]).hypot(p.y_m - c[1])
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 3, "usage: yield_scene DB OUT.csv");
    let db = std::path::PathBuf::from(&args[1]);
    let out = std::path::PathBuf::from(&args[2]);
    async_io::block_on(write_csv(&db, &out))
}

/// Every sample of every recording in `db`, one row each, into the CSV file `out`.
async fn write_csv(db: &std::path::Path, out: &std::path::Path) -> anyhow::Result<()> {
    let store = Store::open_read_only(db).await?;
    let ids: Vec<_> = store
        .list_recordings()
        .await?
        .iter()
        .map(|r| r.id)
        .collect();
    let mut w = std::io::BufWriter::new(std::fs::File::create(out)?);
    writeln!(w, "{}", header().join(","))?;
    let cfg = SampleConfig::default();
    for (id, split) in split_of(&ids, 4) {
        let rec = store.read_recording(id).await?;
        let samples = samples_of(id, &rec, &cfg);
        let scene = Scene::of(&rec);
        for s in &samples {
            if let Some(row) = sample_row(id, split, &rec, &scene, s) {
                writeln!(w, "{}", row.join(","))?;
            }
        }
    }
    w.flush()?;
    Ok(())
}

/// The CSV's column names.
fn header() -> Vec<String> {
    let mut head = vec![
        "rec",
        "test",
        "target",
        "other",
        "t0",
        "first",
        "to_conflict_s",
        "dir",
        "kind",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for who in ["t", "o"] {
        head.extend(PER_VEHICLE.iter().map(|f| format!("{who}_{f}")));
    }
    head.extend(
        [
            "box_n",
            "box_v",
            "cross_moving",
            "between_n",
            "between_min_gap",
            "t_stand_s",
            "o_stand_s",
            "t_moved_ago_s",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    head
}

/// One recording's points, by frame and by track.
struct Scene<'r> {
    by_frame: HashMap<u32, Vec<&'r TrackPoint>>,
    by_track: HashMap<i64, Vec<&'r TrackPoint>>,
    fps: f64,
}

impl<'r> Scene<'r> {
    fn of(rec: &'r Recording) -> Scene<'r> {
        let mut by_frame: HashMap<u32, Vec<&TrackPoint>> = HashMap::new();
        for p in &rec.points {
            by_frame.entry(p.frame).or_default().push(p);
        }
        let fps = rec.meta.fps;
        let mut by_track: HashMap<i64, Vec<&TrackPoint>> = HashMap::new();
        for p in &rec.points {
            by_track.entry(p.track_id.0).or_default().push(p);
        }
        Scene {
            by_frame,
            by_track,
            fps,
        }
    }

    /// Seconds the vehicle `t` has stood (under 0.5 m/s) up to frame t0, and seconds
    /// since it last drove over 3 m/s.
    fn stand(&self, t: i64, t0: u32) -> (f64, f64) {
        let pts = &self.by_track[&t];
        let i = pts.iter().position(|p| p.frame == t0).unwrap_or(0);
        let mut k = i;
        while k > 0 && speed(pts[k]) < 0.5 {
            k -= 1;
        }
        let mut j = i;
        while j > 0 && speed(pts[j]) < 3.0 {
            j -= 1;
        }
        (
            f64::from(t0 - pts[k].frame) / self.fps,
            f64::from(t0 - pts[j].frame) / self.fps,
        )
    }
}

/// The row of sample `s`; none when its target or counterpart has no point at its
/// moment.
fn sample_row(
    id: RecordingId,
    split: Split,
    rec: &Recording,
    scene: &Scene,
    s: &Sample,
) -> Option<Vec<String>> {
    let now = scene.by_frame.get(&s.t0_frame).cloned().unwrap_or_default();
    let find = |t| now.iter().copied().find(|p| p.track_id == t);
    let (Some(tp), Some(op)) = (find(s.target), find(s.other)) else {
        return None;
    };
    let c = s.conflict_m;
    let mut row = vec![
        id.0.to_string(),
        (split == Split::Test).to_string(),
        s.target.0.to_string(),
        s.other.0.to_string(),
        s.t0_frame.to_string(),
        (s.target_first as u8).to_string(),
        format!("{:.2}", s.to_conflict_s.unwrap_or(-1.0)),
        format!("{}", s.direction),
        format!("{}", rec.pairs[s.pair_index].kind),
    ];
    let (tf, of) = (vehicle_features(tp, c, &now), vehicle_features(op, c, &now));
    let around = Around::of(&now, tp, op, c, of[0]);
    for f in tf.iter().chain(&of) {
        row.push(format!("{f:.3}"));
    }
    row.push(around.in_box.to_string());
    row.push(format!("{:.3}", around.box_v));
    row.push(around.cross_moving.to_string());
    row.push(around.between.to_string());
    row.push(format!("{:.3}", around.min_gap));
    let (ts, tm) = scene.stand(s.target.0, s.t0_frame);
    let (os, _) = scene.stand(s.other.0, s.t0_frame);
    row.push(format!("{ts:.2}"));
    row.push(format!("{os:.2}"));
    row.push(format!("{tm:.2}"));
    Some(row)
}

/// The columns of [`PER_VEHICLE`] for the vehicle `v`, with `c` the conflict point and
/// `now` every vehicle at the sample's moment.
fn vehicle_features(v: &TrackPoint, c: [f64; 2], now: &[&TrackPoint]) -> Vec<f64> {
    let d = to(v, c);
    let v_mps = speed(v);
    let ax = (v.ax_mps2 * v.vx_mps + v.ay_mps2 * v.vy_mps) / v_mps.max(0.1);
    let (s_m, inbox, lane, sec) = match v.road {
        Some(r) => (
            r.s_m,
            (r.section_id.0 == 0) as u8 as f64,
            r.lane_id.0 as f64,
            r.section_id.0 as f64,
        ),
        None => (-1.0, 0.0, -1.0, -1.0),
    };
    let entry = |p: &TrackPoint| p.road.filter(|r| r.section_id.0 != 0 && r.d_m > 0.0);
    let (mut nlane, mut gap, mut lspeed, mut narm) = (0.0, 100.0, -1.0, 0.0);
    let (mut av, mut an, mut astop) = (0.0, 0.0, 0.0);
    if let Some(me) = entry(v) {
        for p in now {
            if p.track_id == v.track_id {
                continue;
            }
            let Some(r) = entry(p) else { continue };
            if r.section_id != me.section_id {
                continue;
            }
            let sp = speed(p);
            if r.s_m < 25.0 {
                av += sp;
                an += 1.0;
                if sp < 0.5 {
                    astop += 1.0;
                }
            }
            if r.s_m < me.s_m {
                narm += 1.0;
                if r.lane_id == me.lane_id {
                    nlane += 1.0;
                    let g = me.s_m - r.s_m;
                    if g < gap {
                        gap = g;
                        lspeed = sp;
                    }
                }
            }
        }
    }
    let appr_v = if an > 0.0 { av / an } else { -1.0 };
    let ttc = (d / v_mps.max(0.3)).min(60.0);
    vec![
        d, v_mps, ax, s_m, inbox, lane, sec, nlane, gap, lspeed, narm, appr_v, astop, an, ttc,
    ]
}

/// The scene around a pair: vehicles in the box; vehicles of the other arms' entries
/// near the stop line moving (their green); vehicles between the counterpart and the
/// conflict point (closer to it than the counterpart, on the counterpart's section or in
/// the box, heading its way).
struct Around {
    in_box: usize,
    /// Their mean speed, m/s; -1 when the box is empty.
    box_v: f64,
    cross_moving: usize,
    between: usize,
    /// The least of how much closer to the conflict point they are than the
    /// counterpart, m; 100 when none is.
    min_gap: f64,
}

impl Around {
    /// With `tp` and `op` the target and the counterpart among `now`, `c` the conflict
    /// point and `od` the counterpart's distance to it.
    fn of(now: &[&TrackPoint], tp: &TrackPoint, op: &TrackPoint, c: [f64; 2], od: f64) -> Around {
        let in_box: Vec<_> = now
            .iter()
            .filter(|p| p.road.is_some_and(|r| r.section_id.0 == 0))
            .collect();
        let box_v = if in_box.is_empty() {
            -1.0
        } else {
            in_box.iter().map(|p| speed(p)).sum::<f64>() / in_box.len() as f64
        };
        let tsec = tp.road.map(|r| r.section_id);
        let osec = op.road.map(|r| r.section_id);
        let cross_moving = now
            .iter()
            .filter(|p| {
                p.road.is_some_and(|r| {
                    r.section_id.0 != 0
                        && Some(r.section_id) != tsec
                        && Some(r.section_id) != osec
                        && r.d_m > 0.0
                        && r.s_m < 15.0
                }) && speed(p) > 2.0
            })
            .count();
        let oh = [op.vx_mps, op.vy_mps];
        let mut between = 0;
        let mut min_gap = 100.0f64;
        for p in now {
            if p.track_id == op.track_id || p.track_id == tp.track_id {
                continue;
            }
            let d = to(p, c);
            let same_way = p.vx_mps * oh[0] + p.vy_mps * oh[1] > 0.0
                || p.road.is_some_and(|r| Some(r.section_id) == osec);
            let on_path = p
                .road
                .is_some_and(|r| Some(r.section_id) == osec && r.d_m > 0.0 || r.section_id.0 == 0);
            if on_path && same_way && d < od {
                between += 1;
                min_gap = min_gap.min(od - d);
            }
        }
        Around {
            in_box: in_box.len(),
            box_v,
            cross_moving,
            between,
            min_gap,
        }
    }
}
