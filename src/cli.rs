//! What every UrbanFlow binary shares on its command line: the argument groups for the
//! database and the data directory (with their one default each), and the set-up of
//! the logs.

use std::io::IsTerminal;
use std::path::PathBuf;

/// The database every binary opens unless told otherwise.
pub const DEFAULT_DB_PATH: &str = "data/urbanflow.db";

/// The data directory (background images, Parquet files, per recording) unless told
/// otherwise.
pub const DEFAULT_DATA_DIR: &str = "data";

/// `--db PATH`: the SQLite database of the dataset.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct DbArgs {
    /// The SQLite database of the dataset.
    #[arg(long, default_value = DEFAULT_DB_PATH)]
    pub db: PathBuf,
}

/// `--data-dir DIR`: where each recording's files live (`DIR/recording=<id>/`).
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct DataDirArgs {
    /// Where each recording's files live (`DIR/recording=<id>/`: the background image,
    /// the Parquet files).
    #[arg(long, default_value = DEFAULT_DATA_DIR)]
    pub data_dir: PathBuf,
}

/// How the logs are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// Compact lines on a terminal, JSON lines otherwise (for log collectors).
    ByTerminal,
    /// Plain text lines.
    Text,
}

/// Logs on stderr at `info` (`RUST_LOG` overrides), in `format`. Call once, first thing.
pub fn init_logging(format: LogFormat) {
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    let fmt = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    match format {
        LogFormat::ByTerminal if std::io::stderr().is_terminal() => fmt.compact().init(),
        LogFormat::ByTerminal => fmt.json().init(),
        LogFormat::Text => fmt.init(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Tool {
        #[command(flatten)]
        db: DbArgs,
        #[command(flatten)]
        data: DataDirArgs,
    }

    #[test]
    fn the_groups_default_to_the_data_folder_and_take_a_path() {
        let t = Tool::parse_from(["tool"]);
        assert_eq!(t.db.db, PathBuf::from(DEFAULT_DB_PATH));
        assert_eq!(t.data.data_dir, PathBuf::from(DEFAULT_DATA_DIR));
        let t = Tool::parse_from(["tool", "--db", "x.db", "--data-dir", "d"]);
        assert_eq!((t.db.db, t.data.data_dir), ("x.db".into(), "d".into()));
    }
}
