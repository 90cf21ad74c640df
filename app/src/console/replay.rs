//! `groundstation replay LOG.mcap`: the console on a flight log. A player thread takes the
//! control loop's place: it drives a [`ReplayLink`] over the log (the log behind the `Link`
//! abstraction) at the chosen speed (0.25x to 8x), seeks where the timeline is clicked, and sends the window the same [`Telemetry`] a live flight does, so
//! the 3-D view, panels and plots are the live ones. Clouds are fetched through the MCAP index as
//! the newest one changes.
//!
//! What-if: every frame the player re-runs the assist on the logged input, velocity and cloud
//! with the settings in the assist panel (the log's own, plus any `--what-if` overrides); once
//! they differ from the log's, the re-run `V_ref` is drawn beside the logged one (a yellow
//! arrow, a yellow plot line).

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use assist::{AssistConfig, AssistInput, AssistOutput, Avoidance, ObstaclePoint};
use link::replay::{RecordedFlight, ReplayLink};
use link::{Failsafe, Link, LinkState, LinkStatus, PoseSource, Scene};
use nalgebra::Vector3;

use super::control::{Nearest, Telemetry, ToControl};
use super::flight::Phase;
use super::input::gate::GateState;
use super::input::pilot::PilotLimits;
use super::input::Pilot;
use super::map::WorldScan;
use super::period::PeriodSummary;
use super::{ConsoleOptions, ExitReport, Vehicle};
use crate::held::HeldScan;
use crate::log::reader::Log;
use crate::log::record::{vector, StatusJson};
use crate::log::whatif;

/// The replay speeds offered.
pub const SPEEDS: [f64; 6] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];
/// Player period.
const PERIOD: Duration = Duration::from_millis(20);

/// What the timeline asks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplayCommand {
    /// Jump to this log time.
    Seek(f64),
    /// Play or pause.
    Play(bool),
    /// Playback speed.
    Speed(f64),
}

/// What a marker marks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerKind {
    /// The assist began to intervene.
    Intervention,
    /// A failsafe fired.
    Failsafe,
}

/// A marker on the timeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    /// Log time.
    pub time_s: f64,
    /// What.
    pub kind: MarkerKind,
}

/// Where the replay stands, sent with each telemetry message.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayState {
    /// Log time shown.
    pub time_s: f64,
    /// First cycle.
    pub start_s: f64,
    /// Last cycle.
    pub end_s: f64,
    /// Playing or paused.
    pub playing: bool,
    /// Speed.
    pub speed: f64,
    /// Interventions and failsafes.
    pub markers: Arc<Vec<Marker>>,
    /// The re-run `V_ref` (m/s) once the settings differ from the log's.
    pub what_if_mps: Option<Vector3<f64>>,
    /// What a log cut short lost.
    pub lost: Option<String>,
}

/// What `replay` was asked to do.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The log.
    pub log: PathBuf,
    /// `--what-if` overrides.
    pub overrides: Vec<(String, String)>,
    /// Window width.
    pub width: u32,
    /// Window height.
    pub height: u32,
    /// Close after this many seconds.
    pub exit_after_s: Option<f64>,
    /// Save the last frame here.
    pub screenshot: Option<PathBuf>,
}

/// The timeline's markers: where interventions began and failsafes fired.
pub fn markers(log: &Log) -> Vec<Marker> {
    let mut out: Vec<Marker> = crate::log::info::intervention_starts(log)
        .into_iter()
        .map(|time_s| Marker { time_s, kind: MarkerKind::Intervention })
        .collect();
    out.extend(
        crate::log::info::failsafe_onsets(&log.statuses)
            .into_iter()
            .map(|(time_s, _)| Marker { time_s, kind: MarkerKind::Failsafe }),
    );
    out.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    out
}

fn phase(label: &str) -> Phase {
    [Phase::Landed, Phase::TakingOff, Phase::Flying, Phase::Landing, Phase::Emergency]
        .into_iter()
        .find(|p| p.label() == label)
        .unwrap_or(Phase::Flying)
}

