//! The command line: `groundstation fly --sim [SCENE]` (the console), `sim SCENE --headless`
//! and its overrides, `render`, and `bench safety`.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::{Parser, Subcommand, ValueEnum};
use link::Scene;

use crate::report::Report;
use crate::runner::{fly, Flight, RunOptions, TraceSample};
use crate::view::{self, CameraChoice};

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
    /// Open the pilot console and fly (the internal simulator for now) with a gamepad or the keyboard.
    ///
    /// Xbox controller (mode 2): right stick forward/lateral, left stick climb/yaw, hold A take
    /// off, hold B land, Y assist on/off, hold Start emergency stop, LB/RB speed scale.
    ///
    /// Keyboard (when no pad is connected): W/S A/D or the arrows fly, Space/Shift climb and
    /// descend, Q/E yaw, hold T take off, hold L land, G assist on/off, hold X emergency stop,
    /// -/= speed scale.
    ///
    /// The vehicle starts landed. With the controller gone or its input older than 200 ms the
    /// console hovers and waits for centred sticks.
    Fly(FlyArgs),
    /// Fly a scene in the internal simulator.
    Sim(SimArgs),
    /// Fly a scene headless and save its occupancy map as OctoMap's `.bt` (or `.ot`).
    Map(MapArgs),
    /// Pretend to be an AR.Drone 2.0 on UDP (the simulator's dynamics driven by PCMD).
    EmulateArdrone(EmulateArgs),
    /// Fly a scene headless to a time (or read a log to it) and write the 3-D view then as a PNG.
    Render(RenderArgs),
    /// Flight logs.
    #[command(subcommand)]
    Log(LogCommand),
    /// Replay a flight log: with `--what-if`, re-run the assist over it with changed settings.
    Replay(ReplayArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

/// The scene `fly --sim` opens without one.
pub const DEFAULT_CONSOLE_SCENE: &str = "assets/scenes/playground.toml";

/// `groundstation fly`.
#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// Fly the internal simulator, in SCENE (default: the playground scene under `assets/`).
    #[arg(long, value_name = "SCENE", num_args = 0..=1, default_missing_value = DEFAULT_CONSOLE_SCENE,
          conflicts_with = "ardrone")]
    pub sim: Option<PathBuf>,
    /// Fly an AR.Drone 2.0 at ADDR (default 192.168.1.1, the drone's own Wi-Fi), with the
    /// obstacles of `--scene` as virtual ones.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "192.168.1.1")]
    pub ardrone: Option<std::net::IpAddr>,
    /// With `--ardrone`: the scene whose obstacles the virtual range sensor sees and whose start
    /// is where the drone stands (default: the playground scene).
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// With `--ardrone`: the drone's AT command port.
    #[arg(long, default_value_t = 5556)]
    pub at_port: u16,
    /// With `--ardrone`: the drone's navdata port.
    #[arg(long, default_value_t = 5554)]
    pub navdata_port: u16,
    /// With `--ardrone`: listen for an external pose stream (motion capture) on this UDP port;
    /// see the README for the datagram format. Fresh poses replace dead reckoning.
    #[arg(long, value_name = "PORT")]
    pub pose_port: Option<u16>,
    /// With `--ardrone`: land when navdata has been silent this long, seconds (it hovers after
    /// 0.3 s).
    #[arg(long, default_value_t = 2.0, value_name = "SECONDS")]
    pub land_after: f64,
    /// What the stick commands: a velocity (tracked by a velocity loop), or, as in the thesis's
    /// AR.Drone experiments, an attitude (the assist then shapes the tilt).
    #[arg(long, value_enum, default_value = "velocity")]
    pub command: CommandArg,
    /// Fly this stick script (a file of `[[operator]]` entries as in a scene) instead of the
    /// pilot; the console takes off by itself and starts the script once airborne.
    #[arg(long, value_name = "FILE")]
    pub script: Option<PathBuf>,
    /// Assist mode.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// The window.
    #[command(flatten)]
    pub window: WindowArgs,
    /// Record the flight here (default: a new file in the logs folder under the user's data
    /// directory, `$XDG_DATA_HOME/groundstation/logs`).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "no_record")]
    pub record: Option<PathBuf>,
    /// Do not record the flight.
    #[arg(long)]
    pub no_record: bool,
}

/// What the stick commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CommandArg {
    /// `V_in`, m/s.
    Velocity,
    /// `A_in`, fractions of the maximum tilt.
    Angle,
}

