//! The control loop: its own thread, a fixed 100 Hz in real time. Each cycle it takes the
//! newest messages from the UI (stick, requests, assist settings), advances the flight phase,
//! runs the assist on the held scan, commands the link and sends the UI a [`Telemetry`]. It
//! never waits on the UI: the channels are bounded and it uses `try_send`, so a stalled window
//! only loses pictures, and a stick report that stops arriving goes stale and closes the input
//! gate (hover) within 200 ms.
//!
//! Timing: sleep to a millisecond before the deadline, then yield until it; a cycle that starts
//! more than a period late is counted as an overrun and the schedule restarts from now instead
//! of bursting to catch up.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use assist::{AssistConfig, AssistInput, AssistOutput, Avoidance, Command, ObstaclePoint};
use link::sim::operator::ScriptedOperator;
use link::{Link, LinkStatus, VehicleCommand, VehicleState};
use nalgebra::{Point3, Vector3};

use super::flight::{Demand, Flight, Phase, Request};
use super::input::gate::{GateState, InputGate};
use super::input::pilot::PilotCommand;
use super::map::WorldScan;
use super::period::{PeriodStats, PeriodSummary};
use crate::held::HeldScan;
use crate::log::record::{CycleRecord, ScanRecord};
use crate::log::recorder::Recorder;

/// Control period.
pub const PERIOD_S: f64 = 0.01;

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

/// Messages to the control loop.
#[derive(Debug, Clone)]
pub enum ToControl {
    /// The latest stick.
    Stick(StickReport),
    /// Take off, land, emergency.
    Request(Request),
    /// Assist on or off.
    AssistEnabled(bool),
    /// New assist settings (validated by the loop; an error comes back in the telemetry).
    Config(Box<AssistConfig>),
    /// Replay: seek, play/pause, speed (ignored by a live loop).
    Replay(crate::console::replay::ReplayCommand),
    /// Stop the loop.
    Quit,
}

/// The nearest sensed point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    /// Gap from the vehicle's surface.
    pub distance_m: f64,
    /// Time to contact at the present closing speed, if closing.
    pub time_to_contact_s: Option<f64>,
}

/// What the loop reports each cycle.
#[derive(Debug, Clone)]
pub struct Telemetry {
    /// The vehicle.
    pub state: VehicleState,
    /// Flight phase.
    pub phase: Phase,
    /// Input gate.
    pub gate: GateState,
    /// Flying from the script rather than the stick.
    pub scripted: bool,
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
    /// A new scan in the world frame, when one arrived this cycle.
    pub scan: Option<Arc<WorldScan>>,
    /// Loop timing so far.
    pub period: PeriodSummary,
    /// Assist step time, microseconds.
    pub step_us: f64,
    /// Why the last settings were refused.
    pub config_error: Option<String>,
    /// The link's name.
    pub link: String,
    /// How the link stands.
    pub link_status: LinkStatus,
    /// The command mode flown.
    pub angle_mode: bool,
    /// Replaying a log: where in it, and the what-if reference.
    pub replay: Option<crate::console::replay::ReplayState>,
}

/// The thesis's angle mode (3.3.2, 3.3.4): the stick is an attitude command `A_in` in
/// world-aligned axes, horizontally a fraction of the maximum tilt, on the assist's scale of
/// `angle_per_mps` units per m/s (`A_in = V_in * angle_per_mps`); the assist returns `A_ref` in
/// the same units, sent as tilt, its vertical part as a climb rate.
///
/// A tilt is an acceleration, so two things hand the vehicle to its velocity loop instead: the
/// braking guard's override (`AssistOutput::velocity_override`) and a speed envelope, the
/// stick's full speed, beyond which the vehicle tracks `A_ref`'s velocity held to that speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleMode {
    /// `angle_per_mps`: angle units per m/s (the assist's setting).
    pub per_mps: f64,
    /// Tilt of one unit of `A_ref`.
    pub max_tilt_rad: f64,
    /// The speed envelope: the stick's full speed.
    pub max_speed_mps: f64,
}

impl AngleMode {
    /// `V_in` (world frame) as `A_in`.
    pub fn angle_in(&self, v_in: &Vector3<f64>) -> Vector3<f64> {
        v_in * self.per_mps
    }

