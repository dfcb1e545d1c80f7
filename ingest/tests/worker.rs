//! `urbanflow-ingest run`: a synthetic video through every stage into a real SQLite file
//! and the data directory, and `eval` of what was stored; the same video again is
//! recognised by its content; bad input fails with a clear message and leaves nothing
//! behind.

mod common;

use common::synth;
use std::process::Command;
use urbanflow::store::Store;

fn run(args: &[&std::ffi::OsStr]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .arg("run")
        .args(args)
        .output()
        .unwrap()
}

/// `eval --json` of recording 1 against the truth in `truth`.
fn eval_json(
    truth: &std::path::Path,
    db: &std::path::Path,
    data: &std::path::Path,
) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .args(["eval", "--json", "--recording", "1", "--truth"])
        .arg(truth)
        .arg("--db")
        .arg(db)
        .arg("--data-dir")
        .arg(data)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Recording 1 of the database at `db`.
async fn recording_1(db: &std::path::Path) -> urbanflow::dataset::Recording {
    let store = Store::open_read_only(db).await.unwrap();
    let rec = store
        .read_recording(urbanflow::types::RecordingId(1))
        .await
        .unwrap();
    store.close().await;
    rec
}

#[tokio::test]
async fn a_video_lands_whole_in_the_database_and_only_once() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "four_way", 7, 8.0);
    let video = dir.path().join("video.mp4");
    let site = dir.path().join("site.json");
    let db = dir.path().join("out/u.db");
    let data = dir.path().join("out");
    let args = [
        video.as_os_str(),
        "--site".as_ref(),
        site.as_os_str(),
        "--db".as_ref(),
        db.as_os_str(),
        "--data-dir".as_ref(),
        data.as_os_str(),
    ];
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("recording 1:"), "{text}");
    for f in [
        "background.png",
        "stabilization.csv",
        "detections.csv",
        "site.json",
        "tracks.parquet",
        "points.parquet",
        "pairs.parquet",
    ] {
        assert!(data.join("recording=1").join(f).is_file(), "{f}");
    }
    let store = Store::open_read_only(&db).await.unwrap();
    let rec = store
        .read_recording(urbanflow::types::RecordingId(1))
        .await
        .unwrap();
    assert_eq!(rec.meta.n_frames, 240);
    assert!(rec.tracks.len() >= 10, "{} tracks", rec.tracks.len());
    assert!(rec.points.iter().filter(|p| p.road.is_some()).count() * 10 >= rec.points.len() * 9);
    assert!(rec.tracks.iter().any(|t| t.maneuver.is_some()));
    assert_eq!(rec.meta.config["site"], "file");
    assert_eq!(rec.meta.tool_version, urbanflow::VERSION);
    store.close().await;
    // The Parquet files hold the same rows.
    use polars::prelude::{ParquetReader, SerReader};
    let read = |f: &str| {
        ParquetReader::new(std::fs::File::open(data.join("recording=1").join(f)).unwrap())
            .finish()
            .unwrap()
    };
    let points = read("points.parquet");
    assert_eq!(points.height(), rec.points.len());
    for c in [
        "track_id",
        "frame",
        "x_m",
        "section_id",
        "lane_id",
        "interpolated",
    ] {
        assert!(points.column(c).is_ok(), "{c}");
    }
    assert_eq!(read("tracks.parquet").height(), rec.tracks.len());
    assert_eq!(read("pairs.parquet").height(), rec.pairs.len());
    // The inD export of what was stored: the ingest's background, and every centre
    // inside that image once turned back into pixels as inD's visualiser does.
    let export_dir = dir.path().join("ind");
    {
        let store = Store::open_read_only(&db).await.unwrap();
        let mut sink = urbanflow::export::DirSink::new(&export_dir).unwrap();
        urbanflow::export::export(
            &store,
            &[urbanflow::types::RecordingId(1)],
            urbanflow::export::ExportFormat::InD,
            &data,
            &mut sink,
        )
        .await
        .unwrap();
        store.close().await;
    }
    assert_eq!(
        std::fs::read(export_dir.join("01_background.png")).unwrap(),
        std::fs::read(data.join("recording=1/background.png")).unwrap()
    );
    let mut reader = csv::Reader::from_path(export_dir.join("01_tracks.csv")).unwrap();
    let (mut n, scale) = (0, rec.meta.m_per_px);
    for row in reader.records() {
        let row = row.unwrap();
        let (x, y): (f64, f64) = (row[4].parse().unwrap(), row[5].parse().unwrap());
        let (px, py) = (x / scale, -y / scale);
        assert!(
            (-50.0..rec.meta.width_px as f64 + 50.0).contains(&px)
                && (-50.0..rec.meta.height_px as f64 + 50.0).contains(&py),
            "centre ({x}, {y}) m is pixel ({px}, {py})"
        );
        n += 1;
    }
    assert_eq!(n, rec.points.len());
    // Every stage's figures for the stored recording, against the truth.
    let j = eval_json(dir.path(), &db, &data);
    for (section, keys) in [
        (
            "stabilization",
            &["corner_err_px_median", "corner_err_px_p99"][..],
        ),
        ("detection", &["precision", "recall", "mean_iou"]),
        (
            "tracking",
            &[
                "mota",
                "idf1",
                "id_switches",
                "pos_rmse_m",
                "speed_rmse_mps",
            ],
        ),
        ("labels", &["maneuver_accuracy", "lane_accuracy"]),
        (
            "pairs",
            &[
                "pair_precision",
                "pair_recall",
                "first_through_accuracy",
                "pet_mae_s",
            ],
        ),
    ] {
        for k in keys {
            assert!(j[section].get(*k).is_some(), "{section}.{k} missing: {j}");
        }
    }
    assert!(
        j["stabilization"]["corner_err_px_median"].as_f64().unwrap() < 0.5,
        "{j}"
    );
    assert!(j["detection"]["recall"].as_f64().unwrap() > 0.5, "{j}");
    assert!(j["labels"]["lane_accuracy"].as_f64().unwrap() > 0.9, "{j}");
    // Again, and under another name: recognised by content.
    let copy = dir.path().join("copy.mp4");
    std::fs::copy(&video, &copy).unwrap();
    let mut again = args;
    again[0] = copy.as_os_str();
    let out = run(&again);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("already recording 1"));
}