/// `groundstation map`.
#[derive(Debug, clap::Args)]
pub struct MapArgs {
    /// The scene file.
    pub scene: PathBuf,
    /// Where to write the map: `.bt` (occupied/free, what OctoMap's tools read) or `.ot` (full
    /// log-odds).
    #[arg(long, value_name = "FILE.bt")]
    pub out: PathBuf,
    /// Voxel edge, metres.
    #[arg(long, default_value_t = 0.1)]
    pub resolution: f64,
}

/// `groundstation emulate-ardrone`.
#[derive(Debug, clap::Args)]
pub struct EmulateArgs {
    /// Address to bind; loopback unless you mean it.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: std::net::IpAddr,
    /// AT command port.
    #[arg(long, default_value_t = 5556)]
    pub at_port: u16,
    /// Navdata port.
    #[arg(long, default_value_t = 5554)]
    pub navdata_port: u16,
    /// The world the drone flies in (default: open ground).
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// Stop after this many seconds and print what was received.
    #[arg(long, value_name = "SECONDS")]
    pub exit_after: Option<f64>,
    /// Fault injection: probability that a datagram (either way) is lost.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    pub loss: f64,
    /// Fault injection: each datagram is delayed by up to this many milliseconds (reordering
    /// them).
    #[arg(long, default_value_t = 0.0, value_name = "MS")]
    pub jitter_ms: f64,
    /// Fault injection: probability that a datagram arrives twice.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    pub duplicate: f64,
    /// Fault injection: probability that a garbage datagram follows each navdata packet.
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    pub garbage: f64,
    /// Seed of the fault injection.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `groundstation log`.
#[derive(Debug, Subcommand)]
pub enum LogCommand {
    /// Duration, topics, message counts, interventions, failsafes, minimum clearance.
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

/// `groundstation replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The log.
    pub log: PathBuf,
    /// Re-run the assist with this setting changed (an `[assist]` key of a scene file, e.g.
    /// `safety_distance_m=0.5`); repeatable.
    #[arg(long = "what-if", value_name = "KEY=VALUE")]
    pub what_if: Vec<String>,
    /// Print the what-if's summary as one JSON object (headless).
    #[arg(long)]
    pub json: bool,
    /// The window.
    #[command(flatten)]
    pub window: WindowArgs,
}

/// The console window's size and its scripted close, for `fly` and `replay`.
#[derive(Debug, clap::Args)]
pub struct WindowArgs {
    /// Close the window after this many seconds and print a JSON report on stdout.
    #[arg(long, value_name = "SECONDS")]
    pub exit_after: Option<f64>,
    /// Save the window's last frame as a PNG before closing.
    #[arg(long, value_name = "FILE.png")]
    pub screenshot: Option<PathBuf>,
    /// Window width in pixels.
    #[arg(long, default_value_t = 1400)]
    pub width: u32,
    /// Window height in pixels.
    #[arg(long, default_value_t = 900)]
    pub height: u32,
}

impl WindowArgs {
    /// A positive `--exit-after`, and `--screenshot` only with it.
    fn check(&self) -> anyhow::Result<()> {
        if let Some(s) = self.exit_after {
            if !(s.is_finite() && s > 0.0) {
                bail!("--exit-after must be a positive number of seconds, got {s}");
            }
        }
        if self.screenshot.is_some() && self.exit_after.is_none() {
            bail!("--screenshot needs --exit-after: the picture is the last frame before the console closes");
        }
        Ok(())
    }
}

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
    #[arg(long, default_value_t = 1000)]
    pub flights: u64,
    /// Seed of the scene and pilot generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Modes to fly (comma-separated); all by default.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub modes: Vec<ModeArg>,
    /// Worker threads; the machine's cores by default.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also write the summaries as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Also write each mode's worst flights as scene files into this folder.
    #[arg(long, value_name = "DIR")]
    pub export: Option<PathBuf>,
}

/// `groundstation render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// The scene file, or a flight log (`.mcap`).
    pub scene: PathBuf,
    /// Simulated (or log) time of the picture, seconds.
    #[arg(long, default_value_t = 5.0)]
    pub at: f64,
    /// Output PNG.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Width in pixels.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Height in pixels.
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Camera.
    #[arg(long, value_enum, default_value = "orbit")]
    pub camera: CameraArg,
    /// Also draw the occupancy map of every scan so far, at this resolution, metres.
    #[arg(long, value_name = "METRES")]
    pub map: Option<f64>,
}

