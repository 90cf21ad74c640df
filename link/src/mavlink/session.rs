//! The ground station's side of one MAVLink vehicle, as pure state the network task drives: it
//! takes every decoded packet with its source address and the clock, and at each tick (50 Hz,
//! and whenever the control loop hands over a new command) says what to send.
//!
//! - **Whom it believes** ([`Believe`]): the first autopilot heartbeat (or `--target`) at its
//!   address, nothing else; loss from that sender's sequence numbers.
//! - **Streams**: once the vehicle is found, `MAV_CMD_SET_MESSAGE_INTERVAL` for each message the
//!   console needs ([`STREAMS`]), one command at a time with ACKs ([`Commands`]).
//! - **Pose**: `LOCAL_POSITION_NED` and `ATTITUDE` in our frames ([`super::frame`]), placed at
//!   the link's origin (the scene's start): the first horizontal fix maps to the origin, heights
//!   are above the local frame's ground. A short history keeps poses by the vehicle's boot time,
//!   so obstacle data is placed where the vehicle was when it was measured.
//! - **Obstacles**: `OBSTACLE_DISTANCE` sectors and `DISTANCE_SENSOR` readings become one scan in
//!   the body frame of the newest pose; unknown sectors become points at
//!   [`SessionConfig::blocked_range_m`] when [`UnknownSectors::Blocked`].
//! - **Flying**: our [`VehicleCommand`] becomes the autopilot's sequence. Each tick works out the
//!   one action the vehicle's reported state still lacks (mode, arm, take-off, land, disarm)
//!   and asks for it when no command is in flight, again after [`ACTION_SETTLE_S`] if the state
//!   did not follow. PX4: arm, `MAV_CMD_NAV_TAKEOFF` to the take-off height, then OFFBOARD once
//!   setpoints have streamed for [`super::setpoint::PX4_WARM_UP_S`] (they stream from arming
//!   on). ArduPilot: GUIDED, arm, `MAV_CMD_NAV_TAKEOFF`, and velocity setpoints once the
//!   take-off height is reached (a setpoint earlier would cut its take-off short). Land: PX4's
//!   `MAV_CMD_NAV_LAND`, ArduPilot's LAND mode. Emergency: forced disarm (`21196`).
//! - **Failsafes**: the vehicle silent (no packet) or the pilot's commands stale past
//!   [`Deadlines::hover_after_s`]: zero-velocity setpoints; past `land_after_s`: land. Setpoints
//!   keep streaming through both, so the vehicle's own loss failsafe (offboard loss, the guided
//!   timeout) only acts when nothing of ours reaches it; the report says what it would do. A
//!   land failsafe that fired with the vehicle up holds when the vehicle is heard again: it
//!   lands and stays down until the console commands motors off (its own landing).

use std::collections::VecDeque;
use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavSensorOrientation, MavState};
use mavlink::MavHeader;
use nalgebra::{Point3, UnitQuaternion, Vector3};

use super::command::{CommandEvent, Commands};
use super::frame::{attitude_from_ned, flip, world_from_ned};
use super::mode::{armed, FlightMode, CUSTOM_MODE_FLAG};
use super::obstacle::{body_points, Reading, Sector};
use super::report::{Counts, Gps, LandedState, Notice, NoticeSource, Severity, UnknownSectors, VehicleReport};
use super::sequence::{Believe, Sender, Verdict};
use super::setpoint::{Autopilot, Stream, ARDUPILOT_VELOCITY_TIMEOUT_S, PX4_OFFBOARD_LOSS_S};
use super::wire::{self, Message};
use crate::frame::{Origin, Scan, ScanPoint, VehicleCommand, VehicleState};
use crate::status::{Deadlines, Failsafe, LinkState, LinkStatus, NotReady, PoseSource};
use assist::VerticalRanges;

/// Our heartbeat's period.
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// How long an accepted action waits for the vehicle's state to show it before it is asked
/// again.
pub const ACTION_SETTLE_S: f64 = 1.5;
/// How long a refused action waits before it is asked again.
pub const REFUSED_RETRY_S: f64 = 2.0;
/// A changed setpoint goes out ahead of the stream's rate when it moved by more than this
/// (m/s, or rad/s of yaw rate).
pub const SEND_NOW_MPS: f64 = 0.02;
/// Notices kept for the console.
const NOTICES_KEPT: usize = 8;
/// Poses kept by boot time, seconds.
const HISTORY_S: f64 = 2.0;
/// A `DISTANCE_SENSOR` reading older than this is dropped from the scan.
const RANGE_FRESH_S: f64 = 0.5;
/// A `DISTANCE_SENSOR` whose direction is within 30 degrees of straight down reads the ground,
/// one within 30 degrees of straight up the ceiling.
const VERTICAL_COS: f64 = 0.866;
/// The lowest take-off a ceiling leaves ([`SessionConfig::ceiling_stop_m`]).
const MIN_TAKEOFF_M: f64 = 0.3;
/// Below this height above the local frame's ground, and reported nowhere else, the vehicle
/// counts as on the ground.
const ON_GROUND_M: f64 = 0.15;
/// The take-off counts as done this close below its height.
const TAKEOFF_DONE_M: f64 = 0.1;
/// The battery counts as low at or below this charge.
const BATTERY_LOW_PERCENT: f64 = 20.0;

/// The messages the console asks for, with their periods (`MAV_CMD_SET_MESSAGE_INTERVAL`).
pub const STREAMS: [(&str, u32, f64); 9] = [
    ("ATTITUDE", 30, 0.02),
    ("LOCAL_POSITION_NED", 32, 0.02),
    ("GLOBAL_POSITION_INT", 33, 0.2),
    ("SYS_STATUS", 1, 0.5),
    ("BATTERY_STATUS", 147, 1.0),
    ("EXTENDED_SYS_STATE", 245, 0.5),
    ("GPS_RAW_INT", 24, 0.5),
    ("DISTANCE_SENSOR", 132, 0.05),
    ("OBSTACLE_DISTANCE", 330, 0.05),
];

