//! `groundstation replay LOG`: the console on a flight log, or with `--json` the headless
//! what-if over it.

use std::io::Write;
use std::path::PathBuf;

use super::{parse, WindowArgs};
use crate::console::replay::ReplayOptions;
use crate::log::reader::Log;
use crate::log::whatif;

/// `groundstation replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The log.
    pub log: PathBuf,
    /// Re-run the assist with this setting changed (an `[assist]` key of a scene file, e.g.
    /// `safety_distance_m=0.5`); repeatable.
    #[arg(long = "what-if", value_name = "KEY=VALUE", value_parser = parse::key_value)]
    pub what_if: Vec<(String, String)>,
    /// Print the what-if's summary as one JSON object (headless).
    #[arg(long)]
    pub json: bool,
    /// The window.
    #[command(flatten)]
    pub window: WindowArgs,
    /// The live view: the log streamed as the player passes it, Foxglove's playback bar
    /// driving the player.
    #[command(flatten)]
    pub live: super::LiveArgs,
}

impl ReplayArgs {
    /// Replays the log.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        if self.json && self.live.foxglove.is_some() {
            return Err(super::usage(
                "--foxglove streams the replay in the console's window; --json runs what-if without one",
            ));
        }
        if self.json {
            let log = Log::open(&self.log)?;
            let (_, report) = whatif::run(&log, &self.what_if)?;
            writeln!(out, "{}", serde_json::to_string(&report)?)?;
            return Ok(());
        }
        let report = crate::console::replay::run(ReplayOptions {
            log: self.log.clone(),
            overrides: self.what_if.clone(),
            width: self.window.width,
            height: self.window.height,
            exit_after_s: self.window.exit_after,
            screenshot: self.window.screenshot.clone(),
            stats: self.window.stats(),
            live: self.live.options(),
        })?;
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
        Ok(())
    }
}
