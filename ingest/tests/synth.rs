//! The synthetic drone world, end to end: the video plays, the ground truth matches the
//! pixels (vehicles are where the truth says, the homographies relate the frames), the
//! output is deterministic, and the acceptance recording has the traffic it promises.

use opencv::core::{self, Mat, Point2f, Scalar, Size, Vector};
use opencv::prelude::*;
use opencv::{calib3d, features2d, imgcodecs, imgproc, videoio};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use urbanflow::geometry::{Homography, Vec2};
use urbanflow::truth::{Truth, TruthPaths};
use urbanflow_ingest::synth::{Codec, Scenario, SynthConfig, synthesize};

fn config(scenario: &str, seed: u64, seconds: f64, out: &Path) -> SynthConfig {
    SynthConfig {
        scenario: Scenario::by_name(scenario).unwrap(),
        seed,
        seconds,
        out_dir: out.to_path_buf(),
        codec: Codec::Mp4v,
        clean: false,
        truth_only: false,
    }
}

/// The acceptance recording of issue 2: four_way, seed 7, 20 s. Made once per test run.
fn acceptance() -> &'static (tempfile::TempDir, Truth) {
    static CELL: OnceLock<(tempfile::TempDir, Truth)> = OnceLock::new();
    CELL.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let report = synthesize(&config("four_way", 7, 20.0, dir.path()), |_, _| {}).unwrap();
        (dir, report.truth)
    })
}

fn decode_all(path: &Path) -> Vec<Mat> {
    let mut cap = videoio::VideoCapture::from_file(path, videoio::CAP_FFMPEG).unwrap();
    assert!(cap.is_opened().unwrap(), "cannot open {}", path.display());
    let mut frames = Vec::new();
    loop {
        let mut f = Mat::default();
        if !cap.read(&mut f).unwrap() || f.empty() {
            break;
        }
        frames.push(f);
    }
    frames
}

fn read_frame(path: &Path, index: u32) -> Mat {
    let mut cap = videoio::VideoCapture::from_file(path, videoio::CAP_FFMPEG).unwrap();
    let mut f = Mat::default();
    for _ in 0..=index {
        assert!(cap.read(&mut f).unwrap(), "video ends before frame {index}");
    }
    f
}

fn warp(img: &Mat, h: &Homography, size: Size) -> Mat {
    let hm = urbanflow_ingest::cvmat::mat_from_homography(h).unwrap();
    let mut out = Mat::default();
    imgproc::warp_perspective(
        img,
        &mut out,
        &hm,
        size,
        imgproc::INTER_LINEAR,
        core::BORDER_REPLICATE,
        Scalar::all(0.0),
    )
    .unwrap();
    out
}

/// Mean absolute difference of two BGR images over a 5x5 patch at `p` (all channels).
fn patch_diff(a: &Mat, b: &Mat, p: Vec2) -> Option<f64> {
    let (x, y) = (p.x.round() as i32, p.y.round() as i32);
    if x < 3 || y < 3 || x >= a.cols() - 3 || y >= a.rows() - 3 {
        return None;
    }
    let mut sum = 0.0;
    for dy in -2..=2 {
        for dx in -2..=2 {
            let pa = a.at_2d::<core::Vec3b>(y + dy, x + dx).unwrap();
            let pb = b.at_2d::<core::Vec3b>(y + dy, x + dx).unwrap();
            for c in 0..3 {
                sum += (pa[c] as f64 - pb[c] as f64).abs();
            }
        }
    }
    Some(sum / 75.0)
}

#[test]
fn acceptance_recording_has_the_promised_traffic() {
    let (dir, truth) = acceptance();
    let s = truth.summary();
    assert_eq!(s.n_frames, 600);
    assert!(s.vehicles >= 30, "{s:?}");
    for m in ["GS", "TL", "TR"] {
        assert!(
            s.maneuvers.get(m).copied().unwrap_or(0) > 0,
            "no {m}: {s:?}"
        );
    }
    let gs_tl = s.pairs.get("GS-TL").cloned().unwrap_or_default();
    assert!(gs_tl.total >= 3, "{s:?}");
    assert!(
        gs_tl.first_is_a > 0 && gs_tl.first_is_b > 0,
        "both outcomes: {s:?}"
    );
    assert!(s.max_stopped_s >= 10.0, "someone waits at red: {s:?}");
    assert!(s.classes.len() >= 3, "several vehicle classes: {s:?}");
    // The layout is rotated away from the image axes.
    assert!(
        truth
            .meta
            .arms
            .iter()
            .all(|a| (a.heading_deg % 90.0).abs() > 5.0)
    );
    // Read back from disk, the truth is the same and self-consistent.
    assert_eq!(&Truth::read(dir.path()).unwrap(), truth);
}

