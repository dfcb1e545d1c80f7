//! Stabilization on synthetic recordings: accuracy against the true homographies, a
//! frame that cannot be aligned is flagged, and bad files get clear errors.

mod common;

use common::synth;
use opencv::core::{Mat, Scalar, Size};
use opencv::prelude::*;
use opencv::videoio;
use std::process::Command;
use urbanflow::truth::TruthPaths;
use urbanflow_ingest::bench::stabilize::{corner_error_px, sorted_corner_errors};
use urbanflow_ingest::stabilize::{self, Method};

#[test]
fn aligns_to_a_fraction_of_a_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "windy", 5, 3.0);
    let s = stabilize::stabilize_video(
        &TruthPaths::new(dir.path()).video(),
        Method::Klt,
        stabilize::DEFAULT_DOWNSAMPLE,
        |_, _| {},
    )
    .unwrap();
    assert_eq!(s.alignments.len(), truth.homographies.len());
    assert!(s.failed_frames.is_empty(), "{:?}", s.failed_frames);
    let (w, h) = (truth.meta.width as f64, truth.meta.height as f64);
    let errs = sorted_corner_errors(&s, &truth);
    let (median, worst) = (errs[errs.len() / 2], errs[errs.len() - 1]);
    assert!(
        median < 0.3 && worst < 1.0,
        "corner error median {median:.3} px, worst {worst:.3} px"
    );
    // Without alignment the error would be large: the test can tell.
    let identity = urbanflow::geometry::Homography::identity();
    let raw = corner_error_px(
        &identity,
        &truth.homographies.last().unwrap().frame_from_ref(),
        w,
        h,
    );
    assert!(raw > 5.0, "the drone hardly moved ({raw:.1} px)");
}

#[test]
fn a_black_frame_is_flagged_not_passed_on() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 2, 1.0);
    let src = TruthPaths::new(dir.path()).video();
    let dst = dir.path().join("with_black.mp4");
    let mut cap = videoio::VideoCapture::from_file(&src, videoio::CAP_FFMPEG).unwrap();
    let fourcc = videoio::VideoWriter::fourcc('m', 'p', '4', 'v').unwrap();
    let mut w = videoio::VideoWriter::new(&dst, fourcc, 25.0, Size::new(1920, 1080), true).unwrap();
    let mut i = 0;
    loop {
        let mut f = Mat::default();
        if !cap.read(&mut f).unwrap() || f.empty() {
            break;
        }
        if i == 12 {
            f = Mat::new_rows_cols_with_default(
                1080,
                1920,
                opencv::core::CV_8UC3,
                Scalar::all(0.0),
            )
            .unwrap();
        }
        w.write(&f).unwrap();
        i += 1;
    }
    w.release().unwrap();
    let s = stabilize::stabilize_video(&dst, Method::Klt, 2, |_, _| {}).unwrap();
    assert_eq!(s.failed_frames, vec![12]);
    assert!(!s.alignments[12].ok && s.alignments[13].ok && s.alignments[11].ok);
    let out = dir.path().join("h.csv");
    stabilize::write_csv(&out, &s).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let row12 = text.lines().nth(13).unwrap();
    assert!(row12.starts_with("12,") && row12.ends_with(",0"), "{row12}");
}