/// What the session is told.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionConfig {
    /// Only this system (and component), or the first autopilot heard.
    pub target: Option<(u8, Option<u8>)>,
    /// Failsafe deadlines, for the vehicle's packets and the pilot's commands alike.
    pub deadlines: Deadlines,
    /// Where the vehicle stands in our world when the link starts.
    pub origin: Origin,
    /// The take-off height above the ground, metres.
    pub takeoff_height_m: f64,
    /// With a ceiling read by an upward `DISTANCE_SENSOR` when the take-off is asked for, the
    /// take-off ends at least this far below it (the assist's stop distance, which the console
    /// sets while the assist keeps a ceiling): the autopilot climbs by itself, around the
    /// assist. `None`: the take-off height alone.
    pub ceiling_stop_m: Option<f64>,
    /// How unknown obstacle sectors count.
    pub unknown_sectors: UnknownSectors,
    /// Where a blocked unknown sector's points go, metres from the vehicle.
    pub blocked_range_m: f64,
    /// How to fly a vehicle whose heartbeat names no autopilot (`MAV_AUTOPILOT_GENERIC`);
    /// `None`: such a vehicle is not flown.
    pub generic_as: Option<Autopilot>,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            target: None,
            deadlines: Deadlines::default(),
            origin: Origin::default(),
            takeoff_height_m: 1.0,
            ceiling_stop_m: None,
            unknown_sectors: UnknownSectors::Free,
            blocked_range_m: 1.0,
            generic_as: None,
        }
    }
}

/// One step of flying the vehicle that needs a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Switch to this mode.
    SetMode(FlightMode),
    /// Arm.
    Arm,
    /// Take off to the configured height.
    Takeoff,
    /// Land where it is.
    Land,
    /// Disarm; forced (21196) cuts the motors in the air.
    Disarm {
        /// Forced.
        force: bool,
    },
}

impl std::fmt::Display for Action {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::SetMode(m) => write!(f, "mode {m:?}"),
            Self::Arm => f.write_str("arm"),
            Self::Takeoff => f.write_str("take-off"),
            Self::Land => f.write_str("land"),
            Self::Disarm { force: true } => f.write_str("forced disarm"),
            Self::Disarm { force: false } => f.write_str("disarm"),
        }
    }
}

/// Why a command was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Purpose {
    Action(Action),
    Stream(&'static str),
}

/// A command with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Request {
    command: MavCmd,
    params: [f32; 7],
    purpose: Purpose,
}

/// The pose of one moment, by the vehicle's boot time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    boot_ms: u32,
    position_m: Point3<f64>,
    attitude: UnitQuaternion<f64>,
}

/// The vehicle's state as heard.
#[derive(Debug, Clone, Copy, Default)]
struct Heard {
    custom_mode: u32,
    base_mode: u8,
    emergency: bool,
    heartbeat: bool,
}

/// The session.
#[derive(Debug, Clone)]
pub struct Session {
    config: SessionConfig,
    believe: Believe,
    autopilot: Option<Autopilot>,
    vehicle: Option<Sender>,
    heard_s: Option<f64>,
    heard: Heard,
    /// Position (ours, before the origin's offset), velocity (ours), boot time.
    local: Option<(Vector3<f64>, Vector3<f64>, u32)>,
    /// Added to the local position: the first fix maps to the origin.
    offset_m: Option<Vector3<f64>>,
    attitude: Option<UnitQuaternion<f64>>,
    history: VecDeque<Pose>,
    battery_percent: Option<f64>,
    landed: LandedState,
    gps: Option<Gps>,
    home_amsl_m: Option<f64>,
    commands: Commands,
    pending: VecDeque<Request>,
    in_flight: Option<Request>,
    streams_asked: bool,
    streams_answered: usize,
    stream: Option<Stream>,
    last_action: Option<(Action, f64, bool)>,
    takeoff_accepted: bool,
    /// The height the last take-off asked for ([`Session::takeoff_target_m`]).
    takeoff_to_m: Option<f64>,
    heartbeat_s: Option<f64>,
    notices: VecDeque<Notice>,
    counts: Counts,
    sectors: Vec<Sector>,
    sector_points_world: Vec<Point3<f64>>,
    ranges_world: Vec<(u8, Point3<f64>, f64)>,
    /// The latest downward `DISTANCE_SENSOR`'s vertical distance and when it came.
    ground: Option<(f64, f64)>,
    /// The latest upward one's.
    ceiling: Option<(f64, f64)>,
    scan_due: bool,
    failsafe: Failsafe,
    failsafe_age_s: Option<f64>,
    last_setpoint: Option<(Vector3<f64>, f64)>,
    /// The land failsafe fired with the vehicle up: it stays landing until motors-off.
    failsafe_landed: bool,
}

/// A decoded packet as the session takes it.
#[derive(Debug, Clone)]
pub struct Incoming {
    /// Where it came from (the serial line or TCP peer for streams).
    pub from: SocketAddr,
    /// Its header.
    pub header: MavHeader,
    /// Its message.
    pub message: Message,
}

impl Session {
    /// A session that has heard nothing yet.
    pub fn new(config: SessionConfig) -> Self {
        Self {
            config,
            believe: Believe::new(config.target),
            autopilot: None,
            vehicle: None,
            heard_s: None,
            heard: Heard::default(),
            local: None,
            offset_m: None,
            attitude: None,
            history: VecDeque::new(),
            battery_percent: None,
            landed: LandedState::Unknown,
            gps: None,
            home_amsl_m: None,
            commands: Commands::default(),
            pending: VecDeque::new(),
            in_flight: None,
            streams_asked: false,
            streams_answered: 0,
            stream: None,
            last_action: None,
            takeoff_accepted: false,
            takeoff_to_m: None,
            heartbeat_s: None,
            notices: VecDeque::new(),
            counts: Counts::default(),
            sectors: Vec::new(),
            sector_points_world: Vec::new(),
            ranges_world: Vec::new(),
            ground: None,
            ceiling: None,
            scan_due: false,
            failsafe: Failsafe::Land,
            failsafe_age_s: None,
            last_setpoint: None,
            failsafe_landed: false,
        }
    }