/// [`CameraChoice`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CameraArg {
    /// Orbit around the vehicle.
    Orbit,
    /// Behind the vehicle.
    Follow,
    /// Top-down.
    Top,
    /// First person.
    Fpv,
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
    /// Override the assist mode: the thesis's method as printed, or with our guards.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Also write every control cycle (time, position, velocity, V_in, V_ref) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trace: Option<PathBuf>,
    /// Record the flight to an MCAP log (every cycle and scan; nothing is dropped headless).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

/// `on` / `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// Enabled.
    On,
    /// Disabled.
    Off,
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
    /// Baseline: PX4's Collision Prevention.
    #[value(name = "px4-cp")]
    Px4Cp,
    /// Baseline: a control-barrier-function filter.
    Cbf,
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
            mode: self.mode.map(mode_of),
            map_voxel_m: None,
        }
    }
}

/// Parses `args` (program name first) and runs the command, writing results to `out`.
pub fn run(args: impl IntoIterator<Item = OsString>, out: &mut dyn Write) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(args)?;
    match cli.command {
        Commands::Fly(args) => fly_console(&args, out),
        Commands::Sim(args) => sim(&args, out),
        Commands::Map(args) => map(&args, out),
        Commands::EmulateArdrone(args) => emulate(&args, out),
        Commands::Render(args) => render_picture(&args, out),
        Commands::Log(LogCommand::Info(args)) => log_info(&args, out),
        Commands::Replay(args) => replay(&args, out),
        Commands::Bench(BenchCommand::Safety(args)) => safety(&args, out),
    }
}

fn mode_of(m: ModeArg) -> assist::AssistMode {
    match m {
        ModeArg::None => assist::AssistMode::None,
        ModeArg::Sepf => assist::AssistMode::Sepf,
        ModeArg::SepfGuard => assist::AssistMode::SepfGuard,
        ModeArg::Px4Cp => assist::AssistMode::Px4Cp,
        ModeArg::Cbf => assist::AssistMode::Cbf,
    }
}

fn fly_console(args: &FlyArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let default_scene = PathBuf::from(DEFAULT_CONSOLE_SCENE);
    let (path, vehicle) = match (&args.sim, args.ardrone) {
        (Some(path), _) => {
            if args.scene.is_some() || args.pose_port.is_some() {
                bail!("--scene and --pose-port go with --ardrone; the simulator takes its scene as --sim SCENE");
            }
            (path, crate::console::Vehicle::Simulator)
        }
        (None, Some(host)) => {
            if !(args.land_after.is_finite() && args.land_after > 0.3) {
                bail!("--land-after must be more than the 0.3 s hover deadline, got {}", args.land_after);
            }
            let mut config = link::ardrone::ClientConfig::for_drone(host);
            config.at_addr.set_port(args.at_port);
            config.navdata_addr.set_port(args.navdata_port);
            config.deadlines.land_after_s = args.land_after;
            config.pose_bind = args.pose_port.map(|p| std::net::SocketAddr::from(([0, 0, 0, 0], p)));
            (args.scene.as_ref().unwrap_or(&default_scene), crate::console::Vehicle::ArDrone(Box::new(config)))
        }
        (None, None) => bail!("say which vehicle: --sim [SCENE] or --ardrone [ADDR]"),
    };
    args.window.check()?;
    let scene = Scene::load(path)?;
    let mut assist = scene.assist_config(path)?;
    if let Some(m) = args.mode {
        assist.mode = mode_of(m);
    }
    let script = args.script.as_deref().map(Scene::load_operator_script).transpose()?;
    let record = match (&args.record, args.no_record) {
        (_, true) => None,
        (Some(path), false) => Some(path.clone()),
        (None, false) => Some(crate::log::default_path(std::time::SystemTime::now())?),
    };
    let report = crate::console::run(crate::console::ConsoleOptions {
        record,
        vehicle,
        angle_mode: args.command == CommandArg::Angle,
        scene,
        assist,
        script,
        exit_after_s: args.window.exit_after,
        screenshot: args.window.screenshot.clone(),
        width: args.window.width,
        height: args.window.height,
    })?;
    writeln!(out, "{}", serde_json::to_string(&report)?)?;
    Ok(())
}

