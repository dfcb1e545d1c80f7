//! Export tests: each format's header and first rows pinned on a small recording whose
//! numbers can be checked by hand.

use super::*;
use crate::dataset::{InteractionPair, Recording, RoadPosition, Track, TrackPoint};
use crate::types::{LaneId, Maneuver, PairKind, SectionId, VehicleClass};

/// Two cars westbound in entry lane 1 of arm 1 (east), 10 m apart at 10 m/s, for 1 s at
/// 25 fps; car 1 ahead. 0.1 m/px, centre at pixel (500, 300) of a 1000 × 600 image.
pub(crate) fn two_cars() -> Recording {
    let site = crate::site::tests::cross();
    let meta = crate::dataset::RecordingMeta {
        site: "cross".into(),
        name: "two-cars".into(),
        video_path: "/v.mp4".into(),
        video_sha256: "aa".into(),
        fps: 25.0,
        width_px: 1000,
        height_px: 600,
        n_frames: 25,
        m_per_px: 0.1,
        center_ref_px: [500.0, 300.0],
        // 2024-05-07 (a Tuesday) 08:30:00 UTC.
        start_time_ms: Some(1_715_070_600_000),
        tool_version: "test".into(),
        config: serde_json::json!({ "site_model": site }),
    };
    let track = |id, m| Track {
        track_id: TrackId(id),
        class: VehicleClass::Car,
        length_m: 4.0,
        width_m: 2.0,
        first_frame: 0,
        last_frame: 24,
        maneuver: Some(m),
        entry_section: Some(SectionId(1)),
        exit_section: Some(SectionId(3)),
    };
    let mut points = Vec::new();
    for (id, x0) in [(1, 30.0), (2, 40.0)] {
        for f in 0..25u32 {
            let x = x0 - 10.0 * f as f64 / 25.0;
            points.push(TrackPoint {
                track_id: TrackId(id),
                frame: f,
                x_m: x,
                y_m: 1.75,
                vx_mps: -10.0,
                vy_mps: 0.0,
                ax_mps2: 0.0,
                ay_mps2: 0.0,
                heading_rad: std::f64::consts::PI,
                road: Some(RoadPosition {
                    section_id: SectionId(1),
                    lane_id: LaneId(1),
                    s_m: x - 12.0,
                    d_m: 1.75,
                }),
                interpolated: false,
            });
        }
    }
    Recording {
        meta,
        tracks: vec![
            track(1, Maneuver::GoingStraight),
            track(2, Maneuver::TurningLeft),
        ],
        points,
        pairs: vec![InteractionPair {
            kind: PairKind::GsTl,
            track_a: TrackId(1),
            track_b: TrackId(2),
            conflict_x_m: 0.0,
            conflict_y_m: 0.0,
            first_through: TrackId(1),
            pet_s: 1.0,
        }],
    }
}

/// Exports the two cars in `format` into a folder and returns the folder.
fn export_two_cars(format: ExportFormat) -> (tempfile::TempDir, Vec<PathBuf>) {
    async_io::block_on(async {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("x.db")).await.unwrap();
        let id = store.write_recording(&two_cars()).await.unwrap();
        let data = dir.path().join("data");
        let rec_dir = data.join(format!("recording={id}"));
        std::fs::create_dir_all(&rec_dir).unwrap();
        std::fs::write(rec_dir.join("background.png"), b"PNG").unwrap();
        for f in ["tracks", "points", "pairs"] {
            std::fs::write(rec_dir.join(format!("{f}.parquet")), f.as_bytes()).unwrap();
        }
        let mut sink = DirSink::new(&dir.path().join("out")).unwrap();
        export(&store, &[id], format, &data, &mut sink)
            .await
            .unwrap();
        let written = sink.written.clone();
        (dir, written)
    })
}

fn lines(path: &Path, n: usize) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .take(n)
        .map(String::from)
        .collect()
}

fn names(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .map(|p| {
            let parent = p.parent().unwrap().file_name().unwrap().to_string_lossy();
            let name = p.file_name().unwrap().to_string_lossy();
            if parent == "out" {
                name.to_string()
            } else {
                format!("{parent}/{name}")
            }
        })
        .collect()
}