    /// The vehicle and the address it is believed at, once found.
    pub fn vehicle(&self) -> Option<(Sender, SocketAddr)> {
        self.believe.vehicle()
    }

    /// The autopilot, once found.
    pub fn autopilot(&self) -> Option<Autopilot> {
        self.autopilot
    }

    /// Seconds since the vehicle was last heard (infinite before).
    pub fn silence_s(&self, now_s: f64) -> f64 {
        self.heard_s.map_or(f64::INFINITY, |t| now_s - t)
    }

    /// A datagram that held no packet.
    pub fn garbage(&mut self) {
        self.counts.garbage += 1;
    }

    /// Takes one packet; returns what to send at once (the next command after an ACK).
    pub fn receive(&mut self, now_s: f64, packet: &Incoming) -> Vec<Message> {
        let sender = Sender { system: packet.header.system_id as u8, component: packet.header.component_id };
        let autopilot_heartbeat = match &packet.message {
            MavMessage::HEARTBEAT(hb) => wire::autopilot_or(hb, self.config.generic_as).is_some(),
            _ => false,
        };
        match self.believe.judge(packet.from, sender, packet.header.sequence, autopilot_heartbeat) {
            Verdict::Refused => {
                self.counts.refused = self.believe.refused;
                return Vec::new();
            }
            Verdict::Waiting => return Vec::new(),
            Verdict::Adopted => {
                self.vehicle = Some(sender);
                if let MavMessage::HEARTBEAT(hb) = &packet.message {
                    self.autopilot = wire::autopilot_or(hb, self.config.generic_as);
                    self.stream = self.autopilot.map(Stream::new);
                }
                let who = self.autopilot.map_or("an autopilot".to_owned(), |a| a.to_string());
                self.notice(
                    now_s,
                    Severity::Info,
                    NoticeSource::Link,
                    format!("found {who}, system {}", sender.system),
                );
            }
            Verdict::Vehicle => {}
        }
        let Some(vehicle) = self.vehicle else { return Vec::new() };
        self.counts.received += 1;
        self.heard_s = Some(now_s);
        // Other components of the vehicle's system (a camera, a companion computer) are believed
        // for what they say about the vehicle, but only the autopilot's heartbeat sets its mode.
        let from_autopilot = sender.component == vehicle.component;
        match &packet.message {
            MavMessage::HEARTBEAT(hb) if from_autopilot => {
                self.heard = Heard {
                    custom_mode: hb.custom_mode,
                    base_mode: hb.base_mode.bits(),
                    emergency: hb.system_status == MavState::MAV_STATE_EMERGENCY,
                    heartbeat: true,
                };
                if !self.armed() {
                    self.takeoff_accepted = false;
                }
            }
            MavMessage::LOCAL_POSITION_NED(m) => {
                let position = world_from_ned([m.x, m.y, m.z]);
                let velocity = world_from_ned([m.vx, m.vy, m.vz]);
                if self.offset_m.is_none() {
                    let o = self.config.origin.position_m;
                    self.offset_m = Some(Vector3::new(o.x - position.x, o.y - position.y, o.z));
                }
                self.local = Some((position, velocity, m.time_boot_ms));
                self.remember_pose(m.time_boot_ms);
            }
            MavMessage::ATTITUDE(m) => {
                self.attitude = Some(attitude_from_ned(m.roll, m.pitch, m.yaw));
            }
            MavMessage::SYS_STATUS(m) if m.battery_remaining >= 0 => {
                self.battery_percent = Some(f64::from(m.battery_remaining));
            }
            MavMessage::BATTERY_STATUS(m) if m.battery_remaining >= 0 => {
                self.battery_percent = Some(f64::from(m.battery_remaining));
            }
            MavMessage::EXTENDED_SYS_STATE(m) => self.landed = LandedState::from_wire(m.landed_state as u8),
            MavMessage::GPS_RAW_INT(m) => {
                self.gps = Some(Gps { fix_type: m.fix_type as u8, satellites: m.satellites_visible });
            }
            MavMessage::GLOBAL_POSITION_INT(m) => {
                self.home_amsl_m = Some(f64::from(m.alt - m.relative_alt) / 1000.0);
            }
            MavMessage::STATUSTEXT(m) => {
                let text = String::from_utf8_lossy(&m.text[..]).trim_end_matches('\0').trim().to_owned();
                if !text.is_empty() {
                    self.notice(now_s, Severity::from_wire(m.severity as u8), NoticeSource::Vehicle, text);
                }
            }
            MavMessage::OBSTACLE_DISTANCE(m) => self.obstacle_distance(now_s, m),
            MavMessage::DISTANCE_SENSOR(m) => self.distance_sensor(now_s, m),
            MavMessage::COMMAND_ACK(m) => {
                let events = self.commands.ack(m.command as u16, m.result as u8, now_s);
                return self.events(now_s, events);
            }
            _ => {}
        }
        Vec::new()
    }

