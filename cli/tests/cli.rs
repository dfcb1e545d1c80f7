//! The `urbanflow` offline tool on real files: database maintenance and ground-truth
//! summaries, with clear errors for missing or corrupt inputs.

use std::ffi::OsStr;
use std::process::{Command, Output};

/// Runs `urbanflow` with `args`.
fn urbanflow<I: AsRef<OsStr>>(args: impl IntoIterator<Item = I>) -> Output {
    Command::new(env!("CARGO_BIN_EXE_urbanflow"))
        .args(args)
        .output()
        .unwrap()
}

/// Its standard output, asserting it succeeded.
fn succeeds(out: Output) -> Vec<u8> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Its standard error, asserting it failed.
fn fails(out: Output) -> String {
    assert!(!out.status.success());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn migrate_then_info() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("sub/u.db");
    let db = db.as_os_str();
    let stdout = succeeds(urbanflow([
        OsStr::new("db"),
        "migrate".as_ref(),
        "--db".as_ref(),
        db,
    ]));
    assert!(String::from_utf8_lossy(&stdout).contains("schema version 3"));
    let stdout = succeeds(urbanflow([
        OsStr::new("db"),
        "info".as_ref(),
        "--json".as_ref(),
        "--db".as_ref(),
        db,
    ]));
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(v["schema_version"], 3);
    assert_eq!(v["recordings"].as_array().unwrap().len(), 0);
}

#[test]
fn missing_and_corrupt_databases_are_named_in_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("absent.db");
    let err = fails(urbanflow([
        OsStr::new("db"),
        "info".as_ref(),
        "--db".as_ref(),
        missing.as_os_str(),
    ]));
    assert!(
        err.contains("absent.db") && err.contains("does not exist"),
        "{err}"
    );
    assert!(!missing.exists());

    let corrupt = dir.path().join("junk.db");
    std::fs::write(
        &corrupt,
        b"this is not a database, just some text padded out ".repeat(200),
    )
    .unwrap();
    for cmd in ["info", "migrate"] {
        let err = fails(urbanflow([
            OsStr::new("db"),
            cmd.as_ref(),
            "--db".as_ref(),
            corrupt.as_os_str(),
        ]));
        assert!(
            err.contains("junk.db") && err.contains("not a readable UrbanFlow database"),
            "{cmd}: {err}"
        );
    }
    // The corrupt file is left as it was: nothing is lost.
    assert!(
        std::fs::read(&corrupt)
            .unwrap()
            .starts_with(b"this is not a database")
    );
}

#[test]
fn truth_summary_reports_a_bad_folder_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let err = fails(urbanflow([
        OsStr::new("truth"),
        "summary".as_ref(),
        dir.path().as_os_str(),
    ]));
    assert!(err.contains("meta.json"), "{err}");
}

/// A database with one short recording: two cars side by side for 25 frames.
fn database_with_a_recording(dir: &std::path::Path) -> std::path::PathBuf {
    use urbanflow::dataset::*;
    use urbanflow::types::*;
    let db = dir.join("u.db");
    let track = |id| Track {
        track_id: TrackId(id),
        class: VehicleClass::Car,
        length_m: 4.0,
        width_m: 2.0,
        first_frame: 0,
        last_frame: 24,
        maneuver: Some(Maneuver::GoingStraight),
        entry_section: Some(SectionId(1)),
        exit_section: Some(SectionId(3)),
    };
    let mut points = Vec::new();
    for id in [1, 2] {
        for f in 0..25 {
            points.push(TrackPoint {
                track_id: TrackId(id),
                frame: f,
                x_m: f64::from(f) * 0.4,
                y_m: 3.5 * id as f64,
                vx_mps: 10.0,
                vy_mps: 0.0,
                ax_mps2: 0.0,
                ay_mps2: 0.0,
                heading_rad: 0.0,
                road: None,
                interpolated: false,
            });
        }
    }
    let rec = Recording {
        meta: RecordingMeta {
            site: "cli".into(),
            name: "cli".into(),
            video_path: "/v.mp4".into(),
            video_sha256: "ab".into(),
            fps: 25.0,
            width_px: 640,
            height_px: 480,
            n_frames: 25,
            m_per_px: 0.1,
            center_ref_px: [320.0, 240.0],
            start_time_ms: None,
            tool_version: "test".into(),
            config: serde_json::json!({}),
        },
        tracks: vec![track(1), track(2)],
        points,
        pairs: vec![],
    };
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let store = urbanflow::store::Store::open(&db).await.unwrap();
        store.write_recording(&rec).await.unwrap();
        store.close().await;
    });
    db
}

