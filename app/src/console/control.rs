//! The live control loop: its own thread, a fixed 100 Hz in real time. Each cycle it takes the
//! newest messages from the UI (stick, requests, assist settings), then flies one
//! [`FlightCycle::fly`] with the console's pilot (the stick through the input gate, or a script
//! once airborne, through the flight phases) and sends the UI a [`Telemetry`]. It never waits
//! on the UI: the channels are bounded and it uses `try_send`, so a stalled window only loses
//! pictures, and a stick report that stops arriving goes stale and closes the input gate
//! (hover) within 200 ms.
//!
//! A take-off, whether asked for by the pilot or by a script's automatic start, waits for the
//! link to report itself ready ([`link::LinkStatus::not_ready`]); until then it is refused with
//! the reason on screen. A link that refuses commands is logged once per burst of refusals.
//!
//! Priority: the loop asks for a real-time priority (SCHED_FIFO) and runs at the default one
//! where the system refuses; everything else of the console runs in the background.
//!
//! Timing: sleep to a millisecond before the deadline, then yield until it; a cycle that starts
//! more than a period late is counted as an overrun and the schedule restarts from now instead
//! of bursting to catch up.

use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use link::sim::operator::ScriptedOperator;
use link::{Link, Truth, VehicleState};
use nalgebra::{Point3, Vector3};

use super::input::gate::InputGate;
use super::protocol::{RemoteStick, StickReport, Telemetry, ToControl};
use crate::flight::stats::{PeriodStats, PeriodSummary};
use crate::flight::{CommandSource, CycleSink, FlightCycle, Phase, Phases, PilotDemand, Request, CONTROL_PERIOD_S};
use crate::log::recorder::{Recorder, RecorderSummary};
use link::video::VideoFeed;

/// Everything the loop owns.
pub struct ControlLoop {
    link: Box<dyn Link + Send>,
    cycle: FlightCycle,
    phases: Phases,
    script: Option<ScriptedOperator>,
    epoch: Instant,
    recorder: Option<Recorder>,
    video: Option<Arc<VideoFeed>>,
    video_units: Vec<link::video::EncodedFrame>,
    video_recorded: u64,
}

/// What the loop hands back when it stops.
#[derive(Debug)]
pub struct Finished {
    /// Final state.
    pub state: VehicleState,
    /// Where it started.
    pub start_m: Point3<f64>,
    /// Path length flown.
    pub path_m: f64,
    /// Timing.
    pub period: PeriodSummary,
    /// The stick's age when flown: from the device's reading to the command.
    pub stick_age: PeriodSummary,
    /// How long each cycle's own work took (its start to its telemetry sent): what is left of
    /// the period is the scheduler's.
    pub work: PeriodSummary,
    /// Each scan's age when a cycle took it, from its capture.
    pub scan_age: PeriodSummary,
    /// Scans the cycle's preparer dropped.
    pub scans_dropped: u64,
    /// Video units handed to the recorder (those received after the last cycle are not).
    pub video_recorded: u64,
    /// Whether the loop ran at a real-time priority ([`link::background::run_in_realtime`]).
    pub realtime: bool,
    /// The simulator's truth at the end; `None` for a real vehicle.
    pub truth: Option<Truth>,
    /// The recording, closed (or why it failed).
    pub recording: Option<anyhow::Result<RecorderSummary>>,
}

/// What the loop remembers between cycles besides its parts.
#[derive(Default)]
struct Memory {
    gate: InputGate,
    stick: StickReport,
    /// A live-view client's stick (`--foxglove-teleop`), through a gate of its own.
    remote: Option<RemoteStick>,
    remote_gate: InputGate,
    assist_disabled: bool,
    config_error: Option<String>,
    notice: Option<String>,
    script_start_s: Option<f64>,
    script_took_off: bool,
    refusing: bool,
    stick_age: PeriodStats,
    scan_age: PeriodStats,
    /// The link's vehicle report, refreshed every [`REPORT_EVERY_CYCLES`].
    vehicle: Option<std::sync::Arc<link::mavlink::report::VehicleReport>>,
    cycles: u64,
}