#[test]
fn ngsim_rows_are_feet_at_10_hz_from_the_front() {
    let (_dir, files) = export_two_cars(ExportFormat::Ngsim);
    assert_eq!(names(&files), ["ngsim.csv"]);
    let l = lines(&files[0], 4);
    assert_eq!(l[0], ngsim::HEADER);
    // Car 1 at frame 0: centre (30, 1.75) m, front 2 m further west: (28, 1.75) m =
    // (91.864, 5.741) ft; 10 m/s = 32.808 ft/s; car 2 is 10 m behind it.
    assert_eq!(
        l[1],
        "1,1,10,1715070600000,91.864,5.741,91.864,5.741,13.123,6.562,2,32.808,0.000,1,1,3,1,1,3,1,0,2,0.000,0.00,cross"
    );
    assert_eq!(
        l[2],
        "2,1,10,1715070600000,124.672,5.741,124.672,5.741,13.123,6.562,2,32.808,0.000,1,1,3,1,1,3,2,1,0,32.808,1.00,cross"
    );
    // The next 10 Hz frame is 2.5 source frames later: 1 m further, 100 ms later.
    assert_eq!(
        l[3],
        "1,2,10,1715070600100,88.583,5.741,88.583,5.741,13.123,6.562,2,32.808,0.000,1,1,3,1,1,3,1,0,2,0.000,0.00,cross"
    );
    let rows = std::fs::read_to_string(&files[0]).unwrap().lines().count() - 1;
    assert_eq!(
        rows, 20,
        "frames 0..=24 at 25 fps are 10 frames at 10 Hz, for 2 cars"
    );
}

#[test]
fn frames_at_10_hz_count_what_the_resampler_emits() {
    assert_eq!(ngsim::frames_10hz(0, 24, 25.0), 10);
    assert_eq!(ngsim::frames_10hz(0, 25, 25.0), 11);
    assert_eq!(ngsim::frames_10hz(3, 7, 25.0), 1); // frame 5; 7.5 would need frame 8
    assert_eq!(ngsim::frames_10hz(3, 8, 25.0), 2); // frames 5 and 7.5
    assert_eq!(ngsim::frames_10hz(0, 0, 30.0), 1);
    assert_eq!(ngsim::frames_10hz(0, 29, 30.0), 10);
    assert_eq!(ngsim::source_of(3, 25.0), (7, 0.5));
    assert_eq!(ngsim::source_of(2, 25.0), (5, 0.0));
}

#[test]
fn only_rates_that_are_multiples_of_10_hz_skip_frames() {
    assert_eq!(ngsim::exact_step(30.0), Some(3));
    assert_eq!(ngsim::exact_step(60.0), Some(6));
    assert_eq!(ngsim::exact_step(10.0), Some(1));
    assert_eq!(ngsim::exact_step(25.0), None);
    assert_eq!(ngsim::exact_step(29.97), None);
    assert_eq!(ngsim::exact_step(5.0), None);
    // Every 10 Hz frame of a 30 fps recording falls exactly on a multiple of the step.
    for k in 0..100_000u64 {
        let (f0, w) = ngsim::source_of(k, 30.0);
        assert_eq!((f0, w), (k as u32 * 3, 0.0));
    }
}

#[test]
fn highd_files_use_image_metres_and_highd_neighbours() {
    let (_dir, files) = export_two_cars(ExportFormat::HighD);
    assert_eq!(
        names(&files),
        ["01_tracks.csv", "01_tracksMeta.csv", "01_recordingMeta.csv"]
    );
    let l = lines(&files[0], 3);
    assert_eq!(l[0], highd::TRACKS_HEADER);
    // Car 1: centre at image metres (50 + 30, 30 - 1.75) = (80, 28.25); its 4 × 2 box
    // has its upper-left corner at (78, 27.25). Driving towards -x it sees 78 m ahead
    // and 20 m behind. Car 2 follows with a 6 m gap at 10 m/s: thw 0.6 s.
    assert_eq!(
        l[1],
        "1,1,78.000,27.250,4.000,2.000,-10.000,-0.000,0.000,-0.000,80.000,20.000,0.000,0.000,0.000,0.000,0,2,0,0,0,0,0,0,1"
    );
    assert_eq!(
        l[2],
        "1,2,88.000,27.250,4.000,2.000,-10.000,-0.000,0.000,-0.000,90.000,10.000,6.000,0.600,0.000,-10.000,1,0,0,0,0,0,0,0,1"
    );
    let meta = lines(&files[1], 3);
    assert_eq!(meta[0], highd::TRACKS_META_HEADER);
    assert_eq!(
        meta[1],
        "1,4.000,2.000,1,25,25,Car,1,9.600,-10.000,-10.000,-10.000,-1,-1,-1,0"
    );
    assert_eq!(
        meta[2],
        "2,4.000,2.000,1,25,25,Car,1,9.600,-10.000,-10.000,-10.000,6.000,0.600,-1,0"
    );
    let rec = lines(&files[2], 2);
    assert_eq!(rec[0], highd::RECORDING_META_HEADER);
    assert_eq!(
        rec[1],
        "1,25.000,1,-1,5,Tuesday,08:30,1.000,19.200,2.000,2,2,0,,"
    );
}

