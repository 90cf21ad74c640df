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
    Safety(Box<SafetyArgs>),
    /// Joins the parts of a sharded `bench safety` run into its summary.
    Merge(MergeArgs),
    /// Chooses each mode's free parameters on a tuning seed by one rule for all.
    Tune(TuneArgs),
    /// The MAVLink link's latency on loopback: a changed command to its setpoint's arrival,
    /// against a bare datagram in the same run.
    LinkLatency(LinkLatencyArgs),
}

/// `groundstation bench link-latency`.
#[derive(Debug, clap::Args)]
pub struct LinkLatencyArgs {
    /// Samples of each.
    #[arg(long, default_value_t = 1000, value_parser = parse::count)]
    pub samples: u64,
}

/// `groundstation bench merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The parts, written by `bench safety --shard K/N --out PART.json`.
    #[arg(required = true, value_name = "PART.json")]
    pub parts: Vec<PathBuf>,
    /// Also write the summaries as JSON (as an unsharded `bench safety --out` does).
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
}

/// `groundstation bench tune`.
#[derive(Debug, clap::Args)]
pub struct TuneArgs {
    /// Flights per setting.
    #[arg(long, default_value_t = 500, value_parser = parse::count)]
    pub flights: u64,
    /// The tuning seed (report the benchmark on another).
    #[arg(long, default_value_t = 2)]
    pub seed: u64,
    /// Worker threads; the machine's cores by default.
    #[arg(long, value_parser = parse::threads)]
    pub jobs: Option<usize>,
    /// Also write every setting's summary and the choices as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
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
    /// Also write the summaries as JSON; with `--shard`, the part to merge (every flight's
    /// numbers).
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Also write each mode's worst flights as scene files into this folder.
    #[arg(long, value_name = "DIR", conflicts_with = "shard")]
    pub export: Option<PathBuf>,
    /// Fly only the K-th of N disjoint slices of the flights, for `bench merge` (needs `--out`).
    #[arg(long, value_name = "K/N", value_parser = parse::shard, requires = "out")]
    pub shard: Option<safety::Shard>,
    /// Fly only these flights of the run (their indices, comma-separated: `bench-SEED-INDEX-...`
    /// names them), as a run of any length flies them; `--flights` is then not used.
    #[arg(long = "flight", value_name = "INDEX", value_delimiter = ',', conflicts_with = "shard")]
    pub only: Vec<u64>,
    /// Set an `[assist]` number on every flight of every mode (repeatable), as `KEY=VALUE`.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse::assist_number)]
    pub overrides: Vec<(String, f64)>,
    /// Sensor classes to fly every mode with (comma-separated); all by default.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub sensors: Vec<crate::bench::generate::SensorClass>,
    /// Fly with the hazard memory, on the latest scan only, or both (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "on")]
    pub memory: Vec<Switch>,
    /// Keep a floor at the downward rangefinder's reading (`[assist] ground_floor`), without,
    /// or both (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "on")]
    pub ground_floor: Vec<Switch>,
    /// Fit the vehicle with a 6 m upward rangefinder, whose reading the guards keep a ceiling
    /// at (`[assist] overhead_ceiling`), without (the default), or both (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "off")]
    pub upward_rangefinder: Vec<Switch>,
}

/// `--memory`, `--ground-floor` and `--upward-rangefinder`: on or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Switch {
    /// On (the default).
    On,
    /// Off.
    Off,
}

impl BenchCommand {
    /// Runs the benchmark.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        match self {
            Self::Safety(args) => args.run(out),
            Self::Merge(args) => args.run(out),
            Self::Tune(args) => args.run(out),
            Self::LinkLatency(args) => {
                let report = crate::bench::latency::run(args.samples as usize)?;
                let row = |name: &str, l: &crate::bench::latency::Latency| {
                    format!("{name:<28} {:>7} {:>9.3} {:>9.3} {:>9.3}", l.samples, l.p50_ms, l.p99_ms, l.max_ms)
                };
                writeln!(out, "{:<28} {:>7} {:>9} {:>9} {:>9}", "loopback", "samples", "p50 ms", "p99 ms", "max ms")?;
                writeln!(out, "{}", row("command -> SET_POSITION_TARGET", &report.setpoint))?;
                writeln!(out, "{}", row("bare datagram", &report.bare_datagram))?;
                writeln!(out, "p99 ratio (setpoint / bare): {:.2}", report.p99_ratio)?;
                Ok(())
            }
        }
    }
}

