//! Checks that the viewer's third-party assets are installed (`npm ci` in `api/web`, which
//! `scripts/setup.sh` runs) and tells the compiler where they are, so that
//! `routes/viewer.rs` embeds them and the server stays one file to deploy.

use std::path::PathBuf;

fn main() {
    let web = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("web");
    let uplot = web.join("node_modules/uplot/dist");
    for f in ["uPlot.iife.min.js", "uPlot.min.css"] {
        if !uplot.join(f).is_file() {
            panic!(
                "the viewer's asset {} is missing: run `bash scripts/setup.sh` \
                 (or `npm ci` in api/web) before building urbanflow-api",
                uplot.join(f).display()
            );
        }
    }
    println!("cargo:rustc-env=URBANFLOW_UPLOT_DIST={}", uplot.display());
    for f in ["index.html", "app.js", "style.css", "package-lock.json"] {
        println!("cargo:rerun-if-changed={}", web.join(f).display());
    }
    println!("cargo:rerun-if-changed={}", uplot.display());
}
