//! A track's points as the API answers them: columns, one JSON array per field
//! (`{"n_points": N, "frame": [..], "x_m": [..], ..}`), which is what plotting and data
//! frames want (`pandas.DataFrame(points)`) and a third of the bytes of one object per
//! point.
//!
//! The numbers are rounded to what the trajectories resolve: metres, metres per second
//! and metres per second squared to 3 decimals (mm), headings to 4 decimals of a radian
//! (0.006°). The store and the exports keep full precision. Road coordinates are `null`
//! off the road, and a non-finite number is `null` as serde_json writes it.

use serde::Serialize;
use urbanflow::dataset::TrackPoint;

/// Writes one point's value of a column.
type Writer = fn(&mut Vec<u8>, &TrackPoint);

fn mm(x: f64) -> f64 {
    rounded(x, 1e3)
}

/// The columns in their order in the answer, with their units in their names.
const COLUMNS: [(&str, Writer); 13] = [
    ("frame", |o, p| push(o, p.frame)),
    ("x_m", |o, p| push(o, mm(p.x_m))),
    ("y_m", |o, p| push(o, mm(p.y_m))),
    ("vx_mps", |o, p| push(o, mm(p.vx_mps))),
    ("vy_mps", |o, p| push(o, mm(p.vy_mps))),
    ("ax_mps2", |o, p| push(o, mm(p.ax_mps2))),
    ("ay_mps2", |o, p| push(o, mm(p.ay_mps2))),
    ("heading_rad", |o, p| push(o, rounded(p.heading_rad, 1e4))),
    ("section_id", |o, p| push(o, p.road.map(|r| r.section_id.0))),
    ("lane_id", |o, p| push(o, p.road.map(|r| r.lane_id.0))),
    ("s_m", |o, p| push(o, p.road.map(|r| mm(r.s_m)))),
    ("d_m", |o, p| push(o, p.road.map(|r| mm(r.d_m)))),
    ("interpolated", |o, p| push(o, p.interpolated)),
];

/// The names of the columns, in their order in the answer.
pub const POINT_COLUMNS: [&str; 13] = {
    let mut names = [""; 13];
    let mut i = 0;
    while i < COLUMNS.len() {
        names[i] = COLUMNS[i].0;
        i += 1;
    }
    names
};

/// `x` rounded to `1 / scale` (a finite number stays one; beyond 1e15 nothing is left
/// to round).
fn rounded(x: f64, scale: f64) -> f64 {
    if x.abs() < 1e15 {
        (x * scale).round() / scale
    } else {
        x
    }
}

fn push<T: Serialize>(out: &mut Vec<u8>, v: T) {
    // Writing a number or a bool into a Vec cannot fail.
    serde_json::to_writer(&mut *out, &v).expect("a JSON scalar");
}

/// Appends `points` (one track's, in frame order) as the columns object.
pub fn write_point_columns(out: &mut Vec<u8>, points: &[TrackPoint]) {
    out.reserve(points.len() * 96 + 256);
    out.extend_from_slice(b"{\"n_points\":");
    push(out, points.len());
    for (name, write) in COLUMNS {
        out.extend_from_slice(b",\"");
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(b"\":[");
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                out.push(b',');
            }
            write(out, p);
        }
        out.push(b']');
    }
    out.push(b'}');
}

#[cfg(test)]
mod tests {
    use super::*;
    use urbanflow::dataset::RoadPosition;
    use urbanflow::types::{LaneId, SectionId, TrackId};

    fn point(frame: u32) -> TrackPoint {
        TrackPoint {
            track_id: TrackId(1),
            frame,
            x_m: frame as f64,
            y_m: -2.0,
            vx_mps: 10.0,
            vy_mps: 0.0,
            ax_mps2: 0.1,
            ay_mps2: 0.0,
            heading_rad: 0.0,
            road: Some(RoadPosition {
                section_id: SectionId(1),
                lane_id: LaneId(2),
                s_m: -30.0,
                d_m: -5.25,
            }),
            interpolated: frame == 1,
        }
    }

    fn columns(points: &[TrackPoint]) -> serde_json::Value {
        let mut out = Vec::new();
        write_point_columns(&mut out, points);
        serde_json::from_slice(&out).expect("the columns are valid JSON")
    }

    #[test]
    fn columns_hold_the_points_rounded() {
        let mut p = vec![point(0), point(1), point(2)];
        p[0].x_m = 57.50673404273393;
        p[0].vy_mps = -0.0004999;
        p[1].heading_rad = 1.23456789;
        p[1].ay_mps2 = f64::INFINITY;
        p[2].y_m = 1.0e20;
        p[2].ax_mps2 = 0.1 + 0.2;
        p[2].road = None;
        let got = columns(&p);
        let keys: Vec<&String> = got.as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), POINT_COLUMNS.len() + 1);
        assert_eq!(got["n_points"], 3);
        assert_eq!(got["frame"], serde_json::json!([0, 1, 2]));
        assert_eq!(got["x_m"], serde_json::json!([57.507, 1.0, 2.0]));
        assert_eq!(got["y_m"], serde_json::json!([-2.0, -2.0, 1.0e20]));
        assert_eq!(got["vy_mps"][0].as_f64(), Some(0.0));
        assert_eq!(got["heading_rad"][1], serde_json::json!(1.2346));
        assert_eq!(got["ay_mps2"][1], serde_json::Value::Null);
        assert_eq!(got["ax_mps2"][2], serde_json::json!(0.3));
        assert_eq!(got["section_id"], serde_json::json!([1, 1, null]));
        assert_eq!(got["lane_id"], serde_json::json!([2, 2, null]));
        assert_eq!(got["s_m"], serde_json::json!([-30.0, -30.0, null]));
        assert_eq!(got["d_m"], serde_json::json!([-5.25, -5.25, null]));
        assert_eq!(got["interpolated"], serde_json::json!([false, true, false]));
        // The text itself is short: no digits past the millimetre.
        let mut out = Vec::new();
        write_point_columns(&mut out, &p);
        let text = String::from_utf8(out).unwrap();
        assert!(text.contains("\"x_m\":[57.507,1.0,2.0]"), "{text}");
    }

    #[test]
    fn no_points_are_empty_columns() {
        let got = columns(&[]);
        assert_eq!(got["n_points"], 0);
        for name in POINT_COLUMNS {
            assert_eq!(got[name], serde_json::json!([]), "{name}");
        }
    }
}