#[test]
fn ind_files_open_in_the_ind_tools() {
    let (_dir, files) = export_two_cars(ExportFormat::InD);
    assert_eq!(
        names(&files),
        [
            "01_background.png",
            "01_tracks.csv",
            "01_tracksMeta.csv",
            "01_recordingMeta.csv",
            "visualizer_params/visualizer_params.json"
        ]
    );
    let l = lines(&files[1], 2);
    assert_eq!(l[0], ind::TRACKS_HEADER);
    // Pixel (xCenter / 0.1, -yCenter / 0.1) = (800, 282.5), car 1's centre in the image.
    assert_eq!(
        l[1],
        "1,1,0,0,80.00000,-28.25000,180.00000,2.000,4.000,-10.00000,0.00000,0.00000,0.00000,10.00000,0.00000,0.00000,-0.00000"
    );
    let meta = lines(&files[2], 2);
    assert_eq!(meta[0], ind::TRACKS_META_HEADER);
    assert_eq!(meta[1], "1,1,0,24,25,2.000,4.000,car");
    let rec = lines(&files[3], 2);
    assert_eq!(rec[0], ind::RECORDING_META_HEADER);
    assert_eq!(rec[1], "1,1,25.000,-1,Tuesday,8,1.000,2,2,0,0,0,0,0,0.1");
    let params: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files[4]).unwrap()).unwrap();
    let entry = &params["datasets"][ind::VISUALIZER_DATASET];
    assert_eq!(entry["scale_down_factor"], 1);
    assert_eq!(
        entry["relevant_areas"]["1"]["x_lim"],
        serde_json::json!([0, 1000])
    );
    assert_eq!(
        entry["relevant_areas"]["1"]["y_lim"],
        serde_json::json!([600, 0])
    );
}

#[test]
fn flat_csv_has_every_column() {
    let (_dir, files) = export_two_cars(ExportFormat::Csv);
    let l = lines(&files[0], 2);
    assert_eq!(l[0], flat::HEADER);
    assert_eq!(
        l[1],
        "1,1,0,0.0000,30.000,1.750,-10.000,0.000,0.000,0.000,3.1416,10.000,1,1,18.000,1.750,0,car,4.000,2.000,GS"
    );
    let rows = std::fs::read_to_string(&files[0]).unwrap().lines().count() - 1;
    assert_eq!(rows, 50);
}

#[test]
fn parquet_export_ships_the_ingest_files() {
    let (_dir, files) = export_two_cars(ExportFormat::Parquet);
    assert_eq!(
        names(&files),
        [
            "recording=1/tracks.parquet",
            "recording=1/points.parquet",
            "recording=1/pairs.parquet"
        ]
    );
    assert_eq!(std::fs::read(&files[1]).unwrap(), b"points");
}

#[test]
fn a_missing_background_is_named() {
    async_io::block_on(async {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("x.db")).await.unwrap();
        let id = store.write_recording(&two_cars()).await.unwrap();
        let mut sink = DirSink::new(&dir.path().join("out")).unwrap();
        let err = export(&store, &[id], ExportFormat::InD, dir.path(), &mut sink)
            .await
            .unwrap_err();
        assert!(err.to_string().contains("background.png"), "{err}");
    });
}

#[test]
fn civil_time_knows_the_calendar() {
    let c = civil_time(1_715_070_600_000);
    assert_eq!((c.year, c.month, c.day), (2024, 5, 7));
    assert_eq!((c.weekday, c.hour, c.minute), ("Tuesday", 8, 30));
    let epoch = civil_time(0);
    assert_eq!(
        (epoch.year, epoch.month, epoch.day, epoch.weekday),
        (1970, 1, 1, "Thursday")
    );
    let leap = civil_time(951_782_400_000); // 2000-02-29
    assert_eq!((leap.year, leap.month, leap.day), (2000, 2, 29));
}

/// A sink that keeps every chunk, to check the zip a network export sends.
struct Chunks(Arc<Mutex<Vec<u8>>>);
impl ChunkOut for Chunks {
    async fn send(&mut self, chunk: Vec<u8>) -> io::Result<()> {
        self.0.lock().unwrap().extend_from_slice(&chunk);
        Ok(())
    }
}

#[test]
fn a_zipped_export_reads_back() {
    async_io::block_on(async {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("x.db")).await.unwrap();
        let id = store.write_recording(&two_cars()).await.unwrap();
        let bytes = Arc::new(Mutex::new(Vec::new()));
        let mut sink = ZipSink::new(Chunks(bytes.clone()));
        export(&store, &[id], ExportFormat::HighD, dir.path(), &mut sink)
            .await
            .unwrap();
        let bytes = bytes.lock().unwrap().clone();
        let mut zip = zip::ZipArchive::new(io::Cursor::new(bytes)).unwrap();
        let mut names: Vec<String> = zip
            .file_names()
            .map(|n| n.map(String::from))
            .collect::<Result<_, _>>()
            .unwrap();
        names.sort();
        assert_eq!(
            names,
            ["01_recordingMeta.csv", "01_tracks.csv", "01_tracksMeta.csv"]
        );
        let mut text = String::new();
        io::Read::read_to_string(&mut zip.by_name("01_tracks.csv").unwrap(), &mut text).unwrap();
        assert_eq!(text.lines().next().unwrap(), highd::TRACKS_HEADER);
        assert_eq!(text.lines().count(), 51);
    });
}