    /// `A_ref` back in m/s, for plots, arrows and the velocity loop.
    pub fn equivalent_mps(&self, a: &Vector3<f64>) -> Vector3<f64> {
        a / self.per_mps
    }

    /// `A_ref` as the attitude command at heading `yaw_rad`: forward tilt is nose-down pitch,
    /// leftward tilt is negative roll.
    pub fn attitude(&self, a_ref: &Vector3<f64>, yaw_rad: f64, yaw_rate_rps: f64) -> VehicleCommand {
        let (s, c) = yaw_rad.sin_cos();
        let forward = (c * a_ref.x + s * a_ref.y).clamp(-1.0, 1.0);
        let left = (-s * a_ref.x + c * a_ref.y).clamp(-1.0, 1.0);
        VehicleCommand::Attitude {
            roll_rad: -left * self.max_tilt_rad,
            pitch_rad: forward * self.max_tilt_rad,
            yaw_rate_rps,
            climb_rate_mps: a_ref.z / self.per_mps,
        }
    }

    /// The command for `A_ref`, or the velocity to track when the braking guard overrides or
    /// the vehicle is beyond the envelope; with the reference in m/s.
    pub fn command(
        &self,
        a_ref: &Vector3<f64>,
        velocity_override: Option<Vector3<f64>>,
        state: &VehicleState,
        yaw_rate_rps: f64,
    ) -> (VehicleCommand, Vector3<f64>) {
        let velocity = |v: Vector3<f64>| (VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps }, v);
        if let Some(v) = velocity_override {
            return velocity(v);
        }
        let asked = self.equivalent_mps(a_ref);
        if state.velocity_mps.xy().norm() > self.max_speed_mps {
            let h = asked.xy();
            let held = if h.norm() > self.max_speed_mps { h * (self.max_speed_mps / h.norm()) } else { h };
            return velocity(Vector3::new(held.x, held.y, asked.z));
        }
        (self.attitude(a_ref, state.yaw_rad(), yaw_rate_rps), asked)
    }
}

/// Everything the loop owns.
pub struct ControlLoop {
    /// The vehicle.
    pub link: Box<dyn Link + Send>,
    /// The assist.
    pub assist: Box<dyn Avoidance>,
    /// Vehicle radius, for the nearest-point gap.
    pub radius_m: f64,
    /// Phases.
    pub flight: Flight,
    /// A stick script to fly once airborne, instead of the pilot.
    pub script: Option<ScriptedOperator>,
    /// The console clock.
    pub epoch: Instant,
    /// Fly the thesis's angle mode instead of velocity mode.
    pub angle_mode: Option<AngleMode>,
    /// Record the flight.
    pub recorder: Option<Recorder>,
}

/// What the loop hands back when it stops.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Final state.
    pub state: VehicleState,
    /// Where it started.
    pub start_m: Point3<f64>,
    /// Path length flown.
    pub path_m: f64,
    /// Timing.
    pub period: PeriodSummary,
    /// The recording, closed (or why it failed).
    pub recording: Option<Result<crate::log::recorder::RecorderSummary, String>>,
}

struct Cycle {
    gate: InputGate,
    stick: StickReport,
    assist_enabled: bool,
    config_error: Option<String>,
    held: HeldScan,
    points: Vec<ObstaclePoint>,
    script_start_s: Option<f64>,
}

/// How much the assist overrides the stick, 0 to 1: `|V_ref - V_in| / |V_in|`, zero with the
/// assist off or the stick under 5 cm/s.
pub fn intervention(assist_enabled: bool, v_in: &Vector3<f64>, v_ref: &Vector3<f64>) -> f64 {
    if assist_enabled && v_in.norm() > 0.05 {
        ((v_ref - v_in).norm() / v_in.norm()).min(1.0)
    } else {
        0.0
    }
}

/// The nearest sensed point: its gap from the vehicle's surface and the time to contact.
pub fn nearest(points: &[ObstaclePoint], velocity: &Vector3<f64>, radius_m: f64) -> Option<Nearest> {
    let p = points.iter().min_by(|a, b| a.offset_m.norm_squared().total_cmp(&b.offset_m.norm_squared()))?;
    let d = p.offset_m.norm();
    let n = p.offset_m / d.max(1e-9);
    let closing = (velocity - p.velocity_mps.unwrap_or_default()).dot(&n);
    let distance_m = d - radius_m;
    Some(Nearest { distance_m, time_to_contact_s: (closing > 0.05).then(|| distance_m.max(0.0) / closing) })
}

