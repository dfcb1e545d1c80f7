//! Tracking end to end: `bench track` from the video of a synthetic recording, and the
//! tracker alone on noisy truth boxes, with the documented report keys and the
//! MOTChallenge files.

mod common;

use common::synth;
use urbanflow_ingest::bench::track::{self, TrackSource};
use urbanflow_ingest::detect::DetectOptions;

#[test]
fn tracks_from_the_video_follow_the_moving_vehicles() {
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "four_way", 7, 8.0);
    let opts = DetectOptions::new(truth.meta.m_per_px);
    let (report, tracked, _) = track::run(
        dir.path(),
        TrackSource::Video(&opts),
        &Default::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    let text = track::format_table(&report);
    // In a clip this short the vehicles waiting throughout are background to the
    // classical detector (documented), so about a third of the truth is never tracked;
    // the floors catch a tracker or smoother that breaks, the full figures are the
    // 30 s bench's.
    assert!(report.mot.mota >= 0.4 && report.mot.idf1 >= 0.5, "{text}");
    assert!(report.mot.mostly_tracked >= 0.5, "{text}");
    assert!(report.mot.pos_rmse_m < 0.6, "{text}");
    assert!(
        report.mot.jerk_smoothed_mps3 < 0.01 * report.mot.jerk_raw_mps3,
        "{text}"
    );
    // Points are per frame from each track's first to last frame, flagged where filled.
    for t in &tracked.tracks {
        let n = tracked
            .points
            .iter()
            .filter(|p| p.track_id == t.track_id)
            .count();
        assert_eq!(n as u32, t.last_frame - t.first_frame + 1);
    }
}

#[test]
fn the_tracker_only_bench_reports_the_documented_keys_and_files() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 3, 10.0);
    let save = dir.path().join("mot");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .args(["bench", "track", "--tracker-only", "--json", "--truth"])
        .arg(dir.path())
        .arg("--save")
        .arg(&save)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "mota",
        "idf1",
        "id_switches",
        "fragmentations",
        "mostly_tracked",
        "pos_rmse_m",
        "speed_rmse_mps",
        "heading_rmse_deg",
    ] {
        assert!(json.get(key).is_some(), "missing {key}: {json}");
    }
    assert_eq!(json["mode"], "tracker-only");
    assert!(json["mota"].as_f64().unwrap() >= 0.95, "{json}");
    assert!(json["idf1"].as_f64().unwrap() >= 0.95, "{json}");
    assert!(json["pos_rmse_m"].as_f64().unwrap() < 0.15, "{json}");
    for f in ["tracks.txt", "gt.txt"] {
        let text = std::fs::read_to_string(save.join(f)).unwrap();
        let first = text.lines().next().expect("a line");
        assert_eq!(first.split(',').count(), 10, "{f}: {first}");
    }
    assert!(save.join("points.csv").is_file() && save.join("tracks.csv").is_file());
    // Detections and the tracker alone are exclusive.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .args([
            "bench",
            "track",
            "--tracker-only",
            "--detections",
            "x.csv",
            "--truth",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
}
