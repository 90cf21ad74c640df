//! The command line: one file per subcommand, each an `Args` type with a `run`. [`run`] is the
//! whole program; `main.rs` only sets up logging and the exit status.
//!
//! Every check of an argument by itself is a value parser (here, in [`parse`]), and every check
//! across arguments goes through [`usage`], so any bad argument exits with status 2 and a
//! message naming the flag; a scene, log or file that cannot be used exits with 1.

mod bench;
mod emulate;
mod emulate_mavlink;
mod fly;
mod log;
mod map;
pub mod parse;
mod render;
mod replay;
mod sim;

use std::ffi::OsString;
use std::io::Write;
use std::path::Path;

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use link::Scene;

pub use render::picture;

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
    /// Open the pilot console and fly the internal simulator or an AR.Drone 2.0, with a gamepad
    /// or the keyboard.
    ///
    /// Xbox controller (mode 2): right stick forward/lateral, left stick climb/yaw, hold A take
    /// off, hold B land, Y assist on/off, hold Start emergency stop, LB/RB speed scale.
    ///
    /// Keyboard (when no pad is connected): W/S A/D or the arrows fly, Space/Shift climb and
    /// descend, Q/E yaw, hold T take off, hold L land, G assist on/off, hold X emergency stop,
    /// -/= speed scale.
    ///
    /// The vehicle starts landed; take-off waits until the link reports itself ready. With the
    /// controller gone or its input older than 200 ms the console hovers and waits for centred
    /// sticks.
    Fly(Box<fly::FlyArgs>),
    /// Fly a scene headless in the internal simulator, faster than real time, and report.
    Sim(sim::SimArgs),
    /// Fly a scene headless and save its occupancy map as OctoMap's `.bt` (or `.ot`).
    Map(map::MapArgs),
    /// Pretend to be an AR.Drone 2.0 on UDP (the simulator's dynamics driven by PCMD).
    EmulateArdrone(emulate::EmulateArgs),
    /// Pretend to be a PX4 or ArduPilot vehicle on MAVLink over UDP (the simulator flown by the
    /// autopilot's rules): a stand-in for tests and demos, not SITL.
    EmulateMavlink(emulate_mavlink::EmulateMavlinkArgs),
    /// Fly a scene headless to a time (or read a log to it) and write the 3-D view then as a PNG.
    Render(render::RenderArgs),
    /// Flight logs.
    #[command(subcommand)]
    Log(log::LogCommand),
    /// Replay a flight log: with `--what-if`, re-run the assist over it with changed settings.
    Replay(replay::ReplayArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// Parses `args` (program name first) and runs the command, writing results to `out`.
pub fn run(args: impl IntoIterator<Item = OsString>, out: &mut dyn Write) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(args)?;
    match cli.command {
        Commands::Fly(args) => args.run(out),
        Commands::Sim(args) => args.run(out),
        Commands::Map(args) => args.run(out),
        Commands::EmulateArdrone(args) => args.run(out),
        Commands::EmulateMavlink(args) => args.run(out),
        Commands::Render(args) => args.run(out),
        Commands::Log(command) => command.run(out),
        Commands::Replay(args) => args.run(out),
        Commands::Bench(command) => command.run(out),
    }
}

/// A bad combination of arguments, as clap reports one: exit status 2.
pub fn usage(message: impl std::fmt::Display) -> anyhow::Error {
    Cli::command().error(clap::error::ErrorKind::ArgumentConflict, message).into()
}

/// The console's default scene, built into the binary so `fly --sim` works from anywhere.
pub const PLAYGROUND: &str = include_str!("../../../assets/scenes/playground.toml");

/// A scene from `path`, read as given, or the built-in playground.
pub fn scene_or_playground(path: Option<&Path>) -> anyhow::Result<(Scene, std::path::PathBuf)> {
    match path {
        Some(p) => Ok((Scene::load(p)?, p.to_owned())),
        None => {
            let name = Path::new("(built in) playground.toml");
            Ok((Scene::parse(PLAYGROUND, name)?, name.to_owned()))
        }
    }
}