/// How often the vehicle report is copied out of the link (it carries bins and notices).
const REPORT_EVERY_CYCLES: u64 = 10;

fn body_to_world(v: &Vector3<f64>, yaw_rad: f64) -> Vector3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}

impl ControlLoop {
    /// A loop flying `link` through `cycle`, the vehicle landed in `phases`, on the console's
    /// clock `epoch`.
    pub fn new(link: Box<dyn Link + Send>, cycle: FlightCycle, phases: Phases, epoch: Instant) -> Self {
        Self {
            link,
            cycle,
            phases,
            script: None,
            epoch,
            recorder: None,
            video: None,
            video_units: Vec::new(),
            video_recorded: 0,
        }
    }

    /// Flies `script` instead of the pilot: the loop takes off by itself once the link is
    /// ready, and starts the script when airborne.
    pub fn with_script(mut self, script: ScriptedOperator) -> Self {
        self.script = Some(script);
        self
    }

    /// Records the flight (its settings at once).
    pub fn with_recorder(mut self, recorder: Recorder) -> Self {
        recorder.settings(self.link.state().time_s, &self.cycle.settings());
        self.recorder = Some(recorder);
        self
    }

    /// Records the camera's access units from `feed` (its tap) into the flight log, each stamped
    /// on the vehicle's clock at its arrival.
    pub fn with_video(mut self, feed: Arc<VideoFeed>) -> Self {
        self.video = Some(feed);
        self
    }