impl SafetyArgs {
    /// Flies the benchmark and prints its table.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let modes: Vec<assist::AssistMode> = if self.modes.is_empty() {
            [
                ModeArg::None,
                ModeArg::Sepf,
                ModeArg::Guard,
                ModeArg::SepfGuard,
                ModeArg::Px4Cp,
                ModeArg::Cbf,
                ModeArg::Hocbf,
            ]
            .map(Into::into)
            .to_vec()
        } else {
            self.modes.iter().copied().map(Into::into).collect()
        };
        let sensors = if self.sensors.is_empty() {
            crate::bench::generate::SensorClass::ALL.to_vec()
        } else {
            self.sensors.clone()
        };
        let mut settings = Vec::new();
        for &sensor in &sensors {
            for &memory in &self.memory {
                for &floor in &self.ground_floor {
                    for &upward in &self.upward_rangefinder {
                        for &mode in &modes {
                            settings.push(safety::Setting {
                                mode,
                                overrides: self.overrides.iter().cloned().collect(),
                                sensor,
                                memory: memory == Switch::On,
                                ground_floor: floor == Switch::On,
                                upward_rangefinder: upward == Switch::On,
                            });
                        }
                    }
                }
            }
        }
        let jobs = jobs(self.jobs);
        let started = std::time::Instant::now();
        if let Some(shard) = self.shard {
            let part = safety::fly_part(self.flights, self.seed, &settings, jobs, shard)?;
            let path = self.out.as_ref().context("--shard needs --out PART.json")?;
            write_json(path, &part)?;
            writeln!(
                out,
                "shard {shard} of {} flights per mode, seed {}: {} flights per mode in {}, {:.1} s",
                self.flights,
                self.seed,
                part.settings.first().map_or(0, |s| s.flights.len()),
                path.display(),
                started.elapsed().as_secs_f64()
            )?;
            return Ok(());
        }
        let summaries = if self.only.is_empty() {
            safety::run(self.flights, self.seed, &settings, jobs)?
        } else {
            safety::run_flights(self.seed, &self.only, &settings, jobs)?
        };
        if let Some(path) = &self.out {
            write_json(path, &summaries)?;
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
            summaries.first().map_or(0, |s| s.flights),
            self.seed,
            jobs,
            started.elapsed().as_secs_f64()
        )?;
        Ok(())
    }
}

fn jobs(requested: Option<usize>) -> usize {
    requested.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
}

fn write_json(path: &std::path::Path, value: &impl serde::Serialize) -> anyhow::Result<()> {
    std::fs::write(path, serde_json::to_string_pretty(value)?).with_context(|| format!("{}: writing", path.display()))
}

impl MergeArgs {
    /// Reads the parts, merges them and prints the table.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let mut parts = Vec::new();
        for path in &self.parts {
            let text = std::fs::read_to_string(path).with_context(|| format!("{}: reading", path.display()))?;
            let part: safety::Part = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a part written by `bench safety --shard`", path.display()))?;
            parts.push((path.display().to_string(), part));
        }
        let whole = safety::merge(&parts)?;
        let summaries = safety::summarise(&whole)?;
        if let Some(path) = &self.out {
            write_json(path, &summaries)?;
        }
        write!(out, "{}", safety::markdown(&summaries))?;
        writeln!(out, "\n{} flights per mode, seed {}, merged from {} parts", whole.flights, whole.seed, parts.len())?;
        Ok(())
    }
}

impl TuneArgs {
    /// Flies the grids and prints every setting and the choices.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let started = std::time::Instant::now();
        let tuning = crate::bench::tune::tune(self.flights, self.seed, jobs(self.jobs))?;
        if let Some(path) = &self.out {
            write_json(path, &tuning)?;
        }
        write!(out, "{}", safety::markdown(&tuning.summaries))?;
        writeln!(out, "\nChosen (fewest collisions, then fewest flights > 5 cm inside d_s, then most progress):\n")?;
        for (mode, overrides) in &tuning.chosen {
            let values: Vec<String> = overrides.iter().map(|(k, v)| format!("{k} = {v}")).collect();
            writeln!(out, "- {mode}: {}", values.join(", "))?;
        }
        writeln!(
            out,
            "\n{} flights per setting, seed {}, {:.1} s",
            self.flights,
            self.seed,
            started.elapsed().as_secs_f64()
        )?;
        Ok(())
    }
}