#[test]
fn bad_input_fails_clearly_and_leaves_no_recording() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("u.db");
    let data = dir.path().join("data");
    let base = |v: &std::path::Path, extra: &[&str]| {
        let mut a: Vec<std::ffi::OsString> = vec![
            v.into(),
            "--db".into(),
            db.clone().into(),
            "--data-dir".into(),
            data.clone().into(),
        ];
        a.extend(extra.iter().map(|s| s.into()));
        let a: Vec<&std::ffi::OsStr> = a.iter().map(|s| s.as_os_str()).collect();
        run(&a)
    };
    // Not a video.
    let junk = dir.path().join("junk.mp4");
    std::fs::write(&junk, b"this is not a video at all").unwrap();
    let out = base(&junk, &["--m-per-px", "0.1"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("junk.mp4"), "{err}");
    // Missing file.
    let out = base(&dir.path().join("nope.mp4"), &["--m-per-px", "0.1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope.mp4"));
    // No scale.
    let out = base(&junk, &[]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--m-per-px"));
    // Nothing was stored, no files staged.
    if db.exists() {
        let rt = tokio::runtime::Runtime::new().unwrap();
        let n = rt.block_on(async {
            let s = Store::open_read_only(&db).await.unwrap();
            let n = s.list_recordings().await.unwrap().len();
            s.close().await;
            n
        });
        assert_eq!(n, 0);
    }
    assert!(!data.exists() || std::fs::read_dir(&data).unwrap().next().is_none());
}

#[tokio::test]
async fn without_a_site_file_the_site_is_inferred_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 3, 12.0);
    let video = dir.path().join("video.mp4");
    let db = dir.path().join("u.db");
    let data = dir.path().join("data");
    let out = run(&[
        video.as_os_str(),
        "--m-per-px".as_ref(),
        "0.1".as_ref(),
        "--db".as_ref(),
        db.as_os_str(),
        "--data-dir".as_ref(),
        data.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("site: inferred from the tracks"), "{text}");
    let site = urbanflow::site::SiteModel::read(&data.join("recording=1/site.json")).unwrap();
    assert_eq!(site.arms.len(), 3, "{site:?}");
    let rec = recording_1(&db).await;
    assert_eq!(rec.meta.config["site"], "inferred");
    assert_eq!(
        rec.meta.config["site_model"]["arms"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
}

#[test]
fn the_pipeline_bench_accounts_for_the_time_and_the_cpu_of_its_stages() {
    let dir = tempfile::tempdir().unwrap();
    let truth = synth(dir.path(), "four_way", 3, 4.0);
    for second_look in [false, true] {
        let r = urbanflow_ingest::bench::pipeline::run(
            dir.path(),
            urbanflow_ingest::detect::DetectorChoice::Classical,
            false,
            second_look,
        )
        .unwrap();
        assert_eq!(r.frames, truth.meta.n_frames);
        assert_eq!(r.decoding_passes, if second_look { 3 } else { 2 });
        assert!((r.ratio - r.pipeline_fps / r.decode_only_fps).abs() < 1e-12);
        let shares: f64 = r.stage_shares.iter().map(|(_, s)| s).sum();
        assert!(shares > 0.9 && shares <= 1.0 + 1e-9, "{shares}: {r:?}");
        // Each stage that decodes has its CPU time, and the decoding passes are taken
        // out of their sum for what is left beside them.
        let names: Vec<&str> = r.stage_cpu_s.iter().map(|(k, _)| k.as_str()).collect();
        let mut expected = vec!["stabilize", "background", "detect"];
        if second_look {
            expected.push("second_look");
        }
        assert_eq!(names, expected);
        assert!(r.stage_cpu_s.iter().all(|(_, s)| *s > 0.0), "{r:?}");
        let sum: f64 = r.stage_cpu_s.iter().map(|(_, s)| s).sum();
        let decoding = r.decoding_passes as f64 * r.decode_pass_cpu_s;
        assert!((r.beside_decoding_cpu_s - (sum - decoding)).abs() < 1e-9);
        assert!((r.beside_decoding_budget_s - (r.cpu_budget_s - decoding)).abs() < 1e-9);
        assert!(r.decode_pass_cpu_s > 0.0 && r.cpu_budget_s > 0.0);
        let table = urbanflow_ingest::bench::pipeline::format_table(&r);
        assert!(table.contains("CPU at 0.3x on every core"), "{table}");
    }
}

/// `run` (with `extra` flags) of the clip in `dir` into `dir/NAME`, then `eval --json`.
async fn run_and_eval(dir: &std::path::Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let (db, data) = (dir.join(name).join("u.db"), dir.join(name));
    let mut args: Vec<std::ffi::OsString> = vec![
        dir.join("video.mp4").into(),
        "--site".into(),
        dir.join("site.json").into(),
        "--db".into(),
        db.clone().into(),
        "--data-dir".into(),
        data.clone().into(),
    ];
    args.extend(extra.iter().map(|&a| a.into()));
    let refs: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    let out = run(&refs);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rec = recording_1(&db).await;
    let mut j = eval_json(dir, &db, &data);
    j["config"] = rec.meta.config.clone();
    j
}

#[tokio::test]
async fn a_second_look_keeps_what_the_first_found_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    synth(dir.path(), "tee", 3, 6.0);
    let first = run_and_eval(dir.path(), "first", &[]).await;
    let second = run_and_eval(dir.path(), "second", &["--second-look"]).await;
    assert_eq!(first["config"]["second_look"], false);
    assert_eq!(second["config"]["second_look"], true);
    // (Vehicles that stand through all 6 s are the background to both.)
    for k in ["precision", "recall"] {
        let (a, b) = (
            first["detection"][k].as_f64().unwrap(),
            second["detection"][k].as_f64().unwrap(),
        );
        assert!(b >= a - 0.01, "{k}: {a} then {b}");
    }
}