#[test]
fn export_writes_the_format_files_or_says_what_is_missing() {
    let dir = tempfile::tempdir().unwrap();
    let db = database_with_a_recording(dir.path());
    let out = dir.path().join("highd");
    let export = |format: &str, out: &std::path::Path, extra: &[&str]| {
        let mut args: Vec<std::ffi::OsString> = vec![
            "export".into(),
            "--format".into(),
            format.into(),
            "--db".into(),
            db.clone().into(),
            "--data-dir".into(),
            dir.path().join("data").into(),
            "--out".into(),
            out.into(),
        ];
        args.extend(extra.iter().map(Into::into));
        urbanflow(args)
    };
    let stdout = String::from_utf8(succeeds(export("highd", &out, &[]))).unwrap();
    assert!(stdout.contains("01_tracks.csv"), "{stdout}");
    let tracks = std::fs::read_to_string(out.join("01_tracks.csv")).unwrap();
    assert_eq!(tracks.lines().count(), 1 + 50);
    assert!(out.join("01_tracksMeta.csv").is_file());
    assert!(out.join("01_recordingMeta.csv").is_file());

    let ngsim = dir.path().join("ngsim");
    succeeds(export("ngsim", &ngsim, &["--recording", "1"]));
    let rows = std::fs::read_to_string(ngsim.join("ngsim.csv")).unwrap();
    // 25 frames at 25 fps are 10 frames at 10 Hz, for 2 cars.
    assert_eq!(rows.lines().count(), 1 + 20);

    let err = fails(export("ind", &dir.path().join("ind"), &[]));
    assert!(err.contains("background.png"), "{err}");
    let err = fails(export("xls", &dir.path().join("x"), &[]));
    assert!(err.contains("ngsim") && err.contains("parquet"), "{err}");
    let err = fails(export("csv", &dir.path().join("x"), &["--recording", "9"]));
    assert!(err.contains("recording 9 not found"), "{err}");
}

#[test]
fn evaluate_prediction_needs_pairs_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("e.db");
    succeeds(urbanflow([
        OsStr::new("db"),
        "migrate".as_ref(),
        "--db".as_ref(),
        db.as_os_str(),
    ]));
    let err = fails(urbanflow([
        OsStr::new("evaluate-prediction"),
        "--db".as_ref(),
        db.as_os_str(),
    ]));
    assert!(err.contains("no held-out samples"), "{err}");
    let err = fails(urbanflow([
        OsStr::new("evaluate-prediction"),
        "--db".as_ref(),
        dir.path().join("absent.db").as_os_str(),
    ]));
    assert!(err.contains("absent.db"), "{err}");
    let err = fails(urbanflow([
        OsStr::new("evaluate-prediction"),
        "--db".as_ref(),
        db.as_os_str(),
        "--history-s".as_ref(),
        "0.1".as_ref(),
    ]));
    assert!(err.contains("--history-s"), "{err}");
    // Only the intention network is a way to train, not to load a model.
    let err = fails(urbanflow([
        OsStr::new("evaluate-prediction"),
        "--db".as_ref(),
        db.as_os_str(),
        "--intention-only".as_ref(),
    ]));
    assert!(err.contains("--train"), "{err}");
}

#[test]
fn training_needs_pairs_and_bad_model_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("t.db");
    succeeds(urbanflow([
        OsStr::new("db"),
        "migrate".as_ref(),
        "--db".as_ref(),
        db.as_os_str(),
    ]));
    let out = dir.path().join("models");
    let err = fails(urbanflow([
        OsStr::new("train"),
        "--db".as_ref(),
        db.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]));
    assert!(err.contains("no training samples"), "{err}");
    // No model yet: listed as none, and --check fails saying so.
    let listed = String::from_utf8(succeeds(urbanflow([
        OsStr::new("models"),
        "--db".as_ref(),
        db.as_os_str(),
    ])))
    .unwrap();
    assert!(listed.contains("no prediction model"), "{listed}");
    let err = fails(urbanflow([
        OsStr::new("models"),
        "--db".as_ref(),
        db.as_os_str(),
        "--check".as_ref(),
    ]));
    assert!(err.contains("no prediction model"), "{err}");
    // A model file that is not one, a folder without any.
    std::fs::create_dir_all(&out).unwrap();
    let err = fails(urbanflow([
        OsStr::new("evaluate-prediction"),
        "--db".as_ref(),
        db.as_os_str(),
        "--models".as_ref(),
        out.as_os_str(),
    ]));
    assert!(err.contains("no model file"), "{err}");
    let junk = out.join("x.ufpm");
    std::fs::write(&junk, b"not a model").unwrap();
    let err = fails(urbanflow([
        OsStr::new("evaluate-prediction"),
        "--db".as_ref(),
        db.as_os_str(),
        "--models".as_ref(),
        junk.as_os_str(),
    ]));
    assert!(
        err.contains("x.ufpm is not an UrbanFlow model file"),
        "{err}"
    );
}