    /// The clock moved on, and the control loop wants `command`, handed over `command_age_s`
    /// ago (`changed`: just now, different from the last): what to send now. A changed
    /// velocity goes out at once, ahead of the stream's rate, if it moved by more than
    /// [`SEND_NOW_MPS`].
    pub fn tick(&mut self, now_s: f64, command: &VehicleCommand, command_age_s: f64, changed: bool) -> Vec<Message> {
        let mut out = Vec::new();
        if self.heartbeat_s.is_none_or(|t| now_s - t >= HEARTBEAT_PERIOD_S - 1e-9) {
            self.heartbeat_s = Some(now_s);
            out.push(wire::gcs_heartbeat());
        }
        self.update_failsafe(now_s, command_age_s);
        match command {
            VehicleCommand::MotorsOff | VehicleCommand::Emergency => self.failsafe_landed = false,
            _ if self.failsafe == Failsafe::Land && !self.failsafe_landed && (self.in_air() || self.armed()) => {
                self.failsafe_landed = true;
                let text = "land failsafe: the vehicle lands and stays down; land (hold L) to fly again".to_owned();
                self.notice(now_s, Severity::Warning, NoticeSource::Link, text);
            }
            _ => {}
        }
        let (Some(vehicle), Some(autopilot)) = (self.vehicle, self.autopilot) else { return out };
        if !self.streams_asked {
            self.streams_asked = true;
            for (name, id, period_s) in STREAMS {
                let mut params = [0.0f32; 7];
                params[0] = id as f32;
                params[1] = (period_s * 1e6) as f32;
                self.request(
                    now_s,
                    Request { command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, params, purpose: Purpose::Stream(name) },
                    &mut out,
                );
            }
        }
        let events = self.commands.poll(now_s);
        out.extend(self.events(now_s, events));

        let (wish, velocity) = self.wish(command);
        if let Some(action) = self.next_action(now_s, wish, autopilot) {
            self.act(now_s, action, &mut out);
        }
        if let Some((v, yaw_rate)) = velocity {
            let streaming = self.armed()
                && match autopilot {
                    // Streams from arming on: OFFBOARD needs it warm before the switch.
                    Autopilot::Px4 => true,
                    Autopilot::ArduPilot => self.takeoff_done() && self.mode() == Some(FlightMode::External),
                };
            let fly = self.takeoff_done() && self.mode() == Some(FlightMode::External);
            let (v, yaw_rate) = if fly { (v, yaw_rate) } else { (Vector3::zeros(), 0.0) };
            let moved = self.last_setpoint.is_none_or(|(last_v, last_yaw)| {
                (last_v - v).norm() > SEND_NOW_MPS || (last_yaw - yaw_rate).abs() > SEND_NOW_MPS
            });
            if streaming && (self.stream.is_some_and(|s| s.due(now_s)) || (changed && moved)) {
                self.last_setpoint = Some((v, yaw_rate));
                out.push(wire::velocity_setpoint(vehicle, (now_s * 1000.0) as u32, &v, yaw_rate));
                if let Some(s) = &mut self.stream {
                    s.sent(now_s);
                }
                self.counts.setpoints += 1;
            }
        }
        out
    }

    /// What the command and failsafe ask of the vehicle, and the setpoint if it is to fly.
    fn wish(&self, command: &VehicleCommand) -> (Wish, Option<(Vector3<f64>, f64)>) {
        let in_air = self.in_air();
        match (command, self.failsafe) {
            (VehicleCommand::Emergency, _) => (Wish::Cut, None),
            (VehicleCommand::MotorsOff, _) | (_, Failsafe::Land) => {
                (if in_air { Wish::Land } else { Wish::Down }, None)
            }
            // A landing failsafe holds once the vehicle is heard again: it does not take off
            // or fly on by itself, until the console lands (motors off) and takes off anew.
            _ if self.failsafe_landed => (if in_air { Wish::Land } else { Wish::Down }, None),
            (VehicleCommand::Velocity { velocity_mps, yaw_rate_rps }, Failsafe::None) => {
                (Wish::Fly, Some((*velocity_mps, *yaw_rate_rps)))
            }
            // Hover; an attitude command (refused at the command line for MAVLink) also holds.
            (VehicleCommand::Velocity { .. } | VehicleCommand::Attitude { .. }, _) => {
                (if in_air || self.armed() { Wish::Fly } else { Wish::Down }, Some((Vector3::zeros(), 0.0)))
            }
        }
    }

    /// The one action the vehicle still lacks for `wish`.
    fn next_action(&self, now_s: f64, wish: Wish, autopilot: Autopilot) -> Option<Action> {
        if self.local.is_none() || !self.heard.heartbeat {
            return None;
        }
        let armed = self.armed();
        let mode = self.mode();
        match wish {
            Wish::Cut => armed.then_some(Action::Disarm { force: true }),
            Wish::Land => (mode != Some(FlightMode::Land)).then_some(Action::Land),
            Wish::Down => (armed && mode != Some(FlightMode::Land)).then_some(Action::Disarm { force: false }),
            Wish::Fly => {
                let in_air = self.in_air();
                match autopilot {
                    Autopilot::ArduPilot if mode != Some(FlightMode::External) => {
                        Some(Action::SetMode(FlightMode::External))
                    }
                    _ if !armed => Some(Action::Arm),
                    _ if !in_air && !self.takeoff_accepted => Some(Action::Takeoff),
                    Autopilot::Px4
                        if self.takeoff_done()
                            && mode != Some(FlightMode::External)
                            && self.stream.is_some_and(|s| s.ready_for_mode_switch(now_s)) =>
                    {
                        Some(Action::SetMode(FlightMode::External))
                    }
                    _ => None,
                }
            }
        }
    }