/// A logged `/link/status` as the status bar's [`LinkStatus`].
pub fn link_status(s: &StatusJson) -> LinkStatus {
    let state = LinkState::from_label(&s.state).unwrap_or(LinkState::Simulated);
    let failsafe = Failsafe::from_label(&s.failsafe).unwrap_or(Failsafe::None);
    LinkStatus {
        state,
        data_age_s: s.data_age_s,
        battery_percent: s.battery_percent,
        battery_low: s.battery_low,
        failsafe,
        failsafe_age_s: s.failsafe_age_s,
        pose: PoseSource::from_label(&s.pose).unwrap_or(PoseSource::Simulated),
        vehicle_emergency: s.vehicle_emergency,
    }
}

/// A log as the replay link plays it.
pub struct LogFlight {
    /// The log.
    pub log: Log,
    states: Vec<link::VehicleState>,
}

impl LogFlight {
    /// Wraps an opened log.
    pub fn new(log: Log) -> Self {
        let states = log.cycles.iter().map(|c| c.state).collect();
        Self { log, states }
    }
}

impl RecordedFlight for LogFlight {
    fn states(&self) -> &[link::VehicleState] {
        &self.states
    }

    fn scan_time_at(&self, t_s: f64) -> Option<f64> {
        let times = &self.log.scan_times;
        times.partition_point(|t| *t <= t_s).checked_sub(1).map(|i| times[i])
    }

    fn scan_at(&self, t_s: f64) -> Result<Option<(f64, link::Scan)>, link::LinkError> {
        self.log.scan_at(t_s).map_err(|e| link::LinkError::Replay(format!("{e:#}")))
    }

    fn status_at(&self, t_s: f64) -> LinkStatus {
        let s = self.log.statuses.iter().rev().find(|(t, _)| *t <= t_s).map(|(_, s)| s);
        s.map_or(LinkStatus::simulated(), link_status)
    }
}

/// The player.
struct Player {
    link: ReplayLink<LogFlight>,
    markers: Arc<Vec<Marker>>,
    logged_config: AssistConfig,
    config: AssistConfig,
    assist: Box<dyn Avoidance>,
    config_error: Option<String>,
    held: HeldScan,
    points: Vec<ObstaclePoint>,
}

impl Player {
    fn new(log: Log, overrides: &[(String, String)]) -> anyhow::Result<Self> {
        let logged_config = log.configs.first().map(|(_, c)| c.clone()).unwrap_or_default();
        let config = whatif::apply(&logged_config, overrides)?;
        let assist = assist::build_avoidance(config.clone())?;
        let name = format!("log {}", log.path.display());
        Ok(Self {
            markers: Arc::new(markers(&log)),
            link: ReplayLink::new(LogFlight::new(log), &name)?,
            logged_config,
            config,
            assist,
            config_error: None,
            held: HeldScan::default(),
            points: Vec::new(),
        })
    }

    fn handle(&mut self, message: ToControl) {
        match message {
            ToControl::Replay(ReplayCommand::Seek(t)) => self.link.seek(t),
            ToControl::Replay(ReplayCommand::Play(on)) => self.link.play(on),
            ToControl::Replay(ReplayCommand::Speed(s)) => {
                self.link.set_speed(s.clamp(SPEEDS[0], SPEEDS[SPEEDS.len() - 1]))
            }
            ToControl::Config(config) => match assist::build_avoidance((*config).clone()) {
                Ok(a) => {
                    self.assist = a;
                    self.config = *config;
                    self.config_error = None;
                }
                Err(e) => self.config_error = Some(e.to_string()),
            },
            _ => {}
        }
    }

