//! Detection end to end on a synthetic recording: the classical detector finds the moving
//! vehicles with tight oriented boxes (the same ones with and without its half-resolution
//! search), its report has the documented keys, detections
//! round-trip through their CSV, and the training-set export labels what the truth holds.

mod common;

use common::synth;
use std::path::Path;
use urbanflow::truth::TruthPaths;
use urbanflow_ingest::bench::detect as bench;
use urbanflow_ingest::detect::{self, DetectOptions};

#[test]
fn classical_detector_finds_moving_vehicles_with_tight_boxes() {
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "four_way", 7, 8.0);
    let opts = DetectOptions::new(truth.meta.m_per_px);
    let run = detect::detect_video(
        &TruthPaths::new(dir.path()).video(),
        &opts,
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(run.stabilization.alignments.len(), truth.homographies.len());
    let report = bench::score(&truth, &run, "classical");
    // Waiting vehicles that never move in a clip this short are part of its background
    // (documented); the moving ones must be found.
    assert!(
        report.recall_moving >= 0.75,
        "{}",
        bench::format_table(&report)
    );
    assert!(report.precision >= 0.7, "{}", bench::format_table(&report));
    assert!(report.mean_iou >= 0.75, "{}", bench::format_table(&report));
    let json = serde_json::to_value(&report).unwrap();
    for key in [
        "precision",
        "recall",
        "recall_stopped",
        "mean_iou",
        "fps",
        "per_class",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert!(json["per_class"].get("car").is_some());
    // The CSV form keeps every field.
    let mut buf = Vec::new();
    urbanflow::detection::write_csv(&mut buf, &run.detections).unwrap();
    assert_eq!(
        urbanflow::detection::read_csv(&buf[..]).unwrap(),
        run.detections
    );
    assert!(
        run.detections
            .iter()
            .all(|d| !d.axis_aligned && d.length_px >= d.width_px)
    );
    // Searching each frame at half resolution first changes no detection.
    let mut whole = opts.clone();
    whole.classical.coarse_search = false;
    let baseline = detect::detect_video(
        &TruthPaths::new(dir.path()).video(),
        &whole,
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(baseline.detections, run.detections);
}

#[test]
fn training_export_labels_the_visible_vehicles() {
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "tee", 3, 2.0);
    let out = dir.path().join("train");
    let s = detect::export::export_from_truth(dir.path(), &out, 10).unwrap();
    let n = truth.meta.n_frames as usize;
    assert_eq!(s.train_images + s.val_images, n.div_ceil(10));
    assert!(s.val_images >= 1 && s.train_images > s.val_images);
    let visible0 = truth
        .tracks
        .iter()
        .filter(|r| r.frame == 0 && r.visible == 1)
        .count();
    let labels = std::fs::read_to_string(out.join("train/labels/frame_000000.txt")).unwrap();
    assert_eq!(labels.lines().count(), visible0);
    for l in labels.lines() {
        let v: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v.len(), 5);
        assert!(
            v[0] < 4.0 && v[1..].iter().all(|x| (0.0..=1.0).contains(x)),
            "{l}"
        );
    }
    assert!(out.join("train/images/frame_000000.jpg").is_file());
    let yaml = std::fs::read_to_string(out.join("data.yaml")).unwrap();
    assert!(yaml.contains("0: car") && yaml.contains("3: bus"));
}

#[test]
fn the_detect_command_writes_detections_and_names_bad_models() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 4, 2.0);
    let video = TruthPaths::new(dir.path()).video();
    let fixture = |n: &str| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(n)
    };
    let out = dir.path().join("onnx/det.csv");
    let detect = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
            .args([
                "detect",
                video.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let model = fixture("yolov8.onnx");
    let run = detect(&["--m-per-px", "0.1", "--detector", model.to_str().unwrap()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let dets = urbanflow::detection::read_csv(std::fs::File::open(&out).unwrap()).unwrap();
    assert!(dets.iter().all(|d| d.axis_aligned));
    for f in ["background.png", "road_mask.png"] {
        assert!(dir.path().join("onnx").join(f).is_file(), "{f}");
    }
    // A model that is not one fails at once, naming the file and the problem.
    let bad = dir.path().join("bad.onnx");
    std::fs::write(&bad, b"not a model").unwrap();
    let run = detect(&["--m-per-px", "0.1", "--detector", bad.to_str().unwrap()]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("bad.onnx") && err.contains("not an ONNX model"),
        "{err}"
    );
    let run = detect(&["--m-per-px", "-1"]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("--m-per-px"));
}
