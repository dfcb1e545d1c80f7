//! `urbanflow models`: the prediction models recorded in a database, and whether this
//! build loads the newest (the one the API serves).

use anyhow::Result;
use urbanflow::cli::DbArgs;
use urbanflow::store::Store;
use urbanflow_predict::bundle;

/// `urbanflow models`.
#[derive(clap::Args)]
pub struct ModelsCommand {
    #[command(flatten)]
    db: DbArgs,
    /// Fail (exit status 1) unless there is a newest model and this build loads it.
    #[arg(long)]
    check: bool,
}

impl ModelsCommand {
    pub fn run(self) -> Result<()> {
        async_io::block_on(self.list())
    }

    async fn list(self) -> Result<()> {
        let db = &self.db.db;
        let store = Store::open_read_only(db).await?;
        let rows = store.list_models().await?;
        let newest = store.newest_model().await?;
        store.close().await;
        for r in &rows {
            println!(
                "{:>4}  {}  created {}  by {}  {}",
                r.id, r.version, r.created_at, r.tool_version, r.file_path
            );
        }
        let Some((row, bytes)) = newest else {
            println!("no prediction model in {}", db.display());
            anyhow::ensure!(!self.check, "no prediction model in {}", db.display());
            return Ok(());
        };
        match bundle::from_bytes(&bytes, &format!("model {}", row.version)) {
            Ok(_) => println!("the newest, {}, is the one served", row.version),
            Err(e) if self.check => return Err(e.into()),
            Err(e) => println!("the newest cannot be served: {e}"),
        }
        Ok(())
    }
}
