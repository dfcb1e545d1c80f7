//! `urbanflow-ingest synth-db`: synthetic recordings stored from their truth, with the
//! files every export needs; building again skips what is there.

use std::process::Command;
use urbanflow::store::Store;
use urbanflow::types::{Maneuver, RecordingId};

fn synth_db(db: &std::path::Path, data: &std::path::Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .args([
            "synth-db",
            "--scenario",
            "tee",
            "--recordings",
            "2",
            "--seconds",
            "20",
            "--json",
        ])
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

#[tokio::test]
async fn a_database_of_truths_is_built_once() {
    let dir = tempfile::tempdir().unwrap();
    let (db, data) = (dir.path().join("b.db"), dir.path().join("data"));
    let first = synth_db(&db, &data);
    assert_eq!(first["added"], 2);
    let points = first["points"].as_u64().unwrap();
    assert!(points > 1000, "{first}");
    assert_eq!(first["points_in_db"], points);
    let again = synth_db(&db, &data);
    assert_eq!(again["added"], 0);
    assert_eq!(again["skipped"], 2);
    assert_eq!(again["points_in_db"], points);

    let store = Store::open_read_only(&db).await.unwrap();
    let rec = store.read_recording(RecordingId(2)).await.unwrap();
    assert_eq!(rec.meta.n_frames, 20 * 25);
    assert_eq!(rec.meta.site, "tee");
    assert!(
        rec.tracks
            .iter()
            .any(|t| t.maneuver == Some(Maneuver::TurningLeft))
    );
    let located = rec.points.iter().filter(|p| p.road.is_some()).count();
    assert!(
        located * 10 > rec.points.len() * 9,
        "{located} of {}",
        rec.points.len()
    );
    for f in [
        "background.png",
        "points.parquet",
        "tracks.parquet",
        "pairs.parquet",
    ] {
        assert!(data.join("recording=2").join(f).is_file(), "{f}");
    }
    assert!(!data.join("recording=2/gt").exists());
    store.close().await;
}
