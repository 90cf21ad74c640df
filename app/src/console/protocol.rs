//! The messages between the console's window and whichever driver feeds it: the live control
//! loop (`control`) or the replay player (`replay`). Both send the same [`Telemetry`], so the 3-D
//! view, panels and plots are one; both take the same [`ToControl`], each ignoring what does
//! not apply to it.

use std::sync::Arc;

use assist::{AssistConfig, AssistOutput, VerticalRanges};
use link::mavlink::report::VehicleReport;
use link::{LinkStatus, Truth, VehicleState};
use nalgebra::Vector3;

use super::input::gate::GateState;
use super::input::pilot::PilotCommand;
use crate::flight::held::WorldScan;
use crate::flight::stats::PeriodSummary;
use crate::flight::{CommandMode, CommandSource, Nearest, Phase, Request};
use crate::log::info::Marker;

/// The pilot's stick as the UI last read it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StickReport {
    /// Shaped and scaled, body frame.
    pub command: PilotCommand,
    /// The device is there.
    pub connected: bool,
    /// Both sticks inside their deadzones.
    pub centred: bool,
    /// When it was read (console clock).
    pub stamp_s: f64,
}

/// A live-view client's stick (`--foxglove-teleop`): its Twist as a stick report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RemoteStick {
    /// The client, as the server numbers them.
    pub client: u32,
    /// Its demand; `connected` is false once its Twist channel is gone.
    pub stick: StickReport,
}

/// What the replay's timeline asks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplayCommand {
    /// Jump to this log time.
    Seek(f64),
    /// Play or pause.
    Play(bool),
    /// Playback speed.
    Speed(f64),
}

/// Messages to the driver.
#[derive(Debug, Clone)]
pub enum ToControl {
    /// The latest stick.
    Stick(StickReport),
    /// A live-view client's latest Twist, or that it went away.
    Remote(RemoteStick),
    /// Take off, land, emergency.
    Request(Request),
    /// Put a crashed simulated vehicle back at the scene's start.
    Reset,
    /// Assist on or off.
    AssistEnabled(bool),
    /// New assist settings (validated by the driver; an error comes back in the telemetry).
    Config(Box<AssistConfig>),
    /// Replay: seek, play/pause, speed (ignored by a live loop).
    Replay(ReplayCommand),
    /// Stop.
    Quit,
}

/// Where a replay stands, sent with each telemetry message.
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

/// What the driver reports each cycle (live) or frame (replay).
#[derive(Debug, Clone)]
pub struct Telemetry {
    /// The vehicle.
    pub state: VehicleState,
    /// Flight phase.
    pub phase: Phase,
    /// Input gate.
    pub gate: GateState,
    /// Where the command came from.
    pub source: CommandSource,
    /// The live-view client whose Twists may fly (`--foxglove-teleop`), if one is sending.
    pub teleop_client: Option<u32>,
    /// `V_in`, world frame.
    pub command_mps: Vector3<f64>,
    /// What was sent.
    pub reference_mps: Vector3<f64>,
    /// The assist's output this cycle.
    pub output: AssistOutput,
    /// Assist on.
    pub assist_enabled: bool,
    /// How much the assist overrides the stick, 0 to 1.
    pub intervention: f64,
    /// The nearest point.
    pub nearest: Option<Nearest>,
    /// The vertical rangefinders' readings, centre to the surfaces below and above.
    pub ranges: VerticalRanges,
    /// A new scan in the world frame, when one arrived this cycle.
    pub scan: Option<Arc<WorldScan>>,
    /// Loop timing so far.
    pub period: PeriodSummary,
    /// How old the stick report was when a cycle flew it (device reading to command), so far.
    pub stick_age: PeriodSummary,
    /// Assist step time, microseconds.
    pub step_us: f64,
    /// Why the last settings were refused.
    pub config_error: Option<String>,
    /// The last trouble the pilot must hear of: a refused take-off and why, the link's error.
    pub notice: Option<String>,
    /// The link's name.
    pub link: String,
    /// How the link stands.
    pub link_status: LinkStatus,
    /// A flight controller's report (MAVLink vehicles), refreshed every few cycles.
    pub vehicle: Option<Arc<VehicleReport>>,
    /// The simulator's truth (clearance, collisions, a crash); `None` for a real vehicle.
    pub truth: Option<Truth>,
    /// The command mode flown.
    pub mode: CommandMode,
    /// Replaying a log: where in it, and the what-if reference.
    pub replay: Option<ReplayState>,
    /// The live view, when one is on.
    pub live: Option<crate::log::live::LiveReport>,
}

impl Telemetry {
    /// A landed vehicle at the origin on the simulator, nothing sensed: the UI's tests start
    /// from it.
    pub fn landed() -> Self {
        Telemetry {
            state: VehicleState {
                time_s: 0.0,
                position_m: nalgebra::Point3::origin(),
                attitude: nalgebra::UnitQuaternion::identity(),
                velocity_mps: Vector3::zeros(),
            },
            phase: Phase::Landed,
            gate: GateState::Open,
            source: CommandSource::Stick,
            teleop_client: None,
            command_mps: Vector3::zeros(),
            reference_mps: Vector3::zeros(),
            output: AssistOutput::default(),
            assist_enabled: true,
            intervention: 0.0,
            nearest: None,
            ranges: VerticalRanges::default(),
            scan: None,
            period: PeriodSummary::default(),
            stick_age: PeriodSummary::default(),
            step_us: 0.0,
            config_error: None,
            notice: None,
            link: "simulator".into(),
            link_status: LinkStatus::simulated(),
            vehicle: None,
            truth: None,
            mode: CommandMode::Velocity,
            replay: None,
            live: None,
        }
    }
}
