//! The pilot console (`groundstation fly --sim [SCENE]` or `fly --ardrone [ADDR]`): a window
//! with the 3-D view, panels and plots, flown with a gamepad or the keyboard, over a control
//! loop that runs the vehicle's link (the simulator or the AR.Drone client) and the assist at
//! 100 Hz on its own thread.
//!
//! - `protocol`: the messages between the window and its driver.
//! - `control`: the live driver, the real-time loop around the flight cycle.
//! - `replay`: the replay driver, the player around the same cycle on a log.
//! - `input`: devices, stick shaping, the stale/disconnect gate, hold-to-confirm.
//! - `remote`: what a live view's clients may do in a flight (settings, teleop).
//! - `ui`: panels, plots, instruments, the 3-D view's settings and camera.
//! - `window`: winit, wgpu and egui glue.

pub mod control;
mod fonts;
pub mod input;
pub mod protocol;
pub mod redraw;
pub mod remote;
pub mod replay;
pub mod ui;
pub mod usage;
pub mod window;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context as _;
use assist::AssistConfig;
use link::ardrone::{ArDroneLink, ClientConfig};
use link::mavlink::{MavlinkConfig, MavlinkLink};
use link::scene::{OperatorEntry, Scene};
use link::sim::operator::ScriptedOperator;
use link::sim::OnCollision;
use link::{Link, Simulator};
use nalgebra::Point3;
use serde::Serialize;

use crate::flight::stats::PeriodSummary;
use crate::flight::{AngleMode, CommandMode, FlightCycle, Phases};
use control::ControlLoop;
use input::pilot::PilotLimits;
use input::Pilot;
use protocol::ToControl;

/// Which vehicle the console flies.
#[derive(Debug, Clone)]
pub enum Vehicle {
    /// The internal simulator, in the scene.
    Simulator,
    /// An AR.Drone 2.0 (or its emulator), with the scene's obstacles as virtual ones.
    ArDrone(Box<ClientConfig>),
    /// A PX4 or ArduPilot vehicle over MAVLink (or our emulator of one).
    Mavlink(Box<MavlinkConfig>),
}

/// What `fly` was asked to do.
#[derive(Debug, Clone)]
pub struct ConsoleOptions {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// What the stick commands: a velocity, or (the thesis's angle mode) an attitude.
    pub mode: CommandMode,
    /// What the simulator does on a collision (the console's default: a crash).
    pub on_collision: OnCollision,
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
    /// Write memory, CPU, frame rate and loop timing here, one JSON line per interval.
    pub stats: Option<(PathBuf, f64)>,
    /// Window size in pixels.
    pub width: u32,
    /// Window height.
    pub height: u32,
    /// Record the flight to this MCAP log.
    pub record: Option<PathBuf>,
    /// Stream it live over the Foxglove WebSocket protocol.
    pub live: Option<crate::log::live::LiveOptions>,
    /// Let the live view's clients fly the vehicle with a Twist.
    pub live_teleop: bool,
    /// The vehicle camera's video, shown, recorded to `/camera/front` and drawn over.
    pub video: Option<link::video::VideoSourceSpec>,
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
    /// The stick's age when a cycle flew it, from the device's reading to the command
    /// (`cycles` counts the cycles that flew the stick; no overruns).
    pub stick_age: PeriodSummary,
    /// Each control cycle's own work, its start to its telemetry sent (`overruns` unused).
    pub cycle_work: PeriodSummary,
    /// Each scan's age when the control loop took it, from its capture (the sensor's latency
    /// and the preparation off the loop; `overruns` unused).
    pub scan_age: PeriodSummary,
    /// Scans dropped because their preparation was still busy with earlier ones.
    pub scans_dropped: u64,
    /// Whether the control loop ran at a real-time priority (where the system allows it).
    pub realtime: bool,
    /// The flight log written.
    pub log: Option<String>,
    /// Point clouds the recorder dropped.
    pub dropped_clouds: u64,
    /// The video, when the flight had a camera.
    pub video: Option<VideoReport>,
    /// The vehicle collided (`null` where the link cannot know: a real vehicle).
    pub collided: Option<bool>,
    /// When it first did (`null` when it did not, or cannot be known).
    pub first_collision_s: Option<f64>,
    /// The smallest true clearance to any surface, the ground included (`null` where the link
    /// cannot know), as the headless report has it; a flight that starts landed touches the
    /// ground, so this is about 0 for it.
    pub min_clearance_m: Option<f64>,
    /// The smallest true clearance to an obstacle, the ground left out (`null` where the link
    /// cannot know or the scene has no obstacle).
    pub min_obstacle_clearance_m: Option<f64>,
}

