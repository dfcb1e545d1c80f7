//! `urbanflow-ingest batch`: a folder with one good video and bad files of every kind
//! ingests the good one and reports each bad one; a second batch ingests nothing; a
//! worker killed at any moment leaves no partial recording and no job stuck running.

mod common;

use common::synth;
use std::path::Path;
use std::process::{Command, Stdio};
use urbanflow::store::Store;

fn batch(dir: &Path, db: &Path, data: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .arg("batch")
        .arg(dir)
        .arg("--db")
        .arg(db)
        .arg("--data-dir")
        .arg(data)
        .args(extra)
        .output()
        .unwrap()
}

async fn state(db: &Path) -> (usize, Vec<(String, String)>) {
    let s = Store::open_read_only(db).await.unwrap();
    let recs = s.list_recordings().await.unwrap();
    for r in &recs {
        let rec = s.read_recording(r.id).await.unwrap();
        assert_eq!(rec.tracks.len() as u64, r.n_tracks, "a partial recording");
        assert!(!rec.points.is_empty());
    }
    let jobs = s.list_jobs().await.unwrap();
    s.close().await;
    (
        recs.len(),
        jobs.into_iter().map(|j| (j.video_path, j.status)).collect(),
    )
}

#[tokio::test]
async fn one_good_video_among_bad_files() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src");
    synth(&src, "tee", 5, 3.0);
    let inbox = dir.path().join("inbox");
    std::fs::create_dir_all(inbox.join("more")).unwrap();
    std::fs::copy(src.join("video.mp4"), inbox.join("good.mp4")).unwrap();
    std::fs::copy(src.join("site.json"), inbox.join("good.site.json")).unwrap();
    let good = std::fs::read(src.join("video.mp4")).unwrap();
    std::fs::write(inbox.join("empty.mp4"), b"").unwrap();
    std::fs::write(inbox.join("notes.mp4"), b"these are notes, not a video").unwrap();
    std::fs::write(inbox.join("truncated.mp4"), &good[..good.len() / 20]).unwrap();
    // The container's header garbled: no stream can be found.
    let mut garbled = good.clone();
    for b in garbled.iter_mut().take(4096) {
        *b = 0x5a;
    }
    std::fs::write(inbox.join("more/garbled.mov"), &garbled).unwrap();
    // A codec no decoder knows: an AVI whose stream says fourcc "ZZZZ".
    std::fs::write(inbox.join("more/strange.avi"), strange_avi()).unwrap();
    std::fs::write(inbox.join("readme.txt"), b"not a video name: ignored").unwrap();
    let (db, data) = (dir.path().join("u.db"), dir.path().join("data"));

    let out = batch(&inbox, &db, &data, &[]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("good.mp4: ingested as recording 1"), "{text}");
    for bad in [
        "empty.mp4",
        "notes.mp4",
        "truncated.mp4",
        "garbled.mov",
        "strange.avi",
    ] {
        let line = text
            .lines()
            .find(|l| l.contains(bad))
            .unwrap_or_else(|| panic!("{bad}: {text}"));
        assert!(
            line.contains("FAILED:") && line.len() > bad.len() + 20,
            "{line}"
        );
    }
    assert!(!text.contains("readme.txt"));
    assert!(text.contains("batch: 6 videos: 1 ingested"), "{text}");
    let (recs, jobs) = state(&db).await;
    assert_eq!(recs, 1);
    assert_eq!(
        jobs.iter().filter(|(_, s)| s == "failed").count(),
        5,
        "{jobs:?}"
    );
    assert!(data.join("recording=1/background.png").is_file());

    // Again, with a renamed copy of the good one: nothing new, failures not retried.
    std::fs::copy(inbox.join("good.mp4"), inbox.join("more/again.mp4")).unwrap();
    let out = batch(&inbox, &db, &data, &[]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("0 ingested, 2 already ingested") && text.contains("5 failed before"),
        "{text}"
    );
    // Retried, they fail again, with their reasons.
    let out = batch(&inbox, &db, &data, &["--retry-failed"]);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(1));
    assert!(text.contains("5 failed"), "{text}");
    assert_eq!(state(&db).await.0, 1);
}

