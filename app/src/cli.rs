//! The command line: `groundstation sim SCENE --headless [--json]` and its overrides.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::{Parser, Subcommand, ValueEnum};
use link::Scene;

use crate::report::Report;
use crate::runner::{run_scene, RunOptions, TraceSample};

/// Ground station for teleoperated quadrotors with the SEPF collision-avoidance assist.
#[derive(Debug, Parser)]
#[command(name = "groundstation", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Commands,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Commands {
    /// Fly a scene in the internal simulator.
    Sim(SimArgs),
}

/// `groundstation sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// The scene file (TOML, see spec/scenes.md).
    pub scene: PathBuf,
    /// Run without a window, faster than real time, with the scene's scripted operator.
    #[arg(long)]
    pub headless: bool,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Override the scene's `[assist] enabled`.
    #[arg(long, value_enum)]
    pub assist: Option<OnOff>,
    /// Override which SEPFs the static case uses.
    #[arg(long, value_enum)]
    pub directions: Option<DirectionsArg>,
    /// Override how per-point vectors are combined.
    #[arg(long, value_enum)]
    pub combine: Option<CombineArg>,
    /// Also write every control cycle (time, position, velocity, V_in, V_ref) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trace: Option<PathBuf>,
}

/// `on` / `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

/// [`assist::Directions`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DirectionsArg {
    /// Command and motion directions.
    Both,
    /// Command direction only.
    Command,
    /// Motion direction only.
    Motion,
}

/// [`assist::Combine`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CombineArg {
    /// Per-axis max positive + min negative.
    MaxMin,
    /// Sum.
    Sum,
    /// Mean.
    Mean,
}

impl SimArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            assist: self.assist.map(|a| a == OnOff::On),
            directions: self.directions.map(|d| match d {
                DirectionsArg::Both => assist::Directions::Both,
                DirectionsArg::Command => assist::Directions::Command,
                DirectionsArg::Motion => assist::Directions::Motion,
            }),
            combine: self.combine.map(|c| match c {
                CombineArg::MaxMin => assist::Combine::MaxMin,
                CombineArg::Sum => assist::Combine::Sum,
                CombineArg::Mean => assist::Combine::Mean,
            }),
        }
    }
}

/// Parses `args` (program name first) and runs the command, writing results to `out`.
pub fn run(args: impl IntoIterator<Item = OsString>, out: &mut dyn Write) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(args)?;
    match cli.command {
        Commands::Sim(args) => sim(&args, out),
    }
}

fn sim(args: &SimArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let scene = Scene::load(&args.scene)?;
    if !args.headless {
        bail!("the desktop console is not built yet; run with --headless");
    }
    tracing::info!(scene = %scene.name, file = %args.scene.display(), "running headless");
    let run = run_scene(&scene, &args.scene, &args.options())?;
    if let Some(path) = &args.trace {
        write_trace(&run.trace, path).with_context(|| format!("{}: writing the trace", path.display()))?;
    }
    if args.json {
        serde_json::to_writer_pretty(&mut *out, &run.report).context("writing the report")?;
        writeln!(out)?;
    } else {
        write_summary(&run.report, out)?;
    }
    Ok(())
}

fn write_trace(trace: &[TraceSample], path: &Path) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,vin_x,vin_y,vin_z,vref_x,vref_y,vref_z")?;
    for s in trace {
        let (p, v, c, r) = (s.position_m, s.velocity_mps, s.command_mps, s.reference_mps);
        writeln!(
            w,
            "{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
            s.time_s, p.x, p.y, p.z, v.x, v.y, v.z, c.x, c.y, c.z, r.x, r.y, r.z
        )?;
    }
    w.flush()
}

fn write_summary(r: &Report, out: &mut dyn Write) -> anyhow::Result<()> {
    let [x, y, z] = r.final_position;
    writeln!(out, "scene           {}", r.scene)?;
    writeln!(
        out,
        "assist          {} (directions {}, combine {})",
        if r.assist { "on" } else { "off" },
        r.directions,
        r.combine
    )?;
    match r.first_collision_s {
        Some(t) => writeln!(out, "collided        yes, first at {t:.2} s")?,
        None => writeln!(out, "collided        no")?,
    }
    writeln!(out, "min clearance   {:.3} m ({})", r.min_clearance_m, r.closest)?;
    writeln!(out, "final position  [{x:.2}, {y:.2}, {z:.2}] m, speed {:.2} m/s", r.final_speed_mps)?;
    writeln!(out, "path length     {:.2} m over {:.1} s", r.path_length_m, r.duration_s)?;
    writeln!(out, "tracking error  {:.3} m/s mean |v - V_in|", r.mean_tracking_error_mps)?;
    writeln!(
        out,
        "assist step     {:.1} us mean, {:.1} us p99, {:.0} points",
        r.assist_mean_us, r.assist_p99_us, r.points_per_step
    )?;
    writeln!(out, "speed           {:.0}x real time", r.realtime_factor)?;
    Ok(())
}
