//! `groundstation bench safety`: random scenes and adversarial pilots under every assist mode.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;
use clap::Subcommand;

use super::{parse, ModeArg};
use crate::bench::safety;

/// `groundstation bench`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Random scenes and adversarial pilots under every assist mode: collisions and more.
    Safety(SafetyArgs),
}

/// `groundstation bench safety`.
#[derive(Debug, clap::Args)]
pub struct SafetyArgs {
    /// Flights per mode.
    #[arg(long, default_value_t = 1000, value_parser = parse::count)]
    pub flights: u64,
    /// Seed of the scene and pilot generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Modes to fly (comma-separated); all by default.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub modes: Vec<ModeArg>,
    /// Worker threads; the machine's cores by default.
    #[arg(long, value_parser = parse::threads)]
    pub jobs: Option<usize>,
    /// Also write the summaries as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Also write each mode's worst flights as scene files into this folder.
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
}

impl BenchCommand {
    /// Runs the benchmark.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        match self {
            Self::Safety(args) => args.run(out),
        }
    }
}

impl SafetyArgs {
    /// Flies the benchmark and prints its table.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let modes: Vec<assist::AssistMode> = if self.modes.is_empty() {
            [ModeArg::None, ModeArg::Sepf, ModeArg::SepfGuard, ModeArg::Px4Cp, ModeArg::Cbf].map(Into::into).to_vec()
        } else {
            self.modes.iter().copied().map(Into::into).collect()
        };
        let jobs = self.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
        let started = std::time::Instant::now();
        let summaries = safety::run(self.flights, self.seed, &modes, jobs)?;
        if let Some(path) = &self.out {
            std::fs::write(path, serde_json::to_string_pretty(&summaries)?)
                .with_context(|| format!("{}: writing the summaries", path.display()))?;
        }
        if let Some(dir) = &self.export {
            for path in safety::export_worst(&summaries, self.seed, dir)? {
                tracing::info!(file = %path.display(), "worst flight written");
            }
        }
        write!(out, "{}", safety::markdown(&summaries))?;
        writeln!(
            out,
            "\n{} flights per mode, seed {}, {} threads, {:.1} s",
            self.flights,
            self.seed,
            jobs,
            started.elapsed().as_secs_f64()
        )?;
        Ok(())
    }
}