/// A minimal RIFF/AVI file with one video stream of an unknown codec.
fn strange_avi() -> Vec<u8> {
    fn chunk(id: &[u8; 4], body: &[u8]) -> Vec<u8> {
        let mut v = id.to_vec();
        v.extend((body.len() as u32).to_le_bytes());
        v.extend(body);
        if body.len() % 2 == 1 {
            v.push(0);
        }
        v
    }
    fn list(kind: &[u8; 4], body: &[u8]) -> Vec<u8> {
        let mut b = kind.to_vec();
        b.extend(body);
        chunk(b"LIST", &b)
    }
    let le = |x: u32| x.to_le_bytes();
    let mut avih = Vec::new();
    for x in [33333u32, 0, 0, 0x10, 2, 0, 1, 0, 64, 64, 0, 0, 0, 0] {
        avih.extend(le(x));
    }
    let mut strh = b"vidsZZZZ".to_vec();
    for x in [0u32, 0, 0, 1, 30, 0, 2, 0, 0, 0] {
        strh.extend(le(x));
    }
    strh.extend([0u8; 8]);
    let mut strf = Vec::new();
    strf.extend(le(40));
    strf.extend(le(64));
    strf.extend(le(64));
    strf.extend(1u16.to_le_bytes());
    strf.extend(24u16.to_le_bytes());
    strf.extend(b"ZZZZ");
    strf.extend([0u8; 20]);
    let strl = list(
        b"strl",
        &[chunk(b"strh", &strh), chunk(b"strf", &strf)].concat(),
    );
    let hdrl = list(b"hdrl", &[chunk(b"avih", &avih), strl].concat());
    let movi = list(
        b"movi",
        &[chunk(b"00dc", &[1u8; 100]), chunk(b"00dc", &[2u8; 100])].concat(),
    );
    let mut body = b"AVI ".to_vec();
    body.extend(hdrl);
    body.extend(movi);
    chunk(b"RIFF", &body)
}

#[tokio::test]
async fn a_worker_killed_at_any_moment_leaves_nothing_half_done() {
    let dir = tempfile::tempdir().unwrap();
    let inbox = dir.path().join("inbox");
    synth(&inbox, "four_way", 3, 2.0);
    std::fs::remove_file(inbox.join("reference.png")).ok();
    let (db, data) = (dir.path().join("u.db"), dir.path().join("data"));
    let mut rng = urbanflow::rng::SimRng::new(11);
    let mut finished = 0;
    for _ in 0..20 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
            .arg("batch")
            .arg(&inbox)
            .arg("--db")
            .arg(&db)
            .arg("--data-dir")
            .arg(&data)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let wait_ms = rng.uniform(0.0, 4000.0) as u64;
        std::thread::sleep(std::time::Duration::from_millis(wait_ms));
        if child.try_wait().unwrap().is_some() {
            finished += 1;
        } else {
            child.kill().unwrap(); // SIGKILL
        }
        child.wait().unwrap();
        if db.exists() {
            let (recs, _) = state(&db).await;
            assert!(recs <= 1);
        }
    }
    // A last batch to the end: the one video ingested once, no job left running, no
    // files left staged.
    let out = batch(&inbox, &db, &data, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let (recs, jobs) = state(&db).await;
    assert_eq!(recs, 1, "{jobs:?}");
    assert!(
        jobs.iter().all(|(_, s)| s == "done"),
        "{jobs:?} ({finished} runs finished)"
    );
    let left: Vec<String> = std::fs::read_dir(&data)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    assert_eq!(left, vec!["recording=1".to_string()], "{left:?}");
}
