//! The run-time dependencies are found without help: OpenCV's FFmpeg video I/O and the
//! ONNX Runtime library that the set-up put in the project cache.

use std::process::Command;

#[test]
fn doctor_finds_ffmpeg_and_onnxruntime() {
    let out = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .arg("doctor")
        .env_remove("ORT_DYLIB_PATH")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "doctor failed (run scripts/setup.sh?): {}{}",
        stdout,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("FFMPEG"), "{stdout}");
    assert!(
        stdout.contains("onnxruntime: ") && stdout.contains("1.31"),
        "{stdout}"
    );
}

#[test]
fn a_wrong_ort_dylib_path_is_reported() {
    let out = Command::new(env!("CARGO_BIN_EXE_urbanflow-ingest"))
        .arg("doctor")
        .env("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ORT_DYLIB_PATH=/nonexistent"));
}
