//! Finding and loading the ONNX Runtime shared library (loaded at run time: the `ort`
//! crate is built with `load-dynamic`, and nothing is downloaded at build time).
//!
//! Search order: `ORT_DYLIB_PATH`; next to the executable (and its `lib/`); the project's
//! cache that `scripts/setup.sh` fills from the PyPI wheel (`.cache/onnxruntime/`),
//! looked up from the working directory and from the source tree this binary was built
//! from; the system library directories.

use std::path::{Path, PathBuf};

/// The runtime version the `ort` bindings are built against (feature `api-31`).
pub const ORT_VERSION: &str = "1.31.1";
const LIB_NAMES: &[&str] = &[
    "libonnxruntime.so.1.31.1",
    "libonnxruntime.so.1",
    "libonnxruntime.so",
];

/// Where the library was looked for, for the error message.
#[derive(Debug, thiserror::Error)]
pub enum OrtError {
    #[error(
        "ONNX Runtime {ORT_VERSION} not found (looked in: {}); run scripts/setup.sh or set ORT_DYLIB_PATH",
        .0.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
    )]
    NotFound(Vec<PathBuf>),
    #[error("ORT_DYLIB_PATH={0} does not exist")]
    EnvPathMissing(PathBuf),
    #[error("loading ONNX Runtime from {path}: {message}")]
    Load { path: PathBuf, message: String },
}

fn candidate_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(d) = std::env::current_exe()
        .ok()
        .as_deref()
        .and_then(Path::parent)
    {
        dirs.push(d.to_path_buf());
        dirs.push(d.join("lib"));
    }
    let cache = Path::new(".cache").join("onnxruntime");
    if let Ok(cwd) = std::env::current_dir() {
        for a in cwd.ancestors().take(4) {
            dirs.push(a.join(&cache));
        }
    }
    let src_root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    dirs.push(src_root.join(&cache));
    dirs.push(PathBuf::from("/usr/local/lib"));
    dirs.push(PathBuf::from("/usr/lib/x86_64-linux-gnu"));
    dirs.push(PathBuf::from("/usr/lib"));
    dirs
}

/// The path of the ONNX Runtime library this process should load.
pub fn locate() -> Result<PathBuf, OrtError> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(OrtError::EnvPathMissing(p))
        };
    }
    let dirs = candidate_dirs();
    for d in &dirs {
        for name in LIB_NAMES {
            let p = d.join(name);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(OrtError::NotFound(dirs))
}

/// Loads the runtime once per process and returns the environment for sessions.
pub fn environment() -> Result<&'static ort::environment::Environment, OrtError> {
    static ENV: std::sync::OnceLock<Result<(PathBuf, ort::environment::Environment), String>> =
        std::sync::OnceLock::new();
    let path = locate()?;
    let entry = ENV.get_or_init(|| {
        let builder = ort::init_from(&path).map_err(|e| e.to_string())?;
        let env = builder
            .with_name("urbanflow")
            .build()
            .map_err(|e| e.to_string())?;
        Ok((path.clone(), env))
    });
    match entry {
        Ok((_, env)) => Ok(env),
        Err(message) => Err(OrtError::Load {
            path,
            message: message.clone(),
        }),
    }
}

/// The loaded runtime's build description (for `urbanflow-ingest doctor`).
pub fn describe() -> Result<String, OrtError> {
    let path = locate()?;
    environment()?;
    Ok(format!("{} ({})", path.display(), ort::info()))
}