#[test]
fn the_video_plays_back_whole() {
    let (dir, truth) = acceptance();
    let frames = decode_all(&TruthPaths::new(dir.path()).video());
    assert_eq!(frames.len() as u32, truth.meta.n_frames);
    assert_eq!((frames[0].cols(), frames[0].rows()), (1920, 1080));
}

#[test]
fn vehicles_are_drawn_where_the_truth_says() {
    let (dir, truth) = acceptance();
    let paths = TruthPaths::new(dir.path());
    let background =
        imgcodecs::imread(dir.path().join("background.png"), imgcodecs::IMREAD_COLOR).unwrap();
    let size = Size::new(truth.meta.width as i32, truth.meta.height as i32);
    for frame in [0u32, 300, 599] {
        let h = truth.homographies[frame as usize].frame_from_ref();
        let img = read_frame(&paths.video(), frame);
        let empty = warp(&background, &h, size);
        let rows: Vec<_> = truth
            .tracks
            .iter()
            .filter(|r| r.frame == frame && r.visible == 1)
            .collect();
        assert!(
            rows.len() >= 15,
            "frame {frame}: {} visible vehicles",
            rows.len()
        );
        let on_vehicle: Vec<f64> = rows
            .iter()
            .filter_map(|r| {
                patch_diff(
                    &img,
                    &empty,
                    h.apply(Vec2::new(r.x_ref_px, r.y_ref_px)).unwrap(),
                )
            })
            .collect();
        let hits = on_vehicle.iter().filter(|d| **d > 15.0).count();
        assert!(
            hits as f64 >= 0.9 * on_vehicle.len() as f64,
            "frame {frame}: only {hits} of {} centres on a vehicle: {on_vehicle:?}",
            on_vehicle.len()
        );

        // Away from every vehicle the frame is the background (noise and compression aside).
        let world = truth.meta.world();
        let all: Vec<Vec2> = truth
            .tracks
            .iter()
            .filter(|r| r.frame == frame)
            .map(|r| Vec2::new(r.x_m, r.y_m))
            .collect();
        let mut off = Vec::new();
        for k in 0..400 {
            let p = Vec2::new((k % 20) as f64 * 9.0 - 85.0, (k / 20) as f64 * 5.0 - 50.0);
            if all.iter().any(|q| (q - p).norm() <= 9.0) {
                continue;
            }
            if let Some(d) = patch_diff(&img, &empty, h.apply(world.ref_from_world(p)).unwrap()) {
                off.push(d);
            }
        }
        off.sort_by(f64::total_cmp);
        let median = off[off.len() / 2];
        assert!(
            median < 8.0,
            "frame {frame}: background differs by {median} away from vehicles"
        );
    }
}

