//! `urbanflow-api`: serves an UrbanFlow database over HTTP.

use anyhow::{Context, Result};
use clap::Parser;
use std::net::SocketAddr;
use urbanflow::cli::{DataDirArgs, DbArgs, LogFormat, init_logging};
use urbanflow::store::Store;
use urbanflow_api::{AppState, app};

#[derive(Parser)]
#[command(name = "urbanflow-api", version, about = "UrbanFlow HTTP API")]
struct Cli {
    #[command(flatten)]
    db: DbArgs,
    #[command(flatten)]
    data: DataDirArgs,
    /// Memory for answers kept until the recordings change, MiB (0 = no cache).
    #[arg(long, default_value_t = 256)]
    cache_mib: usize,
    #[arg(long, default_value = "127.0.0.1:8080")]
    listen: SocketAddr,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    init_logging(LogFormat::Text);
    match run(Cli::parse()).await {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

async fn run(cli: Cli) -> Result<()> {
    let (db, data_dir) = (cli.db.db, cli.data.data_dir);
    let store = Store::open_read_only(&db).await?;
    let listener = tokio::net::TcpListener::bind(cli.listen)
        .await
        .with_context(|| format!("binding {}", cli.listen))?;
    let addr = listener.local_addr()?;
    tracing::info!(%addr, db = %db.display(), data_dir = %data_dir.display(), "serving");
    println!(
        "UrbanFlow API on http://{addr}/api/v1/recordings (OpenAPI: http://{addr}/api/openapi.json)"
    );
    let state = AppState::with_cache(store, data_dir, cli.cache_mib * 1024 * 1024);
    // The newest prediction model, now rather than at the first request; without one the
    // prediction endpoints answer 503 until `urbanflow train` records one.
    match state.models.current(&state.store).await {
        Ok(m) => tracing::info!(model = %m.meta.version, "prediction model ready"),
        Err(e) => tracing::warn!(reason = %e, "no prediction model"),
    }
    tokio::spawn(urbanflow_api::cache::watch_generation(state.clone()));
    axum::serve(listener, app(state))
        .with_graceful_shutdown(async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await?;
    Ok(())
}