#[test]
fn bad_files_get_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 1, 1.0);
    let video = TruthPaths::new(dir.path()).video();
    let bytes = std::fs::read(&video).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.mp4", vec![], "empty"),
        (
            "text.mp4",
            b"not a video at all\n".repeat(500),
            "not a readable video",
        ),
        ("truncated.mp4", bytes[..bytes.len() / 3].to_vec(), "video"),
    ];
    for (name, content, expect) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, &content).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
            .args(["stabilize"])
            .arg(&p)
            .arg("--out")
            .arg(dir.path().join("out.csv"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: should fail");
        assert!(err.contains(name) && err.contains(expect), "{name}: {err}");
        assert!(
            !dir.path().join("out.csv").exists(),
            "{name}: no output for a bad file"
        );
        assert_eq!(
            std::fs::read(&p).unwrap(),
            content,
            "{name}: the input is left as it was"
        );
    }
    let out = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .args(["stabilize", "/nonexistent/v.mp4", "--out", "/tmp/never.csv"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("does not exist"));
}

#[test]
fn every_method_runs_and_roughly_aligns() {
    // The paper's family are baselines for the table; they must run and land near the
    // truth, the default must be the most accurate.
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "tee", 4, 1.0);
    let video = TruthPaths::new(dir.path()).video();
    let mut medians = Vec::new();
    for method in [
        Method::Klt,
        Method::OrbEcc,
        Method::SiftEcc,
        Method::AkazeEcc,
        Method::Ecc,
        Method::Orb,
        Method::Sift,
    ] {
        let ds = if method == Method::Klt {
            stabilize::DEFAULT_DOWNSAMPLE
        } else {
            4
        };
        let s = stabilize::stabilize_video(&video, method, ds, |_, _| {}).unwrap();
        assert!(
            s.failed_frames.is_empty(),
            "{}: failed {:?}",
            method.name(),
            s.failed_frames
        );
        let errs = sorted_corner_errors(&s, &truth);
        let median = errs[errs.len() / 2];
        assert!(
            median < 3.0,
            "{}: median corner error {median:.2} px",
            method.name()
        );
        medians.push((method.name(), median));
    }
    let best = medians.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    assert_eq!(best.0, "klt", "{medians:?}");
}

#[test]
fn a_sudden_jump_is_found_again() {
    // From frame 12 on the image is shifted by (90, -70) px, far beyond LK's reach from
    // the previous frame's homography: the ORB matcher in reserve must find it.
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "tee", 6, 1.0);
    let src = TruthPaths::new(dir.path()).video();
    let dst = dir.path().join("jump.mp4");
    let mut cap = videoio::VideoCapture::from_file(&src, videoio::CAP_FFMPEG).unwrap();
    let fourcc = videoio::VideoWriter::fourcc('m', 'p', '4', 'v').unwrap();
    let mut w = videoio::VideoWriter::new(&dst, fourcc, 25.0, Size::new(1920, 1080), true).unwrap();
    let shift = urbanflow::geometry::Homography::translation(90.0, -70.0);
    let shift_m = urbanflow_ingest::cvmat::mat_from_homography(&shift).unwrap();
    let mut i = 0;
    loop {
        let mut f = Mat::default();
        if !cap.read(&mut f).unwrap() || f.empty() {
            break;
        }
        if i >= 12 {
            let mut moved = Mat::default();
            opencv::imgproc::warp_perspective(
                &f,
                &mut moved,
                &shift_m,
                Size::new(1920, 1080),
                opencv::imgproc::INTER_LINEAR,
                opencv::core::BORDER_REPLICATE,
                Scalar::all(0.0),
            )
            .unwrap();
            f = moved;
        }
        w.write(&f).unwrap();
        i += 1;
    }
    w.release().unwrap();
    let s = stabilize::stabilize_video(&dst, Method::Klt, stabilize::DEFAULT_DOWNSAMPLE, |_, _| {})
        .unwrap();
    assert!(
        s.failed_frames.is_empty(),
        "lost frames {:?}",
        s.failed_frames
    );
    for (k, (a, t)) in s.alignments.iter().zip(&truth.homographies).enumerate() {
        let expected = if k >= 12 {
            shift.compose(&t.frame_from_ref())
        } else {
            t.frame_from_ref()
        };
        let e = corner_error_px(&a.frame_from_ref, &expected, 1920.0, 1080.0);
        // Twice-compressed video: a looser bound than the clean tests; a lost lock is ~110 px off.
        assert!(e < 2.0, "frame {k}: {e:.2} px off");
    }
}
