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
    assert!(String::from_utf8_lossy(&stdout).contains("schema version 2"));
    let stdout = succeeds(urbanflow([
        OsStr::new("db"),
        "info".as_ref(),
        "--json".as_ref(),
        "--db".as_ref(),
        db,
    ]));
    let v: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert_eq!(v["schema_version"], 2);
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
