//! `urbanflow export`: recordings written in a benchmark format into a folder.

use anyhow::{Context, Result};
use std::path::PathBuf;
use urbanflow::cli::{DataDirArgs, DbArgs};
use urbanflow::export::{DirSink, ExportFormat, export};
use urbanflow::store::Store;
use urbanflow::types::RecordingId;

/// `urbanflow export`.
#[derive(clap::Args)]
pub struct ExportCommand {
    /// ngsim, highd, ind, parquet or csv.
    #[arg(long)]
    format: ExportFormat,
    /// Recording ids (repeat or comma-separate); all recordings when omitted.
    #[arg(long, value_delimiter = ',')]
    recording: Vec<i64>,
    #[command(flatten)]
    db: DbArgs,
    #[command(flatten)]
    data_dir: DataDirArgs,
    /// Folder the files are written into (created when missing).
    #[arg(long)]
    out: PathBuf,
}

impl ExportCommand {
    pub fn run(self) -> Result<()> {
        async_io::block_on(self.export())
    }

    async fn export(self) -> Result<()> {
        let store = Store::open_read_only(&self.db.db).await?;
        let ids: Vec<RecordingId> = if self.recording.is_empty() {
            store
                .list_recordings()
                .await?
                .into_iter()
                .map(|r| r.id)
                .collect()
        } else {
            self.recording.into_iter().map(RecordingId).collect()
        };
        let out = &self.out;
        let mut sink = DirSink::new(out)
            .with_context(|| format!("creating the output folder {}", out.display()))?;
        let started = std::time::Instant::now();
        let format = self.format;
        export(&store, &ids, format, &self.data_dir.data_dir, &mut sink).await?;
        for path in &sink.written {
            let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
            println!("{:>12} bytes  {}", bytes, path.display());
        }
        eprintln!(
            "exported {} recording(s) as {format} in {:.2} s",
            ids.len(),
            started.elapsed().as_secs_f64()
        );
        store.close().await;
        Ok(())
    }
}