/// The video's part of the exit report.
#[derive(Debug, Clone, Default, Serialize)]
pub struct VideoReport {
    /// Where it came from.
    pub source: String,
    /// Access units received (queued for the decoder by the source).
    pub received: u64,
    /// Access units the decoder took: `decoded + broken + skipped + no_picture`, always (the
    /// rest of `received` were still queued when the report was read).
    pub taken: u64,
    /// Units that gave no picture of their own (parameter sets alone).
    pub no_picture: u64,
    /// Pictures decoded.
    pub decoded: u64,
    /// Units refused by the decoder, skipped waiting for an IDR, dropped on a full queue, or
    /// lost in transit.
    pub broken: u64,
    /// See `broken`.
    pub skipped: u64,
    /// See `broken`.
    pub dropped: u64,
    /// See `broken`.
    pub lost: u64,
    /// Connections made again.
    pub reconnects: u64,
    /// Decode time per unit, ms (the last 256).
    pub decode_ms_p50: f64,
    /// See `decode_ms_p50`.
    pub decode_ms_p99: f64,
    /// A picture's age when the window drew it, from its last byte's arrival, ms.
    pub shown_age_ms: PeriodSummary,
    /// Frames the recorder dropped.
    pub recorder_dropped: u64,
    /// Units handed to the recorder: those received by the control loop's last cycle (the feed
    /// receives until the window closes).
    pub recorded: u64,
}

