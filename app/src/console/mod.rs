//! The pilot console (`groundstation fly --sim [SCENE]` or `fly --ardrone [ADDR]`): a window
//! with the 3-D view, panels and plots, flown with a gamepad or the keyboard, over a control
//! loop that runs the vehicle's link (the simulator or the AR.Drone client) and the assist at
//! 100 Hz on its own thread.
//!
//! - `control`: the real-time loop and its messages; `flight`: take-off, landing, emergency;
//!   `period`: its timing statistics.
//! - `input`: devices, stick shaping, the stale/disconnect gate, hold-to-confirm.
//! - `map`: the occupancy map on its own thread.
//! - `ui`: panels, plots, instruments, the 3-D view's settings and camera.
//! - `window`: winit, wgpu and egui glue.

pub mod control;
pub mod flight;
mod fonts;
pub mod input;
pub mod map;
pub mod period;
pub mod replay;
pub mod ui;
pub mod window;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use assist::AssistConfig;
use link::ardrone::{ArDroneLink, ClientConfig};
use link::scene::{OperatorEntry, Scene};
use link::sim::operator::ScriptedOperator;
use link::{Link, Simulator};
use nalgebra::Point3;
use serde::Serialize;

use control::{AngleMode, ControlLoop};
use flight::Flight;
use input::pilot::PilotLimits;
use input::Pilot;
use period::PeriodSummary;

/// Which vehicle the console flies.
#[derive(Debug, Clone)]
pub enum Vehicle {
    /// The internal simulator, in the scene.
    Simulator,
    /// An AR.Drone 2.0 (or its emulator), with the scene's obstacles as virtual ones.
    ArDrone(Box<ClientConfig>),
}

/// What `fly` was asked to do.
#[derive(Debug, Clone)]
pub struct ConsoleOptions {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// Fly the thesis's angle mode (stick = attitude) instead of velocity mode.
    pub angle_mode: bool,
    /// The scene flown (for a real drone: its virtual obstacles and its start).
    pub scene: Scene,
    /// Its assist settings.
    pub assist: AssistConfig,
    /// A stick script to fly instead of the pilot (take-off is automatic then).
    pub script: Option<Vec<OperatorEntry>>,
    /// Close after this many seconds.
    pub exit_after_s: Option<f64>,
    /// Save the last frame here.
    pub screenshot: Option<PathBuf>,
    /// Window size in pixels.
    pub width: u32,
    /// Window height.
    pub height: u32,
    /// Record the flight to this MCAP log.
    pub record: Option<PathBuf>,
}

/// Printed as JSON on stdout when the console closes.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ExitReport {
    /// Frames drawn.
    pub frames: u64,
    /// Mean frame rate.
    pub fps: f64,
    /// Where the screenshot went.
    pub screenshot: Option<String>,
    /// Start position.
    pub start_m: [f64; 3],
    /// Final position.
    pub final_m: [f64; 3],
    /// Straight-line distance from start to end.
    pub moved_m: f64,
    /// Path length flown.
    pub path_m: f64,
    /// Control-loop timing.
    pub period: PeriodSummary,
    /// The flight log written.
    pub log: Option<String>,
    /// Point clouds the recorder dropped.
    pub dropped_clouds: u64,
}

/// Where a landed vehicle's centre rests for a scene (on the ground below its start).
fn landed_start(scene: &Scene) -> Scene {
    let mut landed = scene.clone();
    landed.vehicle.start[2] = scene.vehicle.radius_m;
    landed
}

/// Opens the console and runs it until the window closes; returns what it did.
pub fn run(options: ConsoleOptions) -> anyhow::Result<ExitReport> {
    let scene = &options.scene;
    let takeoff_z = scene.vehicle.start[2];
    let link: Box<dyn Link + Send> = match &options.vehicle {
        Vehicle::Simulator => Box::new(Simulator::new(&landed_start(scene))),
        Vehicle::ArDrone(config) => Box::new(ArDroneLink::connect((**config).clone(), scene)?),
    };
    let limits = PilotLimits {
        max_speed_mps: scene.vehicle.max_speed_mps,
        max_climb_mps: 1.0,
        max_yaw_rate_rps: 90f64.to_radians(),
    };
    let max_tilt_rad = match &options.vehicle {
        Vehicle::Simulator => scene.vehicle.max_tilt_deg.to_radians(),
        Vehicle::ArDrone(config) => config.commander.limits.euler_max_rad,
    };
    let angle_mode = options.angle_mode.then_some(AngleMode {
        per_mps: options.assist.angle_per_mps,
        max_tilt_rad,
        max_speed_mps: limits.max_speed_mps,
    });
    let epoch = Instant::now();
    let assist = assist::build_avoidance(options.assist.clone()).context("[assist]")?;
    let recorder = match &options.record {
        Some(path) => {
            let r = crate::log::recorder::Recorder::start(path, link.name(), false)?;
            r.config(link.state().time_s, &options.assist);
            Some(r)
        }
        None => None,
    };
    let control = ControlLoop {
        recorder,
        link,
        assist,
        radius_m: scene.vehicle.radius_m,
        flight: Flight::landed(scene.vehicle.radius_m, takeoff_z),
        script: options.script.as_ref().map(|s| ScriptedOperator::new(s, scene.vehicle.max_speed_mps)),
        epoch,
        angle_mode,
    };
    let scripted = options.script.is_some();
    let (to_control, inbox) = std::sync::mpsc::sync_channel(64);
    let (outbox, telemetry) = std::sync::mpsc::sync_channel(8);
    let handle = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || control.run(inbox, outbox))
        .context("starting the control thread")?;
    if scripted {
        let _ = to_control.send(control::ToControl::Request(flight::Request::Takeoff));
    }
    let mut app = window::ConsoleApp::new(options, Pilot::new(limits), to_control.clone(), telemetry, epoch)?;
    let ran = window::run(&mut app);
    let _ = to_control.send(control::ToControl::Quit);
    let finished = handle.join().map_err(|_| anyhow::anyhow!("the control thread panicked"))?;
    ran?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    let mut report = app.report.take().unwrap_or_default();
    let p = |p: Point3<f64>| [p.x, p.y, p.z];
    report.start_m = p(finished.start_m);
    report.final_m = p(finished.state.position_m);
    report.moved_m = (finished.state.position_m - finished.start_m).norm();
    report.path_m = finished.path_m;
    report.period = finished.period;
    match finished.recording {
        Some(Ok(summary)) => {
            report.log = Some(summary.path.display().to_string());
            report.dropped_clouds = summary.dropped_clouds;
        }
        Some(Err(e)) => anyhow::bail!("the flight log: {e}"),
        None => {}
    }
    Ok(report)
}