    fn act(&mut self, now_s: f64, action: Action, out: &mut Vec<Message>) {
        if self.commands.busy() || !self.pending.is_empty() {
            return;
        }
        if let Some((last, at_s, refused)) = self.last_action {
            let wait = if refused { REFUSED_RETRY_S } else { ACTION_SETTLE_S };
            if last == action && now_s - at_s < wait {
                return;
            }
        }
        let Some(autopilot) = self.autopilot else { return };
        let nan = f32::NAN;
        let (command, params) = match action {
            Action::Arm => (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            Action::Disarm { force } => (
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [0.0, if force { 21196.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            Action::Takeoff => {
                let target = self.takeoff_target_m(now_s);
                self.takeoff_to_m = Some(target);
                let h = target as f32;
                // PX4 takes an altitude above mean sea level, ArduPilot one above home.
                let altitude = match autopilot {
                    Autopilot::Px4 => self.home_amsl_m.map_or(nan, |home| home as f32 + h),
                    Autopilot::ArduPilot => h,
                };
                (MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, nan, nan, nan, altitude])
            }
            Action::Land => match autopilot {
                Autopilot::Px4 => (MavCmd::MAV_CMD_NAV_LAND, [0.0, 0.0, 0.0, nan, nan, nan, nan]),
                Autopilot::ArduPilot => set_mode(autopilot, FlightMode::Land),
            },
            Action::SetMode(mode) => set_mode(autopilot, mode),
        };
        self.last_action = Some((action, now_s, false));
        self.request(now_s, Request { command, params, purpose: Purpose::Action(action) }, out);
    }

    fn request(&mut self, now_s: f64, request: Request, out: &mut Vec<Message>) {
        self.pending.push_back(request);
        if let Some(event) = self.commands.request(request.command as u16, now_s) {
            out.extend(self.events(now_s, vec![event]));
        }
    }

    /// Acts on the command protocol's events: sends, and notices for refusals and timeouts.
    fn events(&mut self, now_s: f64, events: Vec<CommandEvent>) -> Vec<Message> {
        let mut out = Vec::new();
        let Some(vehicle) = self.vehicle else { return out };
        for event in events {
            match event {
                CommandEvent::Send { confirmation, .. } => {
                    if confirmation == 0 {
                        self.in_flight = self.pending.pop_front();
                    }
                    if let Some(r) = self.in_flight {
                        out.push(wire::command_long(vehicle, r.command, r.params, confirmation));
                        self.counts.commands += 1;
                    }
                }
                CommandEvent::Accepted { .. } => {
                    if let Some(r) = self.in_flight.take() {
                        match r.purpose {
                            Purpose::Stream(_) => self.streams_answered += 1,
                            Purpose::Action(Action::Takeoff) => self.takeoff_accepted = true,
                            Purpose::Action(_) => {}
                        }
                    }
                }
                CommandEvent::Refused { result, .. } => {
                    if let Some(r) = self.in_flight.take() {
                        self.refused(now_s, r, &result.to_string());
                    }
                }
                CommandEvent::TimedOut { attempts, .. } => {
                    if let Some(r) = self.in_flight.take() {
                        self.refused(now_s, r, &format!("no answer after {attempts} sends"));
                    }
                }
            }
        }
        out
    }

    fn refused(&mut self, now_s: f64, request: Request, why: &str) {
        let what = match request.purpose {
            Purpose::Stream(name) => {
                self.streams_answered += 1;
                format!("{name} stream")
            }
            Purpose::Action(action) => {
                if let Some(last) = &mut self.last_action {
                    if last.0 == action {
                        *last = (action, now_s, true);
                    }
                }
                match action {
                    Action::SetMode(mode) => {
                        format!("mode {}", self.autopilot.map_or(format!("{mode:?}"), |a| mode.name(a)))
                    }
                    other => other.to_string(),
                }
            }
        };
        let severity = match request.purpose {
            Purpose::Stream(_) => Severity::Warning,
            Purpose::Action(_) => Severity::Error,
        };
        self.notice(now_s, severity, NoticeSource::Link, format!("{what}: {why}"));
    }

    fn notice(&mut self, now_s: f64, severity: Severity, source: NoticeSource, text: String) {
        if self.notices.len() == NOTICES_KEPT {
            self.notices.pop_front();
        }
        self.notices.push_back(Notice { time_s: now_s, severity, source, text });
    }

    fn update_failsafe(&mut self, now_s: f64, command_age_s: f64) {
        let d = self.config.deadlines;
        let silence = self.silence_s(now_s);
        let (vehicle, stale) = (d.failsafe(silence), d.failsafe(command_age_s));
        let failsafe = if rank(vehicle) >= rank(stale) { vehicle } else { stale };
        if failsafe != self.failsafe {
            let age = if vehicle == failsafe { silence } else { command_age_s };
            self.failsafe_age_s = (failsafe != Failsafe::None && age.is_finite()).then_some(age);
            if failsafe != Failsafe::None && self.vehicle.is_some() {
                let why = if vehicle == failsafe { "the vehicle is silent" } else { "the pilot's commands stopped" };
                let text = format!("{why} ({age:.2} s): {failsafe}");
                self.notice(now_s, Severity::Warning, NoticeSource::Link, text);
            }
            self.failsafe = failsafe;
        }
    }

    fn armed(&self) -> bool {
        armed(self.heard.base_mode)
    }

    fn mode(&self) -> Option<FlightMode> {
        let autopilot = self.autopilot?;
        self.heard.heartbeat.then(|| FlightMode::decode(autopilot, self.heard.custom_mode))
    }

    /// Height above the local frame's ground.
    fn height_m(&self) -> Option<f64> {
        self.local.map(|(p, _, _)| p.z)
    }

    fn in_air(&self) -> bool {
        match self.landed {
            LandedState::InAir | LandedState::TakingOff | LandedState::Landing => true,
            LandedState::OnGround => false,
            LandedState::Unknown => self.armed() && self.height_m().is_some_and(|h| h > ON_GROUND_M),
        }
    }

    /// The height a take-off asked for now climbs to: the configured one, or lower, at the
    /// stop distance below a fresh ceiling reading ([`SessionConfig::ceiling_stop_m`]), but
    /// never below [`MIN_TAKEOFF_M`].
    fn takeoff_target_m(&self, now_s: f64) -> f64 {
        let height = self.config.takeoff_height_m;
        let below_ceiling = match (self.config.ceiling_stop_m, self.ranges(now_s).ceiling_m, self.height_m()) {
            (Some(stop_m), Some(ceiling_m), Some(z_m)) => z_m + ceiling_m - stop_m,
            _ => f64::INFINITY,
        };
        height.min(below_ceiling).max(MIN_TAKEOFF_M.min(height))
    }

    /// The take-off has reached its height (or the vehicle was already flying).
    fn takeoff_done(&self) -> bool {
        let target = self.takeoff_to_m.unwrap_or(self.config.takeoff_height_m);
        self.height_m().is_some_and(|h| h >= target - TAKEOFF_DONE_M) || (self.in_air() && !self.takeoff_accepted)
    }

    fn pose_now(&self) -> Option<(Point3<f64>, UnitQuaternion<f64>, Vector3<f64>)> {
        let (p, v, _) = self.local?;
        let offset = self.offset_m?;
        Some((Point3::from(p + offset), self.attitude.unwrap_or_else(UnitQuaternion::identity), v))
    }

    fn remember_pose(&mut self, boot_ms: u32) {
        let Some((position_m, attitude, _)) = self.pose_now() else { return };
        self.history.push_back(Pose { boot_ms, position_m, attitude });
        while self.history.front().is_some_and(|p| f64::from(boot_ms.saturating_sub(p.boot_ms)) / 1000.0 > HISTORY_S) {
            self.history.pop_front();
        }
    }

    /// The pose nearest the vehicle's boot time `boot_ms` (the newest if that time is not in
    /// the history, as for a sensor stamping another clock).
    fn pose_at(&self, boot_ms: u32) -> Option<Pose> {
        let newest = *self.history.back()?;
        let oldest = *self.history.front()?;
        if boot_ms > newest.boot_ms || boot_ms < oldest.boot_ms {
            return Some(newest);
        }
        self.history.iter().min_by_key(|p| p.boot_ms.abs_diff(boot_ms)).copied()
    }

    fn obstacle_distance(&mut self, now_s: f64, m: &mavlink::dialects::ardupilotmega::OBSTACLE_DISTANCE_DATA) {
        let boot_ms = (m.time_usec / 1000) as u32;
        let Some(pose) = self.pose_at(boot_ms) else { return };
        let yaw = pose.attitude.euler_angles().2;
        let sectors = match wire::obstacle_distance(m).sectors(yaw) {
            Ok(s) => s,
            Err(e) => {
                self.notice(now_s, Severity::Warning, NoticeSource::Link, e);
                return;
            }
        };
        // Bins are horizontal: level them with the vehicle's heading alone, not its tilt.
        let heading = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        let mut points = body_points(&sectors);
        if self.config.unknown_sectors == UnknownSectors::Blocked {
            let blocked: Vec<Sector> = sectors
                .iter()
                .filter(|s| s.reading == Reading::Unknown)
                .map(|s| Sector { reading: Reading::Obstacle(self.config.blocked_range_m), ..*s })
                .collect();
            points.extend(body_points(&blocked));
        }
        self.sector_points_world = points.iter().map(|p| pose.position_m + heading * p).collect();
        self.sectors = sectors;
        self.scan_due = true;
    }

    fn distance_sensor(&mut self, now_s: f64, m: &mavlink::dialects::ardupilotmega::DISTANCE_SENSOR_DATA) {
        let Some(pose) = self.pose_at(m.time_boot_ms) else { return };
        self.ranges_world.retain(|(id, _, _)| *id != m.id);
        let d = m.current_distance;
        let body = flip(&sensor_direction_frd(m.orientation, m.quaternion));
        let world = pose.attitude * body;
        let valid = d > m.min_distance && d < m.max_distance;
        if valid {
            self.ranges_world.push((m.id, pose.position_m + pose.attitude * (body * (f64::from(d) / 100.0)), now_s));
        }
        // A sensor looking down (within 30 degrees of the vertical, after the vehicle's tilt)
        // reads the ground: its vertical part is the height the assist keeps a floor at; one
        // looking up reads the ceiling the same way. A reading outside its limits means nothing
        // within them.
        let vertical = valid.then_some((f64::from(d) / 100.0 * world.z.abs(), now_s));
        if world.z <= -VERTICAL_COS {
            self.ground = vertical;
        } else if world.z >= VERTICAL_COS {
            self.ceiling = vertical;
        }
        self.scan_due = true;
    }

    /// The vertical distances to the ground and to the ceiling from the latest downward and
    /// upward `DISTANCE_SENSOR`s, each while it is fresh (as the scan keeps its readings).
    pub fn ranges(&self, now_s: f64) -> VerticalRanges {
        let fresh = |r: Option<(f64, f64)>| r.filter(|(_, at)| now_s - at <= RANGE_FRESH_S).map(|(h, _)| h);
        VerticalRanges { ground_m: fresh(self.ground), ceiling_m: fresh(self.ceiling) }
    }

    /// The obstacle data since the last call as one scan, in the newest pose's body frame.
    pub fn take_scan(&mut self, now_s: f64) -> Option<Scan> {
        if !self.scan_due {
            return None;
        }
        self.scan_due = false;
        self.ranges_world.retain(|(_, _, at)| now_s - at <= RANGE_FRESH_S);
        let (position, attitude, _) = self.pose_now()?;
        let body_from_world = attitude.inverse();
        let points = self
            .sector_points_world
            .iter()
            .chain(self.ranges_world.iter().map(|(_, p, _)| p))
            .map(|p| ScanPoint {
                position_body_m: body_from_world * (p - position),
                velocity_world_mps: Vector3::zeros(),
                object_id: None,
            })
            .collect();
        Some(Scan {
            capture_time_s: now_s,
            world_from_body_position_m: position,
            world_from_body_rotation: attitude,
            points,
        })
    }

    /// The vehicle's state at `now_s` (at the origin, level, until it reports a pose).
    pub fn state(&self, now_s: f64) -> VehicleState {
        match self.pose_now() {
            Some((position_m, attitude, velocity_mps)) => {
                VehicleState { time_s: now_s, position_m, attitude, velocity_mps }
            }
            None => VehicleState {
                time_s: now_s,
                position_m: self.config.origin.position_m,
                attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, self.config.origin.yaw_rad),
                velocity_mps: Vector3::zeros(),
            },
        }
    }

    /// The link's status at `now_s`.
    pub fn status(&self, now_s: f64) -> LinkStatus {
        let silence = self.silence_s(now_s);
        let fresh = silence <= self.config.deadlines.hover_after_s;
        let state = match self.vehicle {
            None => LinkState::Connecting,
            Some(_) if !fresh => LinkState::Lost,
            Some(_) if self.in_air() => LinkState::Flying,
            Some(_) => LinkState::Ready,
        };
        let not_ready = match state {
            LinkState::Connecting | LinkState::Lost => Some(NotReady::NoTelemetry),
            _ if self.local.is_none() => Some(NotReady::NoPosition),
            _ if self.heard.emergency => Some(NotReady::VehicleEmergency),
            _ if self.streams_answered < STREAMS.len() => Some(NotReady::Configuring),
            LinkState::Flying => Some(NotReady::NotOnGround),
            _ => None,
        };
        LinkStatus {
            state,
            data_age_s: Some(silence),
            battery_percent: self.battery_percent,
            battery_low: self.battery_percent.is_some_and(|b| b <= BATTERY_LOW_PERCENT),
            failsafe: self.failsafe,
            failsafe_age_s: self.failsafe_age_s,
            pose: PoseSource::Autopilot,
            vehicle_emergency: self.heard.emergency,
            not_ready,
            refused_packets: self.believe.refused,
            signed: Some(false),
        }
    }

    /// The vehicle's report at `now_s`.
    pub fn report(&self, now_s: f64) -> VehicleReport {
        let loss = self.believe.loss;
        VehicleReport {
            autopilot: self.autopilot,
            system: self.vehicle.map(|v| (v.system, v.component)),
            mode: match (self.autopilot, self.mode()) {
                (Some(a), Some(m)) => m.name(a),
                _ => "unknown".to_owned(),
            },
            armed: self.armed(),
            landed: self.landed,
            gps: self.gps,
            loss_percent: loss.fraction() * 100.0,
            counts: self.counts(),
            notices: self.notices.iter().cloned().collect(),
            if_setpoints_stop: self.if_setpoints_stop(now_s),
            sectors: self.sectors.clone(),
            unknown_sectors: self.config.unknown_sectors,
        }
    }

    /// What the vehicle does by itself when our setpoints stop, while they matter (flying in
    /// its external-control mode).
    fn if_setpoints_stop(&self, now_s: f64) -> Option<String> {
        if self.mode() != Some(FlightMode::External) || !self.in_air() {
            return None;
        }
        let gives_up = self.stream.and_then(|s| s.vehicle_gives_up_s());
        let when = gives_up.map_or(String::new(), |t| format!(" (in {:.1} s without one)", (t - now_s).max(0.0)));
        Some(match self.autopilot? {
            Autopilot::Px4 => format!(
                "PX4 leaves OFFBOARD {PX4_OFFBOARD_LOSS_S:.0} s after the last setpoint (COM_OF_LOSS_T) and does COM_OBL_RC_ACT{when}"
            ),
            Autopilot::ArduPilot => format!(
                "ArduPilot stops {ARDUPILOT_VELOCITY_TIMEOUT_S:.0} s after the last velocity setpoint and holds in GUIDED{when}"
            ),
        })
    }

    /// Whether the vehicle is in its land mode (PX4's AUTO.LAND, ArduPilot's LAND).
    pub fn landing(&self) -> bool {
        self.mode() == Some(FlightMode::Land)
    }

    /// Counts so far.
    pub fn counts(&self) -> Counts {
        Counts { lost: self.believe.loss.lost, refused: self.believe.refused, ..self.counts }
    }

    /// A packet went out.
    pub fn sent(&mut self) {
        self.counts.sent += 1;
    }
}

/// What the command and failsafe want of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wish {
    /// In the air, flying setpoints.
    Fly,
    /// Landing.
    Land,
    /// On the ground, disarmed.
    Down,
    /// Motors cut now.
    Cut,
}

fn rank(f: Failsafe) -> u8 {
    match f {
        Failsafe::None => 0,
        Failsafe::Hover => 1,
        Failsafe::Land => 2,
    }
}

/// `MAV_CMD_DO_SET_MODE` for `mode`: PX4 takes its main and sub mode, ArduPilot its number.
fn set_mode(autopilot: Autopilot, mode: FlightMode) -> (MavCmd, [f32; 7]) {
    let custom = mode.encode(autopilot).unwrap_or(0);
    let (main, sub) = match autopilot {
        Autopilot::Px4 => ((custom >> 16) & 0xff, (custom >> 24) & 0xff),
        Autopilot::ArduPilot => (custom, 0),
    };
    (MavCmd::MAV_CMD_DO_SET_MODE, [f32::from(CUSTOM_MODE_FLAG), main as f32, sub as f32, 0.0, 0.0, 0.0, 0.0])
}

/// A range sensor's direction in the body FRD frame, from `MAV_SENSOR_ORIENTATION` (yaw steps of
/// 45 degrees clockwise, up, down) or, for `MAV_SENSOR_ROTATION_CUSTOM`, its quaternion
/// (`w, x, y, z`, rotating the body's x axis onto the sensor's).
pub fn sensor_direction_frd(orientation: MavSensorOrientation, quaternion: [f32; 4]) -> Vector3<f64> {
    let k = orientation as u32;
    match k {
        0..=7 => {
            let yaw = f64::from(k) * std::f64::consts::FRAC_PI_4;
            Vector3::new(yaw.cos(), yaw.sin(), 0.0)
        }
        24 => Vector3::new(0.0, 0.0, -1.0),
        25 => Vector3::new(0.0, 0.0, 1.0),
        _ => {
            let [w, x, y, z] = quaternion.map(f64::from);
            let q = nalgebra::Quaternion::new(w, x, y, z);
            if q.norm() < 1e-6 {
                Vector3::x()
            } else {
                UnitQuaternion::from_quaternion(q) * Vector3::x()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::wire::dialect::{
        MavAutopilot, MavFrame, MavModeFlag, MavType, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
        OBSTACLE_DISTANCE_DATA,
    };
    use proptest::prelude::*;

    fn adopted() -> (Session, SocketAddr) {
        let mut s = Session::new(SessionConfig { unknown_sectors: UnknownSectors::Blocked, ..Default::default() });
        let from: SocketAddr = "127.0.0.1:14580".parse().unwrap();
        let hb = Message::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        });
        let header = |sequence| MavHeader { system_id: 1, component_id: 1, sequence };
        s.receive(0.0, &Incoming { from, header: header(0), message: hb });
        let pos = Message::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { z: -1.0, ..Default::default() });
        s.receive(0.0, &Incoming { from, header: header(1), message: pos });
        (s, from)
    }

    proptest! {
        /// Any datagram from the vehicle's address: the wire decoder and the session take it or
        /// refuse it, never panic, and what reaches the assist is finite.
        #[test]
        fn any_bytes_from_the_vehicle_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300), magic in any::<bool>()) {
            let (mut s, from) = adopted();
            let mut data = bytes.clone();
            if magic {
                data.insert(0, 0xFD);
            }
            if let Ok(packets) = wire::decode_all(&data) {
                for (header, message) in packets {
                    s.receive(0.1, &Incoming { from, header, message });
                }
            }
            s.tick(0.2, &VehicleCommand::MotorsOff, 0.0, false);
            if let Some(scan) = s.take_scan(0.2) {
                prop_assert!(scan.points.iter().all(|p| p.position_body_m.iter().all(|v| v.is_finite())));
            }
        }