impl VideoReport {
    /// What `feed` did, and how old its pictures were when `app` drew them.
    pub fn of(feed: &link::video::VideoFeed, app: &window::ConsoleApp) -> Self {
        let stats = feed.stats();
        Self {
            source: stats.source.clone(),
            received: stats.counters.frames,
            taken: stats.taken,
            no_picture: stats.no_picture,
            decoded: stats.decoded,
            broken: stats.broken,
            skipped: stats.skipped,
            dropped: stats.counters.dropped_full,
            lost: stats.counters.lost,
            reconnects: stats.counters.reconnects,
            decode_ms_p50: crate::flight::stats::percentile_of(&stats.decode_ms, 0.5),
            decode_ms_p99: crate::flight::stats::percentile_of(&stats.decode_ms, 0.99),
            shown_age_ms: app.video_age_summary(),
            recorder_dropped: 0,
            recorded: 0,
        }
    }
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
        // The sensor casts on its own thread, so a dense scan never costs the loop its period.
        Vehicle::Simulator => Box::new(
            Simulator::new(&landed_start(scene))
                .with_on_collision(options.on_collision)
                .with_sensor_thread()
                .context("starting the simulated sensor's thread")?,
        ),
        Vehicle::ArDrone(config) => Box::new(ArDroneLink::connect((**config).clone(), scene)?),
        Vehicle::Mavlink(config) => {
            let mut config = (**config).clone();
            config.session.origin = link::frame::Origin {
                position_m: Point3::new(scene.vehicle.start[0], scene.vehicle.start[1], scene.vehicle.radius_m),
                yaw_rad: scene.vehicle.yaw_deg.to_radians(),
            };
            config.session.takeoff_height_m = takeoff_z - scene.vehicle.radius_m;
            // The autopilot's own take-off keeps the assist's stop distance from a roof, as
            // the simulator's take-off does (`FlightCycle::headroom_m`).
            let a = &options.assist;
            config.session.ceiling_stop_m = a.overhead_ceiling.then_some(a.stop_distance_m());
            Box::new(MavlinkLink::connect(config, scene)?)
        }
    };
    let limits = PilotLimits {
        max_speed_mps: scene.vehicle.max_speed_mps,
        max_climb_mps: 1.0,
        max_yaw_rate_rps: 90f64.to_radians(),
    };
    let max_tilt_rad = match &options.vehicle {
        Vehicle::Simulator => scene.vehicle.max_tilt_deg.to_radians(),
        Vehicle::ArDrone(config) => config.commander.limits.euler_max_rad,
        // Angle mode is refused for MAVLink at the command line; this only bounds the display.
        Vehicle::Mavlink(_) => scene.vehicle.max_tilt_deg.to_radians(),
    };
    let angle = (options.mode == CommandMode::Angle).then_some(AngleMode {
        per_mps: options.assist.angle_per_mps,
        max_tilt_rad,
        max_speed_mps: limits.max_speed_mps,
    });
    let epoch = Instant::now();
    let (to_control, inbox) = std::sync::mpsc::sync_channel(64);
    let live = match &options.live {
        Some(live) => {
            let clients = Arc::new(remote::RemoteClients::new(to_control.clone(), epoch, limits));
            let hooks = crate::log::live::LiveHooks {
                settings: Some(Arc::clone(&clients) as Arc<dyn crate::log::live::SettingsControl>),
                teleop: options.live_teleop.then(|| Arc::clone(&clients) as Arc<dyn crate::log::live::Teleop>),
                flight: options.live_teleop.then_some(clients as Arc<dyn crate::log::live::FlightRequests>),
                player: None,
            };
            Some(crate::log::live::LiveStream::start_announced(live, hooks)?)
        }
        None => None,
    };
    let recorder = match (&options.record, live) {
        (None, None) => None,
        (path, live) => Some(crate::log::recorder::Recorder::start(path.as_deref(), live, link.name(), false)?),
    };
    let video = match options.video {
        Some(spec) => {
            let source = spec.open().with_context(|| format!("opening the video ({spec})"))?;
            Some(Arc::new(link::video::VideoFeed::start(source, recorder.is_some())?))
        }
        None => None,
    };
    let mut cycle = FlightCycle::new(options.assist.clone(), scene.vehicle.radius_m, angle).context("[assist]")?;
    // The live loop leaves each scan's preparation to a thread of its own (flight::prepare).
    cycle.prepare_off_thread().context("starting the scan preparer")?;
    let mut control = ControlLoop::new(link, cycle, Phases::landed(scene.vehicle.radius_m, takeoff_z), epoch);
    if let Some(script) = &options.script {
        control = control.with_script(ScriptedOperator::new(script, scene.vehicle.max_speed_mps));
    }
    if let Some(recorder) = recorder {
        control = control.with_recorder(recorder);
    }
    if let Some(feed) = &video {
        control = control.with_video(Arc::clone(feed));
    }
    let (outbox, telemetry) = std::sync::mpsc::sync_channel(8);
    let handle = std::thread::Builder::new()
        .name("control".into())
        .spawn(move || control.run(inbox, outbox))
        .context("starting the control thread")?;
    let mut app =
        window::ConsoleApp::new(options, Pilot::new(limits), to_control.clone(), telemetry, epoch, video.clone())?;
    let ran = window::run(&mut app);
    // The loop may have stopped already (the window's channel closing ends it too).
    to_control.send(ToControl::Quit).ok();
    let finished = handle.join().map_err(|_| anyhow::anyhow!("the control thread panicked"))?;
    ran?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    let mut report = app.report.take().unwrap_or_default();
    report.video = video.as_deref().map(|feed| VideoReport::of(feed, &app));
    let p = |p: Point3<f64>| [p.x, p.y, p.z];
    report.start_m = p(finished.start_m);
    report.final_m = p(finished.state.position_m);
    report.moved_m = (finished.state.position_m - finished.start_m).norm();
    report.path_m = finished.path_m;
    report.period = finished.period;
    report.stick_age = finished.stick_age;
    report.cycle_work = finished.work;
    report.scan_age = finished.scan_age;
    report.scans_dropped = finished.scans_dropped;
    report.realtime = finished.realtime;
    if let Some(truth) = finished.truth {
        report.collided = Some(truth.first_collision_s.is_some());
        report.first_collision_s = truth.first_collision_s;
        report.min_clearance_m = truth.min_clearance_m;
        report.min_obstacle_clearance_m = truth.min_obstacle_clearance_m;
    }
    match finished.recording {
        Some(Ok(summary)) => {
            report.log = summary.path.map(|p| p.display().to_string());
            report.dropped_clouds = summary.dropped_clouds;
            if let Some(v) = &mut report.video {
                v.recorder_dropped = summary.dropped_video;
                v.recorded = finished.video_recorded;
            }
        }
        Some(Err(e)) => return Err(e.context("the flight log")),
        None => {}
    }
    Ok(report)
}