    /// Advances by `dt_s` of wall time and describes the cycle shown.
    fn frame(&mut self, dt_s: f64) -> anyhow::Result<Telemetry> {
        self.link.command(&link::VehicleCommand::MotorsOff, dt_s)?;
        let state = self.link.state();
        let c = self.link.flight().log.cycles[self.link.index()].clone();
        let scan = self.link.next_scan()?.map(|s| {
            self.held.replace(&s);
            Arc::new(WorldScan::held(s.world_from_body_position_m, &self.held))
        });
        self.held.offsets_into(&state, &mut self.points);
        let angle = c.input.angle();
        let command = c.input.assist_command();
        let t0 = Instant::now();
        let output: AssistOutput =
            self.assist.step(&AssistInput { command, vehicle_velocity_mps: state.velocity_mps, points: &self.points });
        let step_us = t0.elapsed().as_secs_f64() * 1e6;
        // In angle mode the re-run A_ref is shown as its velocity, as the logged V_ref is.
        let per_mps = if angle { self.config.angle_per_mps } else { 1.0 };
        let edited = self.config != self.logged_config;
        let what_if_mps = edited.then(|| output.velocity_override.unwrap_or(output.reference / per_mps));
        let (start_s, end_s) = self.link.span_s();
        Ok(Telemetry {
            state,
            phase: phase(&c.reference.phase),
            gate: GateState::Open,
            scripted: c.input.source == "script",
            command_mps: vector(&c.input.v_in),
            reference_mps: vector(&c.reference.v_ref),
            output,
            assist_enabled: c.reference.assist_enabled,
            intervention: c.reference.intervention,
            nearest: c.reference.nearest_m.map(|distance_m| Nearest { distance_m, time_to_contact_s: None }),
            scan,
            period: PeriodSummary::default(),
            step_us,
            config_error: self.config_error.clone(),
            link: self.link.name().to_owned(),
            link_status: self.link.status(),
            angle_mode: angle,
            replay: Some(ReplayState {
                time_s: state.time_s,
                start_s,
                end_s,
                playing: self.link.playing(),
                speed: self.link.speed(),
                markers: Arc::clone(&self.markers),
                what_if_mps,
                lost: self.link.flight().log.lost.clone(),
            }),
        })
    }

    fn run(mut self, inbox: Receiver<ToControl>, outbox: SyncSender<Telemetry>) -> anyhow::Result<()> {
        let mut last = Instant::now();
        loop {
            loop {
                match inbox.try_recv() {
                    Ok(ToControl::Quit) | Err(TryRecvError::Disconnected) => return Ok(()),
                    Ok(m) => self.handle(m),
                    Err(TryRecvError::Empty) => break,
                }
            }
            let now = Instant::now();
            let telemetry = self.frame((now - last).as_secs_f64())?;
            last = now;
            match outbox.try_send(telemetry) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => return Ok(()),
            }
            std::thread::sleep(PERIOD);
        }
    }
}

/// Opens the console on the log and runs it until the window closes.
pub fn run(options: ReplayOptions) -> anyhow::Result<ExitReport> {
    let log = Log::open(&options.log)?;
    anyhow::ensure!(!log.cycles.is_empty(), "{}: the log has no whole control cycle", options.log.display());
    if let Some(lost) = &log.lost {
        tracing::warn!("{}: {lost}; replaying what is whole", options.log.display());
    }
    let player = Player::new(log, &options.overrides)?;
    let config = player.config.clone();
    let scene = Scene::parse(
        &format!("name = \"replay\"\n[vehicle]\nradius_m = {}\n", config.vehicle_radius_m),
        std::path::Path::new("(replay)"),
    )?;
    let (to_player, inbox) = std::sync::mpsc::sync_channel(64);
    let (outbox, telemetry) = std::sync::mpsc::sync_channel(8);
    let handle = std::thread::Builder::new()
        .name("replay".into())
        .spawn(move || player.run(inbox, outbox))
        .context("starting the replay thread")?;
    let console = ConsoleOptions {
        vehicle: Vehicle::Simulator,
        angle_mode: false,
        assist: config,
        scene,
        script: None,
        exit_after_s: options.exit_after_s,
        screenshot: options.screenshot,
        width: options.width,
        height: options.height,
        record: None,
    };
    let limits = PilotLimits { max_speed_mps: 1.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.0 };
    let mut app =
        super::window::ConsoleApp::new(console, Pilot::new(limits), to_player.clone(), telemetry, Instant::now())?;
    let ran = super::window::run(&mut app);
    let _ = to_player.send(ToControl::Quit);
    handle.join().map_err(|_| anyhow::anyhow!("the replay thread panicked"))??;
    ran?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    Ok(app.report.take().unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logged_labels_come_back_as_states() {
        for p in [Phase::Landed, Phase::TakingOff, Phase::Flying, Phase::Landing, Phase::Emergency] {
            assert_eq!(phase(p.label()), p);
        }
        let s = StatusJson {
            state: "LOST".into(),
            failsafe: "hover".into(),
            pose: "external".into(),
            ..Default::default()
        };
        let l = link_status(&s);
        assert_eq!((l.state, l.failsafe, l.pose), (LinkState::Lost, Failsafe::Hover, PoseSource::External));
    }
}
