//! `groundstation sim SCENE`: a scene flown headless, faster than real time, and its report.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clap::ValueEnum;
use link::Scene;

use super::{parse, LiveArgs, ModeArg, OnOff};
use crate::headless::{fly_recorded, Report, RunOptions, TraceSample};
use crate::log::recorder::Recorder;

/// `groundstation sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// The scene file (TOML, see spec/scenes.md).
    pub scene: PathBuf,
    /// Headless, with the scene's scripted operator (the only way `sim` runs; the flag is kept
    /// for the scripts that pass it).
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
    /// Override the assist mode: the thesis's method as printed, or with our guards.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Also write every control cycle (time, position, velocity, V_in, V_ref) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trace: Option<PathBuf>,
    /// Record the flight to an MCAP log (every cycle and scan; nothing is dropped headless).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// The live view; with it the run keeps to real time (or `--speed`).
    #[command(flatten)]
    pub live: LiveArgs,
    /// Fly at this many times real time (default with `--foxglove`: 1; without it, as fast as
    /// it goes).
    #[arg(long, value_name = "X", value_parser = parse::speed)]
    pub speed: Option<f64>,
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

impl From<DirectionsArg> for assist::Directions {
    fn from(d: DirectionsArg) -> Self {
        match d {
            DirectionsArg::Both => Self::Both,
            DirectionsArg::Command => Self::Command,
            DirectionsArg::Motion => Self::Motion,
        }
    }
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

impl From<CombineArg> for assist::Combine {
    fn from(c: CombineArg) -> Self {
        match c {
            CombineArg::MaxMin => Self::MaxMin,
            CombineArg::Sum => Self::Sum,
            CombineArg::Mean => Self::Mean,
        }
    }
}

impl SimArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            assist: self.assist.map(bool::from),
            directions: self.directions.map(Into::into),
            combine: self.combine.map(Into::into),
            mode: self.mode.map(Into::into),
            map_voxel_m: None,
            pace: self.speed.or(self.live.foxglove.map(|_| 1.0)),
            track_seen: false,
        }
    }

    /// Flies the scene and prints its report.
    pub fn run(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let scene = Scene::load(&self.scene)?;
        tracing::info!(scene = %scene.name, file = %self.scene.display(), "running headless");
        let live = self.live.start(crate::log::live::LiveHooks::default())?;
        let recorder = match (&self.record, live) {
            (None, None) => None,
            (path, live) => Some(Recorder::start(path.as_deref(), live, "simulator", true)?),
        };
        let duration_s = scene.duration(&self.scene)?;
        let run = fly_recorded(&scene, &self.scene, &self.options(), duration_s, recorder.as_ref())?.run;
        if let Some(r) = recorder {
            let summary = r.finish()?;
            if let Some(path) = &summary.path {
                tracing::info!(log = %path.display(), messages = summary.messages, "recorded");
            }
        }
        if let Some(path) = &self.trace {
            write_trace(&run.trace, path).with_context(|| format!("{}: writing the trace", path.display()))?;
        }
        if self.json {
            serde_json::to_writer_pretty(&mut *out, &run.report).context("writing the report")?;
            writeln!(out)?;
        } else {
            write_summary(&run.report, out)?;
        }
        Ok(())
    }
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
        "assist          {} (mode {}, directions {}, combine {})",
        if r.assist { "on" } else { "off" },
        r.mode,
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
