use super::*;
use crate::dataset::*;
use crate::types::*;

pub(crate) fn sample_recording(sha: &str) -> Recording {
    let meta = RecordingMeta {
        site: "unit-site".into(),
        name: "flight-1".into(),
        video_path: "/videos/flight-1.mp4".into(),
        video_sha256: sha.into(),
        fps: 30.0,
        width_px: 1920,
        height_px: 1080,
        n_frames: 100,
        m_per_px: 0.1,
        center_ref_px: [960.0, 540.0],
        start_time_ms: Some(1_700_000_000_000),
        tool_version: "test".into(),
        config: serde_json::json!({"detector": "classical"}),
    };
    let tracks = vec![
        Track {
            track_id: TrackId(1),
            class: VehicleClass::Car,
            length_m: 4.5,
            width_m: 1.8,
            first_frame: 0,
            last_frame: 2,
            maneuver: Some(Maneuver::GoingStraight),
            entry_section: Some(SectionId(1)),
            exit_section: Some(SectionId(3)),
        },
        Track {
            track_id: TrackId(2),
            class: VehicleClass::Bus,
            length_m: 12.0,
            width_m: 2.5,
            first_frame: 1,
            last_frame: 1,
            maneuver: None,
            entry_section: None,
            exit_section: None,
        },
    ];
    let pt = |id, frame, road| TrackPoint {
        track_id: TrackId(id),
        frame,
        x_m: frame as f64,
        y_m: -2.0,
        vx_mps: 10.0,
        vy_mps: 0.0,
        ax_mps2: 0.1,
        ay_mps2: 0.0,
        heading_rad: 0.0,
        road,
        interpolated: frame == 1,
    };
    let road = Some(RoadPosition {
        section_id: SectionId(1),
        lane_id: LaneId(2),
        s_m: -30.0,
        d_m: -5.25,
    });
    Recording {
        meta,
        tracks,
        points: vec![
            pt(1, 0, road),
            pt(1, 1, road),
            pt(1, 2, None),
            pt(2, 1, None),
        ],
        pairs: vec![InteractionPair {
            kind: PairKind::GsTl,
            track_a: TrackId(1),
            track_b: TrackId(2),
            conflict_x_m: 1.5,
            conflict_y_m: 2.5,
            first_through: TrackId(2),
            pet_s: 1.8,
        }],
    }
}

#[tokio::test]
async fn migrates_an_empty_database() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nested/dir/u.db");
    let store = Store::open(&path).await.unwrap();
    assert_eq!(
        store.schema_version().await.unwrap(),
        schema_version_known()
    );
    let mode: String = sqlx::query_scalar("PRAGMA journal_mode")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(mode, "wal");
    let fk: i64 = sqlx::query_scalar("PRAGMA foreign_keys")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(fk, 1);
    let sync: i64 = sqlx::query_scalar("PRAGMA synchronous")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(sync, 1, "synchronous NORMAL");
    store.close().await;
    // Opening again is a no-op migration.
    let again = Store::open(&path).await.unwrap();
    assert!(again.list_recordings().await.unwrap().is_empty());
}

#[tokio::test]
async fn round_trips_a_recording() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("u.db");
    let store = Store::open(&path).await.unwrap();
    let rec = sample_recording("abc");
    let id = store.write_recording(&rec).await.unwrap();
    let back = store.read_recording(id).await.unwrap();
    assert_eq!(back, rec);
    let list = store.list_recordings().await.unwrap();
    assert_eq!(list.len(), 1);
    assert_eq!((list[0].n_tracks, list[0].n_pairs), (2, 1));
    assert!((list[0].duration_s - 100.0 / 30.0).abs() < 1e-9);
    store.close().await;

    let ro = Store::open_read_only(&path).await.unwrap();
    assert_eq!(ro.read_recording(id).await.unwrap(), rec);
    let write = sqlx::query("DELETE FROM recordings")
        .execute(ro.pool())
        .await;
    assert!(write.is_err(), "read-only handle must not write");
}

#[tokio::test]
async fn the_same_video_is_not_stored_twice() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("u.db")).await.unwrap();
    store
        .write_recording(&sample_recording("same"))
        .await
        .unwrap();
    let err = store
        .write_recording(&sample_recording("same"))
        .await
        .unwrap_err();
    assert!(matches!(err, StoreError::DuplicateVideo(_)), "{err}");
}

#[tokio::test]
async fn a_failed_write_leaves_no_partial_recording() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("u.db")).await.unwrap();
    let mut rec = sample_recording("bad");
    // SQLite stores NaN as NULL, which the NOT NULL constraint refuses mid-transaction,
    // after the recording row and its tracks were inserted.
    rec.points[3].x_m = f64::NAN;
    assert!(store.write_recording(&rec).await.is_err());
    assert!(store.list_recordings().await.unwrap().is_empty());
    let tracks: i64 = sqlx::query_scalar("SELECT count(*) FROM tracks")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(tracks, 0);
}

#[tokio::test]
async fn inconsistent_recordings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("u.db")).await.unwrap();
    let mut rec = sample_recording("x");
    rec.points.swap(0, 1);
    assert!(matches!(
        store.write_recording(&rec).await,
        Err(StoreError::Invalid(_))
    ));
    let mut rec = sample_recording("y");
    rec.pairs[0].track_b = TrackId(99);
    assert!(matches!(
        store.write_recording(&rec).await,
        Err(StoreError::Invalid(_))
    ));
}