fn body_to_world(v: &Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

impl ControlLoop {
    /// Runs until [`ToControl::Quit`] or the UI's side of the channel goes away.
    pub fn run(mut self, inbox: Receiver<ToControl>, outbox: SyncSender<Telemetry>) -> Finished {
        let start_m = self.link.state().position_m;
        let mut c = Cycle {
            gate: InputGate::default(),
            stick: StickReport::default(),
            assist_enabled: true,
            config_error: None,
            held: HeldScan::default(),
            points: Vec::new(),
            script_start_s: None,
        };
        let mut stats = PeriodStats::default();
        let period = Duration::from_secs_f64(PERIOD_S);
        let mut deadline = Instant::now();
        let mut last_start: Option<Instant> = None;
        let mut path_m = 0.0;
        'run: loop {
            let started = Instant::now();
            if let Some(last) = last_start {
                stats.record((started - last).as_secs_f64());
            }
            last_start = Some(started);
            loop {
                match inbox.try_recv() {
                    Ok(ToControl::Quit) | Err(std::sync::mpsc::TryRecvError::Disconnected) => break 'run,
                    Ok(message) => self.handle(message, &mut c),
                    Err(std::sync::mpsc::TryRecvError::Empty) => break,
                }
            }
            let before = self.link.state().position_m;
            let mut telemetry = self.cycle(&mut c);
            path_m += (self.link.state().position_m - before).norm();
            telemetry.period = stats.summary();
            match outbox.try_send(telemetry) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => break,
            }
            deadline += period;
            let now = Instant::now();
            if now > deadline + period {
                stats.overrun();
                deadline = now;
            }
            sleep_until(deadline);
        }
        let recording = self.recorder.take().map(|r| r.finish().map_err(|e| format!("{e:#}")));
        Finished { state: self.link.state(), start_m, path_m, period: stats.summary(), recording }
    }

    fn handle(&mut self, message: ToControl, c: &mut Cycle) {
        match message {
            ToControl::Stick(s) => c.stick = s,
            ToControl::Request(r) => {
                self.flight.request(r);
            }
            ToControl::AssistEnabled(on) => c.assist_enabled = on,
            ToControl::Config(config) => match assist::build_avoidance((*config).clone()) {
                Ok(a) => {
                    if let Some(angle) = &mut self.angle_mode {
                        angle.per_mps = config.angle_per_mps;
                    }
                    if let Some(r) = &self.recorder {
                        r.config(self.link.state().time_s, &config);
                    }
                    self.assist = a;
                    c.config_error = None;
                }
                Err(e) => c.config_error = Some(e.to_string()),
            },
            ToControl::Replay(_) | ToControl::Quit => {}
        }
    }

    /// The pilot's `V_in` (world frame) and yaw rate: the script once airborne if there is one,
    /// else the stick while the gate is open, else zero.
    fn pilot(&self, c: &mut Cycle, state: &VehicleState, now_s: f64) -> (Vector3<f64>, f64, bool) {
        let yaw = state.yaw_rad();
        if let Some(script) = &self.script {
            if self.flight.phase() != Phase::Flying {
                return (Vector3::zeros(), 0.0, true);
            }
            let t0 = *c.script_start_s.get_or_insert(now_s);
            let s = script.command(now_s - t0, &state.position_m, yaw);
            return (s.velocity_mps, s.yaw_rate_rps, true);
        }
        c.gate.update(c.stick.connected, now_s - c.stick.stamp_s, c.stick.centred);
        if !c.gate.is_open() {
            return (Vector3::zeros(), 0.0, false);
        }
        (body_to_world(&c.stick.command.velocity_body_mps, yaw), c.stick.command.yaw_rate_rps, false)
    }

    fn cycle(&mut self, c: &mut Cycle) -> Telemetry {
        let now_s = self.epoch.elapsed().as_secs_f64();
        let state = self.link.state();
        let raw = self.link.take_scan();
        if let (Some(r), Some(s)) = (&self.recorder, &raw) {
            r.scan(ScanRecord { received_s: state.time_s, scan: s.clone() });
        }
        let scan = raw.map(|scan| {
            c.held.replace(&scan);
            Arc::new(WorldScan::held(scan.world_from_body_position_m, &c.held))
        });
        c.held.offsets_into(&state, &mut c.points);
        let (stick, yaw_rate, scripted) = self.pilot(c, &state, now_s);
        let demand = self.flight.step(state.position_m.z, stick);
        let command_mps = match demand {
            Demand::Assisted(v) | Demand::Direct(v) => v,
            Demand::MotorsOff => Vector3::zeros(),
        };
        let assist_command = match self.angle_mode {
            Some(a) => Command::Angle(a.angle_in(&command_mps)),
            None => Command::Velocity(command_mps),
        };
        let input =
            AssistInput { command: assist_command, vehicle_velocity_mps: state.velocity_mps, points: &c.points };
        let t0 = Instant::now();
        let output = self.assist.step(&input);
        let step_us = t0.elapsed().as_secs_f64() * 1e6;
        let (command, reference_mps) = match demand {
            Demand::MotorsOff if self.flight.phase() == Phase::Emergency => {
                (VehicleCommand::Emergency, Vector3::zeros())
            }
            Demand::MotorsOff => (VehicleCommand::MotorsOff, Vector3::zeros()),
            Demand::Direct(v) => (VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps: 0.0 }, v),
            Demand::Assisted(v) => match self.angle_mode {
                Some(a) => {
                    let (a_ref, brake) = if c.assist_enabled {
                        (output.reference, output.velocity_override)
                    } else {
                        (a.angle_in(&v), None)
                    };
                    a.command(&a_ref, brake, &state, yaw_rate)
                }
                None => {
                    let r = if c.assist_enabled { output.reference } else { v };
                    (VehicleCommand::Velocity { velocity_mps: r, yaw_rate_rps: yaw_rate }, r)
                }
            },
        };
        if let Err(e) = self.link.command(&command, PERIOD_S) {
            tracing::warn!("link: {e}");
        }
        let intervention = intervention(c.assist_enabled, &command_mps, &reference_mps);
        let telemetry = Telemetry {
            state,
            phase: self.flight.phase(),
            gate: c.gate.state(),
            scripted,
            command_mps,
            reference_mps,
            nearest: nearest(&c.points, &state.velocity_mps, self.radius_m),
            output,
            assist_enabled: c.assist_enabled,
            intervention,
            scan,
            period: PeriodSummary::default(),
            step_us,
            config_error: c.config_error.clone(),
            link: self.link.name().to_owned(),
            link_status: self.link.status(),
            angle_mode: self.angle_mode.is_some(),
            replay: None,
        };
        if let Some(r) = &self.recorder {
            let stick = (!scripted).then(|| {
                let v = c.stick.command.velocity_body_mps;
                [v.x, v.y, v.z, c.stick.command.yaw_rate_rps]
            });
            r.cycle(CycleRecord::from_telemetry(&telemetry, stick, input.command.vector()));
        }
        telemetry
    }
}