#[test]
fn homographies_relate_the_reference_to_each_frame() {
    // An independent estimate (ORB features + RANSAC) from the pixels must agree with
    // the ground-truth homography: this pins its direction and its values.
    let (dir, truth) = acceptance();
    let paths = TruthPaths::new(dir.path());
    let reference = imgcodecs::imread(paths.reference_png(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
    let color = read_frame(&paths.video(), 599);
    let mut frame = Mat::default();
    imgproc::cvt_color(&color, &mut frame, imgproc::COLOR_BGR2GRAY, 0).unwrap();
    let mut orb = features2d::ORB::create(
        6000,
        1.2,
        8,
        31,
        0,
        2,
        features2d::ORB_ScoreType::HARRIS_SCORE,
        31,
        12,
    )
    .unwrap();
    let (mut k1, mut k2) = (Vector::new(), Vector::new());
    let (mut d1, mut d2) = (Mat::default(), Mat::default());
    orb.detect_and_compute(&reference, &core::no_array(), &mut k1, &mut d1, false)
        .unwrap();
    orb.detect_and_compute(&frame, &core::no_array(), &mut k2, &mut d2, false)
        .unwrap();
    let matcher = features2d::BFMatcher::new(core::NORM_HAMMING, true).unwrap();
    let mut matches = Vector::new();
    matcher
        .train_match(&d1, &d2, &mut matches, &core::no_array())
        .unwrap();
    let src: Vector<Point2f> = matches
        .iter()
        .map(|m| k1.get(m.query_idx as usize).unwrap().pt())
        .collect();
    let dst: Vector<Point2f> = matches
        .iter()
        .map(|m| k2.get(m.train_idx as usize).unwrap().pt())
        .collect();
    assert!(src.len() > 200, "{} matches", src.len());
    let mut mask = Mat::default();
    let est = calib3d::find_homography(&src, &dst, &mut mask, calib3d::RANSAC, 2.0).unwrap();
    let e = |r: i32, c: i32| *est.at_2d::<f64>(r, c).unwrap();
    let est = Homography::from_row_major([
        e(0, 0),
        e(0, 1),
        e(0, 2),
        e(1, 0),
        e(1, 1),
        e(1, 2),
        e(2, 0),
        e(2, 1),
        e(2, 2),
    ]);
    let gt = truth.homographies[599].frame_from_ref();
    let (w, h) = (truth.meta.width as f64, truth.meta.height as f64);
    let corners = [
        Vec2::new(100.0, 100.0),
        Vec2::new(w - 100.0, 100.0),
        Vec2::new(w - 100.0, h - 100.0),
        Vec2::new(100.0, h - 100.0),
    ];
    let mut err = 0.0;
    let mut motion: f64 = 0.0;
    for c in corners {
        let (a, b) = (est.apply(c).unwrap(), gt.apply(c).unwrap());
        err += (a - b).norm() / 4.0;
        motion = motion.max((b - c).norm());
    }
    assert!(
        motion > 5.0,
        "the drone should have moved by frame 599 ({motion} px)"
    );
    assert!(
        err < 1.5,
        "feature homography and ground truth differ by {err} px at the corners"
    );
}

#[test]
fn output_is_deterministic_for_a_scenario_and_seed() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    for (dir, seed) in [(&a, 3), (&b, 3), (&c, 4)] {
        synthesize(&config("tee", seed, 1.0, dir.path()), |_, _| {}).unwrap();
    }
    let files = |d: &Path| -> Vec<(PathBuf, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(d.join("gt"))
            .unwrap()
            .map(|e| {
                let p = e.unwrap().path();
                (p.file_name().unwrap().into(), std::fs::read(&p).unwrap())
            })
            .collect();
        v.sort();
        v
    };
    assert_eq!(files(a.path()), files(b.path()));
    assert_ne!(
        files(a.path()),
        files(c.path()),
        "another seed, another world"
    );
    let (fa, fb) = (
        decode_all(&a.path().join("video.mp4")),
        decode_all(&b.path().join("video.mp4")),
    );
    assert_eq!(fa.len(), 25);
    for (x, y) in fa.iter().zip(&fb) {
        let mut d = Mat::default();
        core::absdiff(x, y, &mut d).unwrap();
        assert_eq!(
            core::sum_elems(&d).unwrap()[0],
            0.0,
            "decoded frames differ"
        );
    }
}

fn ingest_bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
}
use std::process::Command;

#[test]
fn the_cli_writes_a_recording_and_says_what_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let out = ingest_bin()
        .args([
            "synth",
            "--scenario",
            "tee",
            "--seed",
            "2",
            "--seconds",
            "1",
            "--json",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["summary"]["n_frames"], 25);
    assert!(v["render_fps"].as_f64().unwrap() > 0.0);
    assert!(dir.path().join("video.mp4").is_file() && dir.path().join("gt/tracks.csv").is_file());
    assert!(
        !dir.path().join("video.tmp.mp4").exists(),
        "no temporary file left behind"
    );
}

#[test]
fn bad_arguments_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = ingest_bin()
        .args(["synth", "--scenario", "roundabout", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown scenario") && err.contains("four_way"),
        "{err}"
    );

    let out = ingest_bin()
        .args(["synth", "--seconds", "0", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--seconds"));

    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, b"x").unwrap();
    let out = ingest_bin()
        .args(["synth", "--seconds", "1", "--out"])
        .arg(blocker.join("sub"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("a-file"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