fn map(args: &MapArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    if !(args.resolution.is_finite() && args.resolution >= 0.001 && args.resolution <= 10.0) {
        bail!("--resolution must lie in [0.001, 10] m, got {}", args.resolution);
    }
    let ext = args.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !matches!(ext, "bt" | "ot") {
        bail!("--out {}: the map file must end in .bt or .ot", args.out.display());
    }
    let scene = Scene::load(&args.scene)?;
    let options = RunOptions { map_voxel_m: Some(args.resolution), ..Default::default() };
    let flight = fly(&scene, &args.scene, &options, scene.duration(&args.scene)?)?;
    let map = flight.map.context("the run kept no map")?;
    let bytes = if ext == "bt" { map.to_bt() } else { map.to_ot() };
    std::fs::write(&args.out, &bytes).with_context(|| format!("{}: writing the map", args.out.display()))?;
    writeln!(
        out,
        "{}: {} occupied voxels at {} m, {} nodes, {:.1} MB in memory, {} bytes written",
        args.out.display(),
        map.occupied_voxels().len(),
        args.resolution,
        map.node_count(),
        map.memory_bytes() as f64 / 1e6,
        bytes.len()
    )?;
    Ok(())
}

fn emulate(args: &EmulateArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    use link::ardrone::emulator::{Emulator, EmulatorConfig};
    let scene = match &args.scene {
        Some(path) => Scene::load(path)?,
        None => Scene::parse("name = \"emulated AR.Drone\"\n", Path::new("(built in)"))?,
    };
    for (flag, p) in [("--loss", args.loss), ("--duplicate", args.duplicate), ("--garbage", args.garbage)] {
        if !(0.0..=1.0).contains(&p) {
            bail!("{flag} {p}: a probability must lie in [0, 1]");
        }
    }
    if !(args.jitter_ms >= 0.0 && args.jitter_ms.is_finite()) {
        bail!("--jitter-ms {}: must be a non-negative number of milliseconds", args.jitter_ms);
    }
    let faults = link::ardrone::faults::Faults {
        loss: args.loss,
        jitter_s: args.jitter_ms / 1000.0,
        duplicate: args.duplicate,
        garbage: args.garbage,
        blackout_until: None,
    };
    let config = EmulatorConfig {
        bind: args.bind,
        at_port: args.at_port,
        navdata_port: args.navdata_port,
        faults,
        seed: args.seed,
    };
    let running = Emulator::spawn(&scene, config)?;
    writeln!(out, "emulating an AR.Drone 2.0: AT commands on udp {}, navdata on udp {}", running.at, running.navdata)?;
    out.flush()?;
    match args.exit_after {
        Some(s) => std::thread::sleep(std::time::Duration::from_secs_f64(s.max(0.0))),
        None => loop {
            std::thread::park();
        },
    }
    let (stats, drone) = running.stop()?;
    if drone.min_obstacle_clearance_m().is_finite() {
        writeln!(out, "closest approach to an obstacle: {:.3} m", drone.min_obstacle_clearance_m())?;
    }
    writeln!(
        out,
        "{} commands taken, {} rejected, {} navdata packets sent; faults: {} dropped, {} duplicated, {} garbage",
        stats.commands, stats.rejected, stats.navdata_sent, stats.dropped, stats.duplicated, stats.garbage_sent
    )?;
    Ok(())
}

fn safety(args: &SafetyArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let modes: Vec<assist::AssistMode> = if args.modes.is_empty() {
        [ModeArg::None, ModeArg::Sepf, ModeArg::SepfGuard, ModeArg::Px4Cp, ModeArg::Cbf].map(mode_of).to_vec()
    } else {
        args.modes.iter().copied().map(mode_of).collect()
    };
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    let started = std::time::Instant::now();
    let summaries = crate::bench::safety::run(args.flights, args.seed, &modes, jobs)?;
    if let Some(path) = &args.out {
        std::fs::write(path, serde_json::to_string_pretty(&summaries)?)
            .with_context(|| format!("{}: writing the summaries", path.display()))?;
    }
    if let Some(dir) = &args.export {
        for path in crate::bench::safety::export_worst(&summaries, args.seed, dir)? {
            tracing::info!(file = %path.display(), "worst flight written");
        }
    }
    write!(out, "{}", crate::bench::safety::markdown(&summaries))?;
    writeln!(
        out,
        "\n{} flights per mode, seed {}, {} threads, {:.1} s",
        args.flights,
        args.seed,
        jobs,
        started.elapsed().as_secs_f64()
    )?;
    Ok(())
}