/// A landed vehicle's telemetry at the origin, for the UI's tests.
#[cfg(test)]
pub(crate) fn telemetry_for_tests() -> Telemetry {
    Telemetry {
        state: VehicleState {
            time_s: 0.0,
            position_m: Point3::origin(),
            attitude: nalgebra::UnitQuaternion::identity(),
            velocity_mps: Vector3::zeros(),
        },
        phase: Phase::Landed,
        gate: GateState::Open,
        scripted: false,
        command_mps: Vector3::zeros(),
        reference_mps: Vector3::zeros(),
        output: AssistOutput::default(),
        assist_enabled: true,
        intervention: 0.0,
        nearest: None,
        scan: None,
        period: PeriodSummary::default(),
        step_us: 0.0,
        config_error: None,
        link: "simulator".into(),
        link_status: LinkStatus::simulated(),
        angle_mode: false,
        replay: None,
    }
}

/// Sleeps to about a millisecond before `deadline`, then yields until it.
fn sleep_until(deadline: Instant) {
    let now = Instant::now();
    if deadline > now + Duration::from_millis(1) {
        std::thread::sleep(deadline - now - Duration::from_millis(1));
    }
    while Instant::now() < deadline {
        std::thread::yield_now();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_gap_and_time_to_contact() {
        let points =
            [ObstaclePoint::fixed(Vector3::new(3.0, 0.0, 0.0)), ObstaclePoint::fixed(Vector3::new(0.0, 2.0, 0.0))];
        let n = nearest(&points, &Vector3::new(0.0, 1.0, 0.0), 0.5).unwrap();
        assert!((n.distance_m - 1.5).abs() < 1e-12);
        assert!((n.time_to_contact_s.unwrap() - 1.5).abs() < 1e-12);
        let away = nearest(&points, &Vector3::new(0.0, -1.0, 0.0), 0.5).unwrap();
        assert_eq!(away.time_to_contact_s, None);
        assert!(nearest(&[], &Vector3::zeros(), 0.5).is_none());
    }

    fn state_moving(velocity_mps: Vector3<f64>) -> VehicleState {
        VehicleState { velocity_mps, ..telemetry_for_tests().state }
    }

    #[test]
    fn angle_mode_maps_the_stick_to_tilt_and_back() {
        let a = AngleMode { per_mps: 0.5, max_tilt_rad: 0.2, max_speed_mps: 1.0 };
        let a_in = a.angle_in(&Vector3::new(1.0, 0.0, -0.5));
        assert_eq!(a_in, Vector3::new(0.5, 0.0, -0.25));
        assert_eq!(a.equivalent_mps(&a_in), Vector3::new(1.0, 0.0, -0.5));
        // Facing world +y, a world +x tilt is to the vehicle's right: positive roll, no pitch.
        let VehicleCommand::Attitude { roll_rad, pitch_rad, climb_rate_mps, .. } =
            a.attitude(&Vector3::new(1.0, 0.0, 0.25), std::f64::consts::FRAC_PI_2, 0.0)
        else {
            panic!("an attitude command")
        };
        assert!((roll_rad - 0.2).abs() < 1e-12 && pitch_rad.abs() < 1e-12, "{roll_rad} {pitch_rad}");
        assert!((climb_rate_mps - 0.5).abs() < 1e-12);
        let VehicleCommand::Attitude { pitch_rad, .. } = a.attitude(&Vector3::new(3.0, 0.0, 0.0), 0.0, 0.0) else {
            panic!("an attitude command")
        };
        assert_eq!(pitch_rad, 0.2, "forward is nose down, clamped to full tilt");
    }

    #[test]
    fn angle_mode_hands_over_to_the_velocity_loop_when_braking_or_too_fast() {
        let a = AngleMode { per_mps: 0.5, max_tilt_rad: 0.2, max_speed_mps: 1.0 };
        let a_ref = Vector3::new(1.0, 0.0, 0.0);
        let (c, _) = a.command(&a_ref, None, &state_moving(Vector3::new(0.5, 0.0, 0.0)), 0.0);
        assert!(matches!(c, VehicleCommand::Attitude { .. }), "{c:?}");
        let brake = Vector3::new(0.2, 0.0, 0.0);
        let (c, r) = a.command(&a_ref, Some(brake), &state_moving(Vector3::new(0.5, 0.0, 0.0)), 0.0);
        assert_eq!(c, VehicleCommand::Velocity { velocity_mps: brake, yaw_rate_rps: 0.0 });
        assert_eq!(r, brake);
        let (c, r) = a.command(&a_ref, None, &state_moving(Vector3::new(1.3, 0.0, 0.0)), 0.0);
        assert_eq!(c, VehicleCommand::Velocity { velocity_mps: Vector3::new(1.0, 0.0, 0.0), yaw_rate_rps: 0.0 });
        assert_eq!(r, Vector3::new(1.0, 0.0, 0.0), "held to the envelope");
    }

    #[test]
    fn body_commands_turn_with_the_heading() {
        let v = body_to_world(&Vector3::new(1.0, 0.0, 0.5), std::f64::consts::FRAC_PI_2);
        assert!((v - Vector3::new(0.0, 1.0, 0.5)).norm() < 1e-12);
    }
}
