//! The layering of ARCHITECTURE.md, checked with `cargo tree`: the core never depends on
//! OpenCV, ONNX Runtime, burn, axum or tokio; the worker never on burn or axum; the API,
//! the prediction crate, the offline tools and the benches never on OpenCV or ONNX
//! Runtime; and every module says what it is for.

use std::collections::BTreeSet;
use std::process::Command;

/// The names of every crate in the normal (non-dev, non-build) dependency tree of `pkg`.
fn normal_deps(pkg: &str) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "-p",
            pkg,
            "-e",
            "normal",
            "--prefix",
            "none",
            "--format",
            "{p}",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("running cargo tree");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

fn assert_free_of(pkg: &str, forbidden: &[&str]) {
    let deps = normal_deps(pkg);
    assert!(
        deps.contains(pkg),
        "cargo tree of {pkg} did not list {pkg} itself: {deps:?}"
    );
    let found: Vec<&&str> = forbidden.iter().filter(|f| deps.contains(**f)).collect();
    assert!(
        found.is_empty(),
        "{pkg} must not depend on {found:?} (see ARCHITECTURE.md)"
    );
}

#[test]
fn core_knows_nothing_of_video_models_http_or_tokio() {
    assert_free_of(
        "urbanflow",
        &[
            "opencv",
            "opencv-sys",
            "ort",
            "ort-sys",
            "axum",
            "hyper",
            "tower-http",
            "tokio",
            "burn",
        ],
    );
}

#[test]
fn the_worker_never_builds_the_prediction_networks_or_the_server() {
    assert_free_of(
        "urbanflow-ingest",
        &["burn", "urbanflow-predict", "axum", "urbanflow-api"],
    );
}

#[test]
fn prediction_knows_nothing_of_video_models_or_http() {
    assert_free_of(
        "urbanflow-predict",
        &["opencv", "opencv-sys", "ort", "ort-sys", "axum", "hyper"],
    );
}

#[test]
fn the_offline_tools_and_the_benches_never_link_opencv() {
    for pkg in ["urbanflow-cli", "urbanflow-bench"] {
        assert_free_of(pkg, &["opencv", "opencv-sys", "ort", "ort-sys"]);
    }
}

#[test]
fn api_never_links_opencv() {
    assert_free_of("urbanflow-api", &["opencv", "opencv-sys", "ort", "ort-sys"]);
}

#[test]
fn the_check_sees_what_ingest_and_predict_link() {
    // Guards the check itself: if cargo tree's output changed shape, this fails first.
    let deps = normal_deps("urbanflow-ingest");
    assert!(deps.contains("opencv") && deps.contains("ort"), "{deps:?}");
    assert!(normal_deps("urbanflow-predict").contains("burn"));
}

/// Every module opens with a `//!` line that says what it is for.
#[test]
fn every_module_says_what_it_is_for() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut missing = Vec::new();
    for dir in [
        "src",
        "ingest/src",
        "api/src",
        "predict/src",
        "cli/src",
        "bench/src",
    ] {
        visit(&root.join(dir), &mut |p| {
            let text = std::fs::read_to_string(p).unwrap();
            if !text.trim_start().starts_with("//!") && !p.ends_with("tests.rs") {
                missing.push(p.display().to_string());
            }
        });
    }
    assert!(
        missing.is_empty(),
        "modules without a //! line: {missing:?}"
    );
}

fn visit(dir: &std::path::Path, f: &mut dyn FnMut(&std::path::Path)) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            visit(&p, f);
        } else if p.extension().is_some_and(|x| x == "rs") {
            f(&p);
        }
    }
}
