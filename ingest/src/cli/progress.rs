//! What every command shares around the work: progress bars on a terminal (nothing
//! otherwise: the logs carry the news there), the async runtime for the stages that
//! talk to the database, and printing a report as JSON or as its table.

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// A progress bar counting some unit, shown on a terminal only.
pub struct Bar(Option<ProgressBar>);

impl Bar {
    /// A bar for `what`, counting `unit`s.
    pub fn new(what: &str, unit: &str) -> Bar {
        if !std::io::stderr().is_terminal() {
            return Bar(None);
        }
        let b = ProgressBar::new(0);
        let template = format!(
            "{{spinner}} {what} [{{bar:40}}] {{pos}}/{{len}} {unit} {{per_sec}} eta {{eta}} {{msg}}"
        );
        b.set_style(ProgressStyle::with_template(&template).expect("valid template"));
        Bar(Some(b))
    }

    /// A bar counting frames.
    pub fn frames(what: &str) -> Bar {
        Bar::new(what, "frames")
    }

    /// `done` of `total` (the total grows to `done` if it was short).
    pub fn update(&self, done: u64, total: u64) {
        if let Some(b) = &self.0 {
            b.set_length(total.max(done));
            b.set_position(done);
        }
    }

    pub fn message(&self, msg: String) {
        if let Some(b) = &self.0 {
            b.set_message(msg);
        }
    }

    pub fn finish(self) {
        if let Some(b) = self.0 {
            b.finish_and_clear();
        }
    }
}

/// One bar per stage of a multi-stage run, each replaced by the next stage's.
#[derive(Default)]
struct StageBars {
    current: Option<(String, Bar)>,
}

impl StageBars {
    fn update(&mut self, stage: &str, done: u64, total: u64) {
        if self.current.as_ref().is_none_or(|(s, _)| s != stage) {
            self.finish();
            self.current = Some((stage.to_string(), Bar::frames(stage)));
        }
        if let Some((_, b)) = &self.current {
            b.update(done, total);
        }
    }

    fn finish(&mut self) {
        if let Some((_, b)) = self.current.take() {
            b.finish();
        }
    }
}

/// Runs `f` with a progress callback `(stage, done, total)` that shows one bar per stage.
pub fn with_stage_bars<T>(f: impl FnOnce(&mut dyn FnMut(&str, u64, u64)) -> T) -> T {
    let mut bars = StageBars::default();
    let out = f(&mut |stage, done, total| bars.update(stage, done, total));
    bars.finish();
    out
}

/// Which async runtime a command needs.
#[derive(Debug, Clone, Copy)]
pub enum Runtime {
    /// One thread: a command whose own stages run on it.
    CurrentThread,
    /// Worker threads beside the blocking stages (the batch's heartbeat runs while a
    /// video is processed on a blocking thread).
    MultiThread { workers: usize },
}

/// Runs `future` to completion on a new runtime of `kind`.
pub fn block_on<F: std::future::Future>(kind: Runtime, future: F) -> Result<F::Output> {
    let rt = match kind {
        Runtime::CurrentThread => tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?,
        Runtime::MultiThread { workers } => tokio::runtime::Builder::new_multi_thread()
            .worker_threads(workers)
            .enable_all()
            .build()?,
    };
    Ok(rt.block_on(future))
}

/// Prints a report as pretty JSON or as its table.
pub fn print_report<T: serde::Serialize>(
    json: bool,
    report: &T,
    table: fn(&T) -> String,
) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print!("{}", table(report));
    }
    Ok(())
}
