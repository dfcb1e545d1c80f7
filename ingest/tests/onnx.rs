//! The ONNX detector path with tiny models whose outputs are known (written by
//! tests/fixtures/make_onnx_fixtures.py): every exporter layout, letterboxing, tiling with
//! NMS across tiles, the class map, and clear errors for bad model files.

use opencv::core::{self, Mat, Rect, Scalar, Size};
use opencv::imgproc;
use std::path::PathBuf;
use urbanflow::types::VehicleClass;
use urbanflow_ingest::detect::onnx::{
    AxisBox, ClassMap, Layout, OnnxConfig, OnnxDetector, OnnxError,
};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// A black image with white squares (x, y, side).
fn image(w: i32, h: i32, squares: &[(i32, i32, i32)]) -> Mat {
    let mut m =
        Mat::new_size_with_default(Size::new(w, h), core::CV_8UC3, Scalar::all(0.0)).unwrap();
    for &(x, y, s) in squares {
        imgproc::rectangle(
            &mut m,
            Rect::new(x, y, s, s),
            Scalar::all(255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
    }
    m
}

fn sorted(mut b: Vec<AxisBox>) -> Vec<(i32, i32, i32, i32)> {
    let mut v: Vec<(i32, i32, i32, i32)> = b
        .drain(..)
        .map(|b| {
            (
                b.x0.round() as i32,
                b.y0.round() as i32,
                b.x1.round() as i32,
                b.y1.round() as i32,
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn every_layout_finds_the_squares() {
    let img = image(256, 256, &[(32, 64, 32), (192, 224, 32)]);
    for (file, layout) in [
        ("yolov8.onnx", Layout::Yolov8),
        ("nmsfree.onnx", Layout::NmsFree),
        ("retinanet.onnx", Layout::Retinanet),
        ("mmdeploy.onnx", Layout::Mmdeploy),
    ] {
        let mut d = OnnxDetector::open(&fixture(file), OnnxConfig::default()).unwrap();
        assert_eq!(d.layout(), layout, "{file}: layout found from its outputs");
        assert_eq!(d.input_size(), (256, 256));
        let boxes = d.detect(&img).unwrap();
        assert!(
            boxes
                .iter()
                .all(|b| b.class == VehicleClass::Car && b.score > 0.99),
            "{file}: {boxes:?}"
        );
        assert_eq!(
            sorted(boxes),
            vec![(32, 64, 64, 96), (192, 224, 224, 256)],
            "{file}"
        );
    }
}

#[test]
fn a_named_layout_is_used_and_a_wrong_one_is_reported() {
    let cfg = OnnxConfig {
        layout: Some(Layout::Yolov8),
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("yolov8.onnx"), cfg).unwrap();
    assert_eq!(d.detect(&image(256, 256, &[(0, 0, 32)])).unwrap().len(), 1);
    let wrong = OnnxConfig {
        layout: Some(Layout::NmsFree),
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("yolov8.onnx"), wrong).unwrap();
    let err = d.detect(&image(256, 256, &[])).unwrap_err();
    assert!(matches!(err, OnnxError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("[1, N, 6]"), "{err}");
}

#[test]
fn letterboxed_frames_map_back_to_their_pixels() {
    // 512 x 384 is shrunk by 2 into 256 x 192 and padded by 32 rows above and below:
    // a 64-px square at (128, 64) lands on the model's cell (64, 64).
    let img = image(512, 384, &[(128, 64, 64), (384, 192, 64)]);
    let cfg = OnnxConfig {
        tile_above: 4.0,
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("nmsfree.onnx"), cfg).unwrap();
    assert_eq!(
        sorted(d.detect(&img).unwrap()),
        vec![(128, 64, 192, 128), (384, 192, 448, 256)]
    );
}

#[test]
fn large_frames_are_tiled_and_duplicates_merged() {
    // 640 x 448 is tiled by 256 x 256 windows at x 0/192/384 and y 0/192 (25% overlap):
    // small squares keep their size, and one in an overlap is found once.
    let squares = [(32, 32, 32), (224, 224, 32), (416, 96, 32), (576, 384, 32)];
    let img = image(640, 448, &squares);
    let mut d = OnnxDetector::open(&fixture("yolov8.onnx"), OnnxConfig::default()).unwrap();
    let found = sorted(d.detect(&img).unwrap());
    let want: Vec<(i32, i32, i32, i32)> = {
        let mut v: Vec<_> = squares
            .iter()
            .map(|&(x, y, s)| (x, y, x + s, y + s))
            .collect();
        v.sort();
        v
    };
    assert_eq!(found, want);
    // Without tiling the frame is shrunk 2.5x: 32-px squares fall below the score.
    let cfg = OnnxConfig {
        tile_above: 10.0,
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("yolov8.onnx"), cfg).unwrap();
    assert!(d.detect(&img).unwrap().len() < squares.len());
}

#[test]
fn the_class_map_and_the_score_threshold_decide_what_is_kept() {
    let img = image(256, 256, &[(32, 32, 32)]);
    // The model says class 2; a map without it keeps nothing.
    let cfg = OnnxConfig {
        classes: Some(ClassMap::parse("7=truck").unwrap()),
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("yolov8.onnx"), cfg).unwrap();
    assert!(d.detect(&img).unwrap().is_empty());
    let cfg = OnnxConfig {
        classes: Some(ClassMap::parse("2=bus").unwrap()),
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("yolov8.onnx"), cfg).unwrap();
    assert_eq!(d.detect(&img).unwrap()[0].class, VehicleClass::Bus);
    // A half-covered cell scores 0.5: kept at 0.35, dropped at 0.6.
    let half = image(256, 256, &[(32, 32, 16), (48, 32, 16)]);
    let mut d = OnnxDetector::open(&fixture("mmdeploy.onnx"), OnnxConfig::default()).unwrap();
    let b = d.detect(&half).unwrap();
    assert_eq!(b.len(), 1);
    assert!((b[0].score - 0.5).abs() < 0.01, "{}", b[0].score);
    let strict = OnnxConfig {
        score_threshold: 0.6,
        ..OnnxConfig::default()
    };
    let mut d = OnnxDetector::open(&fixture("mmdeploy.onnx"), strict).unwrap();
    assert!(d.detect(&half).unwrap().is_empty());
}

#[test]
fn bad_model_files_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.onnx");
    let err = OnnxDetector::open(&missing, OnnxConfig::default())
        .err()
        .unwrap();
    assert!(matches!(err, OnnxError::Missing(_)), "{err}");
    assert!(err.to_string().contains("does not exist"));

    let garbage = dir.path().join("garbage.onnx");
    std::fs::write(&garbage, b"this is not a protobuf at all").unwrap();
    let err = OnnxDetector::open(&garbage, OnnxConfig::default())
        .err()
        .unwrap();
    assert!(matches!(err, OnnxError::NotOnnx { .. }), "{err}");
    assert!(err.to_string().contains("is not an ONNX model"), "{err}");

    let err = OnnxDetector::open(&fixture("unknown.onnx"), OnnxConfig::default())
        .err()
        .unwrap();
    assert!(matches!(err, OnnxError::UnknownLayout { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("unknown output layout") && msg.contains("out"),
        "{msg}"
    );
}
