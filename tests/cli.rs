//! The `urbanflow` offline tool on real files: database maintenance and ground-truth
//! summaries, with clear errors for missing or corrupt inputs.

use std::process::Command;

fn urbanflow() -> Command {
    Command::new(env!("CARGO_BIN_EXE_urbanflow"))
}

#[test]
fn migrate_then_info() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("sub/u.db");
    let out = urbanflow()
        .args(["db", "migrate", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("schema version 1"));
    let out = urbanflow()
        .args(["db", "info", "--json", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["schema_version"], 1);
    assert_eq!(v["recordings"].as_array().unwrap().len(), 0);
}

#[test]
fn missing_and_corrupt_databases_are_named_in_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("absent.db");
    let out = urbanflow()
        .args(["db", "info", "--db"])
        .arg(&missing)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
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
        let out = urbanflow()
            .args(["db", cmd, "--db"])
            .arg(&corrupt)
            .output()
            .unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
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
    let out = urbanflow()
        .args(["truth", "summary"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("meta.json"), "{err}");
}
