//! `urbanflow db`: create or migrate a database, and show its schema version and
//! recordings.

use anyhow::Result;
use clap::Subcommand;
use urbanflow::cli::DbArgs;
use urbanflow::store::{Store, schema_version_known};

/// `urbanflow db`: database maintenance.
#[derive(clap::Args)]
pub struct DbCommand {
    #[command(subcommand)]
    action: DbAction,
}

#[derive(Subcommand)]
enum DbAction {
    /// Create the database if needed and apply pending migrations.
    Migrate(MigrateArgs),
    /// Schema version and the recordings in the database.
    Info(InfoArgs),
}

/// `urbanflow db migrate`.
#[derive(clap::Args)]
struct MigrateArgs {
    #[command(flatten)]
    db: DbArgs,
}

/// `urbanflow db info`.
#[derive(clap::Args)]
struct InfoArgs {
    #[command(flatten)]
    db: DbArgs,
    #[arg(long)]
    json: bool,
}

impl DbCommand {
    pub fn run(self) -> Result<()> {
        async_io::block_on(async {
            match self.action {
                DbAction::Migrate(args) => migrate(args).await,
                DbAction::Info(args) => info(args).await,
            }
        })
    }
}

async fn migrate(args: MigrateArgs) -> Result<()> {
    let db = &args.db.db;
    let store = Store::open(db).await?;
    println!(
        "{}: schema version {}",
        db.display(),
        store.schema_version().await?
    );
    store.close().await;
    Ok(())
}

async fn info(args: InfoArgs) -> Result<()> {
    let db = &args.db.db;
    let store = Store::open_read_only(db).await?;
    let recordings = store.list_recordings().await?;
    if args.json {
        let v = serde_json::json!({
            "schema_version": store.schema_version().await?,
            "recordings": recordings,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: schema version {} (this build: {})",
            db.display(),
            store.schema_version().await?,
            schema_version_known()
        );
        for r in recordings {
            println!(
                "  #{:<4} {:<24} site {:<16} {:>7.1} s  {:>5} tracks  {:>4} pairs",
                r.id, r.name, r.site, r.duration_s, r.n_tracks, r.n_pairs
            );
        }
    }
    Ok(())
}