#[tokio::test]
async fn a_corrupt_file_gives_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.db");
    std::fs::write(&path, vec![0x5Au8; 8192]).unwrap();
    let err = Store::open(&path).await.unwrap_err();
    assert!(matches!(err, StoreError::Corrupt { .. }), "{err:?}");
    assert!(err.to_string().contains("corrupt.db"), "{err}");
    let err = Store::open_read_only(&path).await.unwrap_err();
    assert!(matches!(err, StoreError::Corrupt { .. }), "{err:?}");
}

#[tokio::test]
async fn a_missing_file_gives_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.db");
    let err = Store::open_read_only(&path).await.unwrap_err();
    assert!(matches!(err, StoreError::NotFound { .. }));
    assert!(err.to_string().contains("nope.db"));
    assert!(!path.exists(), "a read-only open must not create the file");
}

#[tokio::test]
async fn an_unmigrated_file_is_refused_read_only() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.db");
    {
        let opts = base_options(&path).create_if_missing(true);
        let pool = SqlitePoolOptions::new().connect_with(opts).await.unwrap();
        sqlx::query("CREATE TABLE other (x)")
            .execute(&pool)
            .await
            .unwrap();
        pool.close().await;
    }
    let err = Store::open_read_only(&path).await.unwrap_err();
    assert!(
        matches!(err, StoreError::NotMigrated { found: 0, .. }),
        "{err:?}"
    );
}

#[tokio::test]
async fn deleting_a_recording_cascades() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("u.db")).await.unwrap();
    let id = store.write_recording(&sample_recording("d")).await.unwrap();
    store.delete_recording(id).await.unwrap();
    let points: i64 = sqlx::query_scalar("SELECT count(*) FROM track_points")
        .fetch_one(store.pool())
        .await
        .unwrap();
    assert_eq!(points, 0);
    assert!(matches!(
        store.read_recording(id).await,
        Err(StoreError::RecordingNotFound(_))
    ));
}

#[tokio::test]
async fn points_read_by_frame_window_and_step_match_the_recording() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("w.db")).await.unwrap();
    let rec = sample_recording("win");
    let id = store.write_recording(&rec).await.unwrap();
    assert_eq!(store.frame_end(id).await.unwrap(), 3);
    let mut by_frame = rec.points.clone();
    by_frame.sort_by_key(|p| (p.frame, p.track_id));
    // Window by window, each frame once, in (frame, track) order.
    let mut windows = Vec::new();
    for from in 0..3 {
        windows.extend(store.points_in_frames(id, from, from + 1, 1).await.unwrap());
    }
    assert_eq!(windows, by_frame);
    assert_eq!(store.points_in_frames(id, 0, 3, 1).await.unwrap(), by_frame);
    // Every second frame: frames 0 and 2.
    let even: Vec<_> = by_frame
        .iter()
        .filter(|p| p.frame % 2 == 0)
        .cloned()
        .collect();
    assert_eq!(store.points_in_frames(id, 0, 3, 2).await.unwrap(), even);
    // One track's points within a frame range, and none for an unknown track.
    let cut = store
        .track_points(id, TrackId(1), Some(1), Some(2))
        .await
        .unwrap();
    assert_eq!(cut, rec.points[1..3].to_vec());
    assert!(
        store
            .track_points(id, TrackId(9), None, None)
            .await
            .unwrap()
            .is_empty()
    );
    // A recording without points ends at frame 0.
    assert_eq!(store.frame_end(RecordingId(999)).await.unwrap(), 0);
}

#[tokio::test]
async fn raw_reads_report_sql_errors_and_bad_text() {
    use super::raw::Bind;
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("e.db")).await.unwrap();
    let bad = store
        .raw_rows("SELECT nope FROM nowhere", &[], |r| Ok(r.i64(0)))
        .await
        .unwrap_err();
    assert!(bad.to_string().contains("no such table"), "{bad}");
    let range = store
        .raw_rows("SELECT ?", &[Bind::I64(1), Bind::I64(2)], |r| Ok(r.i64(0)))
        .await
        .unwrap_err();
    assert!(range.to_string().contains("binding"), "{range}");
    let rows = store
        .raw_rows(
            "SELECT ?, ?, ?, ?",
            &[Bind::I64(7), Bind::F64(2.5), Bind::Text("GS"), Bind::Null],
            |r| {
                Ok((
                    r.i64(0),
                    r.f64(1),
                    r.opt_text(2)?.map(str::to_string),
                    r.opt_f64(3),
                ))
            },
        )
        .await
        .unwrap();
    assert_eq!(rows, [(7, 2.5, Some("GS".to_string()), None)]);
    // A text that names no maneuver is an error, not a guess.
    let wrong = store
        .raw_rows("SELECT 'XX'", &[], |r| {
            r.parse::<Maneuver>(0, "tracks.maneuver")
        })
        .await
        .unwrap_err();
    assert!(wrong.to_string().contains("tracks.maneuver"), "{wrong}");
    // The pool's connection is still good afterwards.
    assert!(store.list_recordings().await.unwrap().is_empty());
}