fn render_picture(args: &RenderArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    if !(args.at.is_finite() && args.at >= 0.0) {
        bail!("--at must be a time at or after 0 s, got {}", args.at);
    }
    if args.scene.extension().is_some_and(|e| e == "mcap") {
        return render_log(args, out);
    }
    let scene = Scene::load(&args.scene)?;
    let options = RunOptions { map_voxel_m: args.map, ..Default::default() };
    let flight = fly(&scene, &args.scene, &options, args.at)?;
    let image = picture(&scene, &flight, camera_of(args.camera), args.width, args.height)?;
    image.save(&args.out).with_context(|| format!("{}: writing the picture", args.out.display()))?;
    writeln!(
        out,
        "{}: {} at {:.2} s, {}x{}",
        args.out.display(),
        scene.name,
        flight.sim.state().time_s,
        args.width,
        args.height
    )?;
    Ok(())
}

fn camera_of(arg: CameraArg) -> CameraChoice {
    match arg {
        CameraArg::Orbit => CameraChoice::Orbit,
        CameraArg::Follow => CameraChoice::Follow,
        CameraArg::Top => CameraChoice::Top,
        CameraArg::Fpv => CameraChoice::FirstPerson,
    }
}

fn render_log(args: &RenderArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let log = crate::log::reader::Log::open(&args.scene)?;
    let (start, end) = log.span_s();
    if args.at < start || args.at > end {
        bail!("--at {}: the log spans {start:.2} s to {end:.2} s", args.at);
    }
    let radius_m = log.configs.first().map_or(0.35, |(_, c)| c.vehicle_radius_m);
    let frame = crate::log::picture::frame_at(&log, args.at, radius_m)?;
    let state = log.cycles[log.cycle_at(args.at)].state;
    let camera = view::camera(camera_of(args.camera), state.position_m, state.yaw_rad());
    let ctx = render::RenderContext::headless()?;
    let renderer = render::Renderer::new(&ctx);
    let image = render::render_to_image(&ctx, &renderer, &frame, &camera, args.width, args.height)?;
    image.save(&args.out).with_context(|| format!("{}: writing the picture", args.out.display()))?;
    writeln!(
        out,
        "{}: {} at {:.2} s, {}x{}",
        args.out.display(),
        args.scene.display(),
        state.time_s,
        args.width,
        args.height
    )?;
    Ok(())
}

fn log_info(args: &LogInfoArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let log = crate::log::reader::Log::open(&args.log)?;
    let info = crate::log::info::info(&log);
    if args.json {
        writeln!(out, "{}", serde_json::to_string_pretty(&info)?)?;
    } else {
        crate::log::info::write_text(&info, out)?;
    }
    Ok(())
}

fn replay(args: &ReplayArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let overrides =
        args.what_if.iter().map(|o| crate::log::whatif::parse_override(o)).collect::<anyhow::Result<Vec<_>>>()?;
    if args.json {
        let log = crate::log::reader::Log::open(&args.log)?;
        let (_, report) = crate::log::whatif::run(&log, &overrides)?;
        writeln!(out, "{}", serde_json::to_string(&report)?)?;
        return Ok(());
    }
    args.window.check()?;
    let report = crate::console::replay::run(crate::console::replay::ReplayOptions {
        log: args.log.clone(),
        overrides,
        width: args.window.width,
        height: args.window.height,
        exit_after_s: args.window.exit_after,
        screenshot: args.window.screenshot.clone(),
    })?;
    writeln!(out, "{}", serde_json::to_string(&report)?)?;
    Ok(())
}

/// The 3-D view of a flight at its last cycle, off-screen.
pub fn picture(
    scene: &Scene,
    flight: &Flight,
    choice: CameraChoice,
    width: u32,
    height: u32,
) -> anyhow::Result<image::RgbaImage> {
    let ctx = render::RenderContext::headless()?;
    let renderer = render::Renderer::new(&ctx);
    let state = flight.sim.state();
    let camera = view::camera(choice, state.position_m, state.yaw_rad());
    Ok(render::render_to_image(&ctx, &renderer, &view::scene_frame(scene, flight), &camera, width, height)?)
}

fn sim(args: &SimArgs, out: &mut dyn Write) -> anyhow::Result<()> {
    let scene = Scene::load(&args.scene)?;
    if !args.headless {
        bail!("the desktop console is not built yet; run with --headless");
    }
    tracing::info!(scene = %scene.name, file = %args.scene.display(), "running headless");
    let recorder = match &args.record {
        Some(path) => Some(crate::log::recorder::Recorder::start(path, "simulator", true)?),
        None => None,
    };
    let duration_s = scene.duration(&args.scene)?;
    let run = crate::runner::fly_recorded(&scene, &args.scene, &args.options(), duration_s, recorder.as_ref())?.run;
    if let Some(r) = recorder {
        let summary = r.finish()?;
        tracing::info!(log = %summary.path.display(), messages = summary.messages, "recorded");
    }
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