    /// Runs until [`ToControl::Quit`] or the UI's side of the channel goes away.
    pub fn run(mut self, inbox: Receiver<ToControl>, outbox: SyncSender<Telemetry>) -> Finished {
        // A real-time priority where the system grants one: then no other thread of the console
        // (the window, a software renderer, the sensor) delays a cycle's start.
        let realtime = match link::background::run_in_realtime() {
            Ok(()) => {
                tracing::info!("the control loop runs at a real-time priority (SCHED_FIFO)");
                true
            }
            Err(e) => {
                tracing::info!(
                    "the control loop runs at the default priority ({e}); allow real-time \
                     priorities (RLIMIT_RTPRIO, e.g. limits.conf `rtprio`) for steadier cycles"
                );
                false
            }
        };
        let start_m = self.link.state().position_m;
        let mut m = Memory::default();
        let mut stats = PeriodStats::default();
        let mut work = PeriodStats::default();
        let period = Duration::from_secs_f64(CONTROL_PERIOD_S);
        let mut deadline = Instant::now();
        let mut last_start: Option<Instant> = None;
        let mut path_m = 0.0;
        // From the last cycle's position, not from this cycle's start: a real vehicle's pose
        // moves between cycles (navdata arrives on its own thread), the simulator's inside one.
        let mut last_m = start_m;
        'run: loop {
            let started = Instant::now();
            if let Some(last) = last_start {
                stats.record((started - last).as_secs_f64());
            }
            last_start = Some(started);
            loop {
                match inbox.try_recv() {
                    Ok(ToControl::Quit) | Err(TryRecvError::Disconnected) => break 'run,
                    Ok(message) => self.handle(message, &mut m),
                    Err(TryRecvError::Empty) => break,
                }
            }
            let mut telemetry = self.step(&mut m);
            let now_m = self.link.state().position_m;
            path_m += (now_m - last_m).norm();
            last_m = now_m;
            telemetry.period = stats.summary();
            telemetry.stick_age = m.stick_age.summary();
            match outbox.try_send(telemetry) {
                Ok(()) | Err(TrySendError::Full(_)) => {}
                Err(TrySendError::Disconnected(_)) => break,
            }
            work.record(started.elapsed().as_secs_f64());
            deadline += period;
            let now = Instant::now();
            if now > deadline + period {
                stats.overrun();
                deadline = now;
            }
            sleep_until(deadline);
        }
        let recording = self.recorder.take().map(Recorder::finish);
        Finished {
            state: self.link.state(),
            start_m,
            path_m,
            period: stats.summary(),
            stick_age: m.stick_age.summary(),
            work: work.summary(),
            scan_age: m.scan_age.summary(),
            scans_dropped: self.cycle.scans_dropped(),
            video_recorded: self.video_recorded,
            realtime,
            truth: self.link.truth(),
            recording,
        }
    }

    /// Takes a request, refusing a take-off the link is not ready for; whether it was taken.
    fn request(&mut self, request: Request, m: &mut Memory) -> bool {
        if request == Request::Takeoff && self.phases.phase() == Phase::Landed {
            if let Some(why) = self.link.status().not_ready {
                m.notice = Some(format!("take-off refused: {}", why.reason()));
                return false;
            }
        }
        let taken = self.phases.request(request);
        if taken {
            m.notice = None;
        }
        taken
    }

    fn handle(&mut self, message: ToControl, m: &mut Memory) {
        match message {
            ToControl::Stick(s) => m.stick = s,
            // The newest client to send flies; one that left lets the next send take over.
            ToControl::Remote(r) => match m.remote {
                Some(now) if now.client != r.client && !r.stick.connected => {}
                _ => m.remote = Some(r),
            },
            ToControl::Request(r) => {
                self.request(r, m);
            }
            ToControl::Reset => {
                if self.link.reset() {
                    self.phases.reset();
                    m.notice = None;
                } else {
                    m.notice = Some(format!("{} cannot be reset", self.link.name()));
                }
            }
            ToControl::AssistEnabled(on) => m.assist_disabled = !on,
            ToControl::Config(config) => match self.cycle.reconfigure(*config) {
                Ok(()) => {
                    if let Some(r) = &self.recorder {
                        r.settings(self.link.state().time_s, &self.cycle.settings());
                    }
                    m.config_error = None;
                }
                Err(e) => m.config_error = Some(e.to_string()),
            },
            ToControl::Replay(_) | ToControl::Quit => {}
        }
    }

    /// The pilot's demand: the script once airborne if there is one, else the stick while the
    /// gate is open, else a hover; through the flight phases.
    fn pilot(
        m: &mut Memory,
        phases: &mut Phases,
        script: Option<&ScriptedOperator>,
        state: &VehicleState,
        headroom_m: Option<f64>,
        now_s: f64,
    ) -> PilotDemand {
        let yaw = state.yaw_rad();
        let (v_in, yaw_rate_rps, source, stick) = match script {
            Some(_) if phases.phase() != Phase::Flying => (Vector3::zeros(), 0.0, CommandSource::Script, None),
            Some(script) => {
                let t0 = *m.script_start_s.get_or_insert(now_s);
                let s = script.command(now_s - t0, &state.position_m, yaw);
                (s.velocity_mps, s.yaw_rate_rps, CommandSource::Script, None)
            }
            None => {
                m.gate.update(m.stick.connected, now_s - m.stick.stamp_s, m.stick.centred);
                let remote = m.remote.map(|r| r.stick);
                if let Some(r) = &remote {
                    m.remote_gate.update(r.connected, now_s - r.stamp_s, r.centred);
                }
                // The console's own stick, moved, always flies; a client flies while the stick
                // is centred (or absent) and the client's gate is open.
                let local = m.gate.is_open();
                let flying = match remote {
                    Some(r) if m.remote_gate.is_open() && (!local || m.stick.centred) => {
                        Some((r, CommandSource::Teleop))
                    }
                    _ if local => Some((m.stick, CommandSource::Stick)),
                    _ => None,
                };
                match flying {
                    Some((s, source)) => {
                        m.stick_age.record((now_s - s.stamp_s).max(0.0));
                        let c = s.command;
                        let v = c.velocity_body_mps;
                        let stick = [v.x, v.y, v.z, c.yaw_rate_rps];
                        (body_to_world(&v, yaw), c.yaw_rate_rps, source, Some(stick))
                    }
                    None => (Vector3::zeros(), 0.0, CommandSource::Held, None),
                }
            }
        };
        let demand = phases.step(state.position_m.z, v_in, headroom_m);
        PilotDemand { demand, yaw_rate_rps, source, stick, phase: phases.phase(), assist_enabled: !m.assist_disabled }
    }

    fn step(&mut self, m: &mut Memory) -> Telemetry {
        let now_s = self.epoch.elapsed().as_secs_f64();
        // A script takes off by itself, once, as soon as the link lets it (until then the
        // refusal's reason is on screen).
        if self.script.is_some() && !m.script_took_off && self.phases.phase() == Phase::Landed {
            m.script_took_off = self.request(Request::Takeoff, m);
        }
        let sink = self.recorder.as_ref().map(|r| r as &dyn CycleSink);
        let (phases, script) = (&mut self.phases, self.script.as_ref());
        let flown = self.cycle.fly(
            self.link.as_mut(),
            CONTROL_PERIOD_S,
            |state, headroom_m| Self::pilot(m, phases, script, state, headroom_m, now_s),
            sink,
        );
        match (&flown.command_error, m.refusing) {
            (Some(e), false) => {
                tracing::warn!(
                    "link {}: {e}; further refusals are not logged until it takes a command",
                    self.link.name()
                );
                m.notice = Some(format!("link: {e}"));
                m.refusing = true;
            }
            (None, true) => {
                tracing::info!("link {}: takes commands again", self.link.name());
                m.refusing = false;
            }
            _ => {}
        }
        if let (Some(feed), Some(recorder)) = (&self.video, &self.recorder) {
            // The units arrived on the console's clock; the log's is the vehicle's: each is
            // stamped as long before this cycle's state as it arrived before now.
            feed.take_encoded(&mut self.video_units);
            let now = Instant::now();
            for unit in self.video_units.drain(..) {
                let age_s = now.saturating_duration_since(unit.received).as_secs_f64();
                recorder.video(flown.state.time_s - age_s, unit.annex_b);
                self.video_recorded += 1;
            }
        }
        if let Some(scan) = &flown.scan {
            m.scan_age.record((flown.state.time_s - scan.capture_time_s).max(0.0));
        }
        let out = flown.outcome;
        if m.cycles.is_multiple_of(REPORT_EVERY_CYCLES) {
            let report = self.link.vehicle_report();
            if let (Some(r), Some(recorder)) = (&report, &self.recorder) {
                if m.vehicle.as_deref() != Some(r) {
                    recorder.vehicle(flown.state.time_s, r);
                }
            }
            m.vehicle = report.map(std::sync::Arc::new);
        }
        m.cycles += 1;
        Telemetry {
            state: flown.state,
            phase: flown.pilot.phase,
            gate: if flown.pilot.source == CommandSource::Teleop { m.remote_gate.state() } else { m.gate.state() },
            source: flown.pilot.source,
            teleop_client: m.remote.filter(|r| r.stick.connected).map(|r| r.client),
            command_mps: out.command_mps,
            reference_mps: out.reference_mps,
            nearest: out.nearest,
            ranges: out.ranges,
            assist_enabled: flown.pilot.assist_enabled,
            intervention: out.intervention,
            // The cycle holds the new scan's points in the world already.
            scan: flown.scan.is_some().then(|| self.cycle.held().world_scan()),
            period: PeriodSummary::default(),
            stick_age: PeriodSummary::default(),
            step_us: out.step_us,
            config_error: m.config_error.clone(),
            notice: m.notice.clone(),
            link: self.link.name().to_owned(),
            link_status: flown.link,
            vehicle: m.vehicle.clone(),
            truth: flown.truth,
            mode: out.mode,
            replay: None,
            live: self.recorder.as_ref().and_then(Recorder::live_report),
            output: out.output,
        }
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
    fn body_commands_turn_with_the_heading() {
        let v = body_to_world(&Vector3::new(1.0, 0.0, 0.5), std::f64::consts::FRAC_PI_2);
        assert!((v - Vector3::new(0.0, 1.0, 0.5)).norm() < 1e-12);
    }
}
