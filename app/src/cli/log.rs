//! `groundstation log info LOG`: what a flight log holds.

use std::io::Write;
use std::path::PathBuf;

use clap::Subcommand;

use crate::log::info;
use crate::log::reader::Log;

/// `groundstation log`.
#[derive(Debug, Subcommand)]
pub enum LogCommand {
    /// Duration, topics, message counts, interventions, failsafes, clearance and collisions.
    Info(LogInfoArgs),
}

/// `groundstation log info`.
#[derive(Debug, clap::Args)]
pub struct LogInfoArgs {
    /// The log.
    pub log: PathBuf,
    /// Print it as one JSON object.
    #[arg(long)]
    pub json: bool,
}

impl LogCommand {
    /// Runs the log subcommand.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        match self {
            Self::Info(args) => args.run(out),
        }
    }
}

impl LogInfoArgs {
    /// Prints the summary.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let log = Log::open(&self.log)?;
        let summary = info::info(&log);
        if self.json {
            writeln!(out, "{}", serde_json::to_string_pretty(&summary)?)?;
        } else {
            info::write_text(&summary, out)?;
        }
        Ok(())
    }
}