/// The window's size and its scripted close, for `fly` and `replay`.
#[derive(Debug, clap::Args)]
pub struct WindowArgs {
    /// Close the window after this many seconds and print a JSON report on stdout.
    #[arg(long, value_name = "SECONDS", value_parser = parse::positive_seconds)]
    pub exit_after: Option<f64>,
    /// Save the window's last frame as a PNG before closing (needs `--exit-after`: the picture
    /// is the last frame before the console closes).
    #[arg(long, value_name = "FILE.png", requires = "exit_after")]
    pub screenshot: Option<std::path::PathBuf>,
    /// Window width in pixels.
    #[arg(long, default_value_t = 1400, value_parser = parse::pixels)]
    pub width: u32,
    /// Window height in pixels.
    #[arg(long, default_value_t = 900, value_parser = parse::pixels)]
    pub height: u32,
    /// Write the console's resident memory, CPU share, frame rate and control-loop timing to
    /// this file, one JSON line every `--stats-every` seconds (for long sessions and soaks).
    #[arg(long, value_name = "FILE.jsonl")]
    pub stats: Option<std::path::PathBuf>,
    /// The interval of `--stats`, seconds.
    #[arg(long, default_value_t = 60.0, value_name = "SECONDS", value_parser = parse::positive_seconds)]
    pub stats_every: f64,
}

/// The live view, for `fly`, `replay` and `sim --headless`.
#[derive(Debug, clap::Args)]
pub struct LiveArgs {
    /// Stream the flight live over the Foxglove WebSocket protocol, listening at HOST:PORT
    /// (default 127.0.0.1:8765, this machine only). In Foxglove: Open connection -> Foxglove
    /// WebSocket -> ws://127.0.0.1:8765. Any other address lets others on the network watch
    /// without a password: the stream is not authenticated.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = crate::log::live::DEFAULT_ADDRESS, value_parser = parse::live_address)]
    pub foxglove: Option<std::net::SocketAddr>,
}

impl LiveArgs {
    /// The live view asked for, if any.
    pub fn options(&self) -> Option<crate::log::live::LiveOptions> {
        self.foxglove.map(|address| crate::log::live::LiveOptions { address })
    }

    /// Starts the live view if asked (see [`crate::log::live::LiveStream::start_announced`]).
    pub fn start(&self, hooks: crate::log::live::LiveHooks) -> anyhow::Result<Option<crate::log::live::LiveStream>> {
        self.options().map(|o| crate::log::live::LiveStream::start_announced(&o, hooks)).transpose()
    }
}

impl WindowArgs {
    /// `--stats` with its interval.
    pub fn stats(&self) -> Option<(std::path::PathBuf, f64)> {
        self.stats.clone().map(|p| (p, self.stats_every))
    }
}

/// `on` / `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

impl From<OnOff> for bool {
    fn from(o: OnOff) -> Self {
        o == OnOff::On
    }
}

/// [`assist::AssistMode`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// The stick passes through.
    None,
    /// The thesis's method as printed.
    Sepf,
    /// The SEPF and our guards (the default).
    #[value(name = "sepf+guard")]
    SepfGuard,
    /// Ablation: our guards alone, no SEPF.
    Guard,
    /// Baseline: PX4's Collision Prevention.
    #[value(name = "px4-cp")]
    Px4Cp,
    /// Baseline: a control-barrier-function filter.
    Cbf,
    /// Baseline: a braking-aware (higher-order) barrier filter.
    Hocbf,
}

impl From<ModeArg> for assist::AssistMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::None => Self::None,
            ModeArg::Sepf => Self::Sepf,
            ModeArg::SepfGuard => Self::SepfGuard,
            ModeArg::Guard => Self::Guard,
            ModeArg::Px4Cp => Self::Px4Cp,
            ModeArg::Cbf => Self::Cbf,
            ModeArg::Hocbf => Self::Hocbf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mode_flag_speaks_the_scene_file_words() {
        for m in ModeArg::value_variants() {
            let name = m.to_possible_value().unwrap().get_name().to_owned();
            assert_eq!(assist::AssistMode::from(*m).to_string(), name);
        }
    }

    #[test]
    fn the_built_in_scene_parses() {
        let (scene, _) = scene_or_playground(None).unwrap();
        assert_eq!(scene.name, "playground");
    }
}