        /// Obstacle messages with any fields (increments of zero, NaN offsets, any frame, any
        /// ranges): points that are finite, or a notice that names the field.
        #[test]
        fn any_obstacle_fields_give_finite_points_or_a_notice(
            distances in proptest::collection::vec(any::<u16>(), 72),
            increment in any::<u8>(),
            increment_f in any::<f32>(),
            angle_offset in any::<f32>(),
            min_cm in any::<u16>(),
            max_cm in any::<u16>(),
            body in any::<bool>(),
            range in (any::<u16>(), any::<u16>(), any::<u16>(), 0u32..101, any::<[f32; 4]>()),
        ) {
            let (mut s, from) = adopted();
            let mut d = [0u16; 72];
            d.copy_from_slice(&distances);
            let od = Message::OBSTACLE_DISTANCE(OBSTACLE_DISTANCE_DATA {
                time_usec: 0,
                distances: d,
                increment,
                min_distance: min_cm,
                max_distance: max_cm,
                increment_f,
                angle_offset,
                frame: if body { MavFrame::MAV_FRAME_BODY_FRD } else { MavFrame::MAV_FRAME_LOCAL_NED },
                ..Default::default()
            });
            let (cur, lo, hi, orientation, quaternion) = range;
            let orientation = num_orientation(orientation);
            let ds = Message::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
                current_distance: cur,
                min_distance: lo,
                max_distance: hi,
                orientation,
                quaternion,
                ..Default::default()
            });
            let header = |sequence| MavHeader { system_id: 1, component_id: 1, sequence };
            s.receive(0.1, &Incoming { from, header: header(2), message: od });
            s.receive(0.1, &Incoming { from, header: header(3), message: ds });
            if let Some(scan) = s.take_scan(0.1) {
                for p in &scan.points {
                    prop_assert!(p.position_body_m.iter().all(|v| v.is_finite()), "{:?}", p.position_body_m);
                }
            }
        }
    }

    #[test]
    fn vertical_distance_sensors_give_the_ground_and_the_ceiling_while_fresh_and_in_their_limits() {
        let (mut s, from) = adopted();
        let mut sequence = 2;
        let mut send = |s: &mut Session, at_s: f64, cm: u16, orientation: MavSensorOrientation| {
            let ds = Message::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
                current_distance: cm,
                min_distance: 10,
                max_distance: 600,
                orientation,
                id: orientation as u8,
                ..Default::default()
            });
            s.receive(
                at_s,
                &Incoming { from, header: MavHeader { system_id: 1, component_id: 1, sequence }, message: ds },
            );
            sequence += 1;
        };
        let ground = |s: &Session, at_s: f64| s.ranges(at_s).ground_m;
        let ceiling = |s: &Session, at_s: f64| s.ranges(at_s).ceiling_m;
        assert_eq!(s.ranges(0.1), VerticalRanges::default(), "nothing read yet");
        send(&mut s, 0.1, 120, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270);
        assert_eq!(s.ranges(0.1), VerticalRanges { ground_m: Some(1.2), ceiling_m: None });
        // A forward sensor is an obstacle point, neither the ground nor the ceiling.
        send(&mut s, 0.2, 300, MavSensorOrientation::MAV_SENSOR_ROTATION_NONE);
        assert_eq!(s.ranges(0.2), VerticalRanges { ground_m: Some(1.2), ceiling_m: None });
        // One facing up (pitch 90) reads the ceiling.
        send(&mut s, 0.2, 80, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_90);
        assert_eq!(s.ranges(0.2), VerticalRanges { ground_m: Some(1.2), ceiling_m: Some(0.8) });
        let scan = s.take_scan(0.2).unwrap();
        assert_eq!(
            scan.points.iter().filter(|p| p.position_body_m.z < -1.0).count(),
            1,
            "the ground return is in the scan too"
        );
        assert_eq!(scan.points.iter().filter(|p| p.position_body_m.z > 0.7).count(), 1, "and the ceiling's");
        assert_eq!(ground(&s, 0.1 + RANGE_FRESH_S + 0.01), None, "stale");
        assert_eq!(ceiling(&s, 0.1 + RANGE_FRESH_S + 0.01), Some(0.8), "read later");
        // Beyond its limits it reads nothing there, which clears the floor or the ceiling.
        send(&mut s, 0.3, 700, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270);
        assert_eq!(ground(&s, 0.3), None);
        send(&mut s, 0.3, 5, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_90);
        assert_eq!(ceiling(&s, 0.3), None);
    }

    /// Orientations by their wire value (0..=100), the unknown ones as the custom rotation.
    fn num_orientation(v: u32) -> MavSensorOrientation {
        match v {
            0 => MavSensorOrientation::MAV_SENSOR_ROTATION_NONE,
            1..=7 => MavSensorOrientation::MAV_SENSOR_ROTATION_YAW_90,
            24 => MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_90,
            25 => MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
            _ => MavSensorOrientation::MAV_SENSOR_ROTATION_CUSTOM,
        }
    }
}
