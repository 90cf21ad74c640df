//! Our stand-in for a PX4 or ArduPilot flight controller, as pure state for
//! `groundstation emulate-mavlink`: it flies the simulator and behaves, for what the console
//! uses, as those autopilots document (it is not SITL, and no autopilot code is in it):
//!
//! - HEARTBEAT at 1 Hz with the autopilot's id, armed flag and `custom_mode` ([`super::mode`]);
//!   streams at default rates until `MAV_CMD_SET_MESSAGE_INTERVAL` sets them (`-1` stops one,
//!   `0` restores its default); every command answered with `COMMAND_ACK`.
//! - Arming only on the ground; PX4 and ArduPilot disarm by themselves after
//!   [`AUTO_DISARM_S`] armed on the ground without taking off. Forced disarm (`21196`) cuts the
//!   motors anywhere.
//! - PX4: `MAV_CMD_NAV_TAKEOFF` (altitude above sea level; NaN: `MIS_TAKEOFF_ALT`, 2.5 m) goes to
//!   AUTO.TAKEOFF, then AUTO.LOITER at the height; OFFBOARD is refused (temporarily) unless
//!   setpoints arrived within [`super::setpoint::PX4_MAX_GAP_S`]; in OFFBOARD, a setpoint gap
//!   of `COM_OF_LOSS_T` ([`super::setpoint::PX4_OFFBOARD_LOSS_S`]) switches to AUTO.LOITER with a
//!   STATUSTEXT. `MAV_CMD_NAV_LAND` goes to AUTO.LAND (0.7 m/s, `MPC_LAND_SPEED`), which disarms
//!   on touchdown.
//! - ArduPilot: take-off only in GUIDED and armed (altitude above home); a velocity setpoint in
//!   GUIDED replaces the take-off, and none for 3 s stops the vehicle
//!   ([`super::setpoint::ARDUPILOT_VELOCITY_TIMEOUT_S`]); LAND descends at 0.5 m/s
//!   (`LAND_SPEED`) and disarms on touchdown.
//! - `OBSTACLE_DISTANCE`: 72 bins of 5 degrees, body-aligned (`MAV_FRAME_BODY_FRD`), cast
//!   horizontally against the scene from the vehicle's centre, 0.2 m to [`OBSTACLE_RANGE_M`];
//!   bins behind the vehicle can be reported unknown ([`AutopilotConfig::rear_unknown`]) as a
//!   forward-looking sensor would. `DISTANCE_SENSOR`: one forward rangefinder and one looking
//!   down (`MAV_SENSOR_ROTATION_PITCH_270`, along the body's down axis, as a vehicle's terrain
//!   rangefinder), and one looking up (`MAV_SENSOR_ROTATION_PITCH_90`) when the scene's vehicle
//!   has an upward rangefinder (`vehicle.upward_rangefinder_m`), each on the stream's every turn.

use mavlink::dialects::ardupilotmega::{
    GpsFixType, MavAutopilot, MavCmd, MavDistanceSensor, MavFrame, MavLandedState, MavMessage, MavModeFlag, MavResult,
    MavSensorOrientation, MavSeverity, MavState, MavType, ATTITUDE_DATA, COMMAND_ACK_DATA, DISTANCE_SENSOR_DATA,
    EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA, GPS_RAW_INT_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    OBSTACLE_DISTANCE_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA,
};
use nalgebra::{Point3, Vector3};

use super::frame::{attitude_to_ned, flip_yaw_rate, ned_from_world, world_from_ned};
use super::mode::{FlightMode, ARMED_FLAG, CUSTOM_MODE_FLAG};
use super::setpoint::{Autopilot, ARDUPILOT_VELOCITY_TIMEOUT_S, PX4_MAX_GAP_S, PX4_OFFBOARD_LOSS_S};
use super::wire::Message;
use crate::frame::VehicleCommand;
use crate::scene::Scene;
use crate::sim::Simulator;

/// Armed on the ground this long without a take-off, the autopilot disarms.
pub const AUTO_DISARM_S: f64 = 10.0;
/// The emulated range sensor's reach.
pub const OBSTACLE_RANGE_M: f64 = 10.0;
/// PX4's `MIS_TAKEOFF_ALT`.
const PX4_TAKEOFF_ALT_M: f64 = 2.5;
/// Climb rate of the autopilot's own take-off.
const TAKEOFF_CLIMB_MPS: f64 = 1.0;
/// Home, as PX4's SITL puts it (Zurich), and its altitude above sea level.
const HOME_LAT_DEG: f64 = 47.397742;
const HOME_LON_DEG: f64 = 8.545594;
const HOME_AMSL_M: f64 = 488.0;
/// The rangefinder's and the bins' minimum distance.
const MIN_RANGE_CM: u16 = 20;

/// The message ids the emulator streams, with their default periods (0: off by default).
const STREAMS: [(u32, f64); 9] = [
    (30, 0.1),  // ATTITUDE
    (32, 0.1),  // LOCAL_POSITION_NED
    (33, 0.2),  // GLOBAL_POSITION_INT
    (1, 1.0),   // SYS_STATUS
    (147, 0.0), // BATTERY_STATUS
    (245, 1.0), // EXTENDED_SYS_STATE
    (24, 1.0),  // GPS_RAW_INT
    (132, 0.0), // DISTANCE_SENSOR
    (330, 0.0), // OBSTACLE_DISTANCE
];

/// What the emulated autopilot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutopilotConfig {
    /// Which autopilot it behaves as.
    pub autopilot: Autopilot,
    /// Its system id.
    pub system_id: u8,
    /// Report the bins behind the vehicle (beyond 90 degrees off the nose) as unknown.
    pub rear_unknown: bool,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        Self { autopilot: Autopilot::Px4, system_id: 1, rear_unknown: false }
    }
}

/// What the vehicle is doing by itself.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Task {
    /// Nothing: on the ground, or holding.
    Hold,
    /// Climbing to this height above the ground.
    Takeoff(f64),
    /// Descending to touchdown.
    Land,
    /// Following velocity setpoints.
    Velocity,
}

/// The emulated flight controller.
#[derive(Debug)]
pub struct EmulatedAutopilot {
    config: AutopilotConfig,
    sim: Simulator,
    resting_z_m: f64,
    /// Whether the vehicle has an upward rangefinder to report.
    upward_range: bool,
    start_m: Point3<f64>,
    mode: FlightMode,
    armed: bool,
    armed_s: f64,
    cut: bool,
    task: Task,
    setpoint: Option<(Vector3<f64>, f64, f64)>,
    intervals: Vec<(u32, f64, f64)>,
    heartbeat_s: f64,
    outbox: Vec<Message>,
    battery_percent: f64,
    min_obstacle_clearance_m: f64,
    now_s: f64,
}

impl EmulatedAutopilot {
    /// A disarmed vehicle on the ground at `scene`'s start.
    pub fn new(scene: &Scene, config: AutopilotConfig) -> Self {
        let mut landed = scene.clone();
        landed.vehicle.start[2] = scene.vehicle.radius_m;
        let sim = Simulator::new(&landed).without_sensor();
        let start_m = sim.state().position_m;
        Self {
            config,
            sim,
            resting_z_m: scene.vehicle.radius_m,
            upward_range: scene.vehicle.upward_rangefinder_m > 0.0,
            start_m,
            mode: FlightMode::Position,
            armed: false,
            armed_s: 0.0,
            cut: false,
            task: Task::Hold,
            setpoint: None,
            intervals: STREAMS.iter().map(|&(id, period)| (id, period, 0.0)).collect(),
            heartbeat_s: f64::NEG_INFINITY,
            outbox: Vec::new(),
            battery_percent: 100.0,
            min_obstacle_clearance_m: f64::INFINITY,
            now_s: 0.0,
        }
    }

    /// The simulated vehicle (its truth: pose, contacts).
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// The smallest true gap to an obstacle (the ground left out) so far.
    pub fn min_obstacle_clearance_m(&self) -> f64 {
        self.min_obstacle_clearance_m
    }

    /// The mode now.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }

    /// Whether it is armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    fn height_m(&self) -> f64 {
        self.sim.state().position_m.z - self.resting_z_m
    }

    fn on_ground(&self) -> bool {
        self.height_m() < 0.05
    }

    fn say(&mut self, severity: MavSeverity, text: &str) {
        self.outbox.push(MavMessage::STATUSTEXT(STATUSTEXT_DATA { severity, text: text.into(), ..Default::default() }));
    }

    fn set_mode(&mut self, mode: FlightMode) {
        self.mode = mode;
        self.task = match mode {
            FlightMode::Land => Task::Land,
            FlightMode::External if self.config.autopilot == Autopilot::Px4 => Task::Velocity,
            _ => match self.task {
                Task::Takeoff(h) if mode == FlightMode::External || mode == FlightMode::Takeoff => Task::Takeoff(h),
                _ => Task::Hold,
            },
        };
    }

    /// Takes one message from the ground station at `now_s`; the answers go to the outbox.
    pub fn receive(&mut self, now_s: f64, message: &Message) {
        match message {
            MavMessage::COMMAND_LONG(c) if c.target_system == self.config.system_id || c.target_system == 0 => {
                let result = self.command(now_s, c.command, [c.param1, c.param2, c.param3, c.param7]);
                self.outbox.push(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                    command: c.command,
                    result,
                    ..Default::default()
                }));
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) if s.target_system == self.config.system_id => {
                let v = world_from_ned([s.vx, s.vy, s.vz]);
                self.setpoint = Some((v, flip_yaw_rate(f64::from(s.yaw_rate)), now_s));
                if self.config.autopilot == Autopilot::ArduPilot && self.mode == FlightMode::External && self.armed {
                    self.task = Task::Velocity;
                }
            }
            _ => {}
        }
    }

    fn command(&mut self, now_s: f64, command: MavCmd, p: [f32; 4]) -> MavResult {
        let ap = self.config.autopilot;
        match command {
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                let default = STREAMS.iter().find(|(i, _)| *i == id).map(|(_, d)| *d);
                match self.intervals.iter_mut().find(|(i, _, _)| *i == id) {
                    Some(entry) => {
                        entry.1 = match p[1] {
                            x if x < 0.0 => 0.0,
                            0.0 => default.unwrap_or(0.0),
                            x => f64::from(x) / 1e6,
                        };
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                    None => MavResult::MAV_RESULT_UNSUPPORTED,
                }
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM if p[0] >= 0.5 => {
                if self.armed {
                    MavResult::MAV_RESULT_ACCEPTED
                } else if !self.on_ground() {
                    MavResult::MAV_RESULT_DENIED
                } else if ap == Autopilot::ArduPilot && self.mode == FlightMode::Land {
                    self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "Arm: Mode not armable");
                    MavResult::MAV_RESULT_FAILED
                } else {
                    self.armed = true;
                    self.armed_s = now_s;
                    self.cut = false;
                    self.say(MavSeverity::MAV_SEVERITY_INFO, "Armed by external command");
                    MavResult::MAV_RESULT_ACCEPTED
                }
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let forced = (p[1] - 21196.0).abs() < 0.5;
                if !self.armed {
                    MavResult::MAV_RESULT_ACCEPTED
                } else if forced {
                    self.armed = false;
                    self.cut = !self.on_ground();
                    self.task = Task::Hold;
                    self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "Forced disarm: motors cut");
                    MavResult::MAV_RESULT_ACCEPTED
                } else if self.on_ground() {
                    self.disarm("Disarmed by external command");
                    MavResult::MAV_RESULT_ACCEPTED
                } else {
                    self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "Disarm denied: not landed");
                    MavResult::MAV_RESULT_DENIED
                }
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !self.armed {
                    self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "Takeoff denied: disarmed");
                    return MavResult::MAV_RESULT_DENIED;
                }
                let height = match ap {
                    Autopilot::Px4 if p[3].is_finite() => f64::from(p[3]) - HOME_AMSL_M,
                    Autopilot::Px4 => PX4_TAKEOFF_ALT_M,
                    Autopilot::ArduPilot if self.mode != FlightMode::External => {
                        return MavResult::MAV_RESULT_FAILED;
                    }
                    Autopilot::ArduPilot => f64::from(p[3]),
                };
                if !height.is_finite() || height < 0.3 {
                    return MavResult::MAV_RESULT_DENIED;
                }
                if ap == Autopilot::Px4 {
                    self.mode = FlightMode::Takeoff;
                }
                self.task = Task::Takeoff(height);
                self.say(MavSeverity::MAV_SEVERITY_INFO, "Takeoff detected");
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                if !self.armed {
                    return MavResult::MAV_RESULT_DENIED;
                }
                self.set_mode(FlightMode::Land);
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let custom = match ap {
                    Autopilot::Px4 => ((p[1] as u32) << 16) | ((p[2] as u32) << 24),
                    Autopilot::ArduPilot => p[1] as u32,
                };
                let mode = FlightMode::decode(ap, custom);
                if matches!(mode, FlightMode::Other(_)) {
                    return MavResult::MAV_RESULT_UNSUPPORTED;
                }
                let fresh = self.setpoint.is_some_and(|(_, _, at)| now_s - at <= PX4_MAX_GAP_S);
                if ap == Autopilot::Px4 && mode == FlightMode::External && !fresh {
                    self.say(MavSeverity::MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available");
                    return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
                }
                self.set_mode(mode);
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    fn disarm(&mut self, why: &str) {
        self.armed = false;
        self.task = Task::Hold;
        if self.config.autopilot == Autopilot::Px4 || self.mode == FlightMode::Land {
            self.mode = if self.config.autopilot == Autopilot::Px4 { FlightMode::Hold } else { FlightMode::Land };
        }
        self.say(MavSeverity::MAV_SEVERITY_INFO, why);
    }

    /// Advances the vehicle by `dt_s` to `now_s`: its own tasks, the loss rules, the physics.
    pub fn step(&mut self, now_s: f64, dt_s: f64) {
        self.now_s = now_s;
        let ap = self.config.autopilot;
        let setpoint_age = self.setpoint.map_or(f64::INFINITY, |(_, _, at)| now_s - at);
        if ap == Autopilot::Px4 && self.mode == FlightMode::External && setpoint_age > PX4_OFFBOARD_LOSS_S {
            self.mode = FlightMode::Hold;
            self.task = Task::Hold;
            self.say(MavSeverity::MAV_SEVERITY_WARNING, "Failsafe: offboard lost, holding position");
        }
        if self.armed && self.on_ground() && matches!(self.task, Task::Hold) && now_s - self.armed_s > AUTO_DISARM_S {
            self.disarm("Disarmed: no takeoff");
        }
        let height = self.height_m();
        let command = if !self.armed {
            if self.cut {
                VehicleCommand::Emergency
            } else {
                VehicleCommand::MotorsOff
            }
        } else {
            match self.task {
                Task::Hold => VehicleCommand::Velocity { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 },
                Task::Takeoff(target) => {
                    if height >= target - 0.05 {
                        self.task = Task::Hold;
                        if ap == Autopilot::Px4 {
                            self.mode = FlightMode::Hold;
                        }
                    }
                    let climb = (target - height).clamp(0.1, TAKEOFF_CLIMB_MPS);
                    VehicleCommand::Velocity { velocity_mps: Vector3::new(0.0, 0.0, climb), yaw_rate_rps: 0.0 }
                }
                Task::Land => {
                    let speed = if ap == Autopilot::Px4 { 0.7 } else { 0.5 };
                    // Slower over the last half metre, as both do near the ground.
                    let descent = if height < 0.5 { speed * 0.5 } else { speed };
                    // Touchdown is the ground's contact, not a height: cutting the motors a few
                    // centimetres up drops the vehicle harder than the touchdown limit.
                    if self.sim.on_ground() {
                        self.disarm("Landing detected");
                        VehicleCommand::MotorsOff
                    } else {
                        VehicleCommand::Velocity { velocity_mps: Vector3::new(0.0, 0.0, -descent), yaw_rate_rps: 0.0 }
                    }
                }
                Task::Velocity => match self.setpoint {
                    Some((v, yaw_rate, at)) if ap == Autopilot::Px4 || now_s - at <= ARDUPILOT_VELOCITY_TIMEOUT_S => {
                        VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps: yaw_rate }
                    }
                    _ => VehicleCommand::Velocity { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 },
                },
            }
        };
        self.sim.step(&command, dt_s);
        if let Some(c) = self.sim.contacts().obstacle_clearance_m {
            self.min_obstacle_clearance_m = self.min_obstacle_clearance_m.min(c);
        }
        self.battery_percent = (self.battery_percent - dt_s * if self.armed { 0.05 } else { 0.0 }).max(0.0);
    }

    /// Everything due at `now_s`: the heartbeat, the streams at their intervals, and the
    /// answers and STATUSTEXTs since the last call.
    pub fn outgoing(&mut self, now_s: f64) -> Vec<Message> {
        let mut out = std::mem::take(&mut self.outbox);
        if now_s - self.heartbeat_s >= 1.0 {
            self.heartbeat_s = now_s;
            out.push(self.heartbeat());
        }
        let due: Vec<u32> = self
            .intervals
            .iter_mut()
            .filter(|(_, period, _)| *period > 0.0)
            .filter_map(|(id, period, last)| {
                (now_s - *last >= *period - 1e-6).then(|| {
                    *last = now_s;
                    *id
                })
            })
            .collect();
        for id in due {
            out.extend(self.telemetry(id, now_s));
            if id == 132 {
                out.push(self.vertical_range(now_s, false));
                if self.upward_range {
                    out.push(self.vertical_range(now_s, true));
                }
            }
        }
        out
    }

    fn boot_ms(&self, now_s: f64) -> u32 {
        (now_s * 1000.0) as u32
    }

    fn heartbeat(&self) -> Message {
        let (autopilot, mavtype) = match self.config.autopilot {
            Autopilot::Px4 => (MavAutopilot::MAV_AUTOPILOT_PX4, MavType::MAV_TYPE_QUADROTOR),
            Autopilot::ArduPilot => (MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, MavType::MAV_TYPE_QUADROTOR),
        };
        let mut base = CUSTOM_MODE_FLAG;
        if self.armed {
            base |= ARMED_FLAG;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.mode.encode(self.config.autopilot).unwrap_or(0),
            mavtype,
            autopilot,
            base_mode: MavModeFlag::from_bits_truncate(base),
            system_status: if self.armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
            mavlink_version: 3,
        })
    }

    fn telemetry(&self, id: u32, now_s: f64) -> Option<Message> {
        let s = self.sim.state();
        let boot = self.boot_ms(now_s);
        let local = s.position_m - self.start_m;
        let [x, y, z] = ned_from_world(&local);
        Some(match id {
            30 => {
                let (roll, pitch, yaw) = attitude_to_ned(&s.attitude);
                MavMessage::ATTITUDE(ATTITUDE_DATA {
                    time_boot_ms: boot,
                    roll: roll as f32,
                    pitch: pitch as f32,
                    yaw: yaw as f32,
                    ..Default::default()
                })
            }
            32 => {
                let [vx, vy, vz] = ned_from_world(&s.velocity_mps);
                MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { time_boot_ms: boot, x, y, z, vx, vy, vz })
            }
            33 => {
                let metres_per_deg = 111_320.0;
                let lat = HOME_LAT_DEG + f64::from(x) / metres_per_deg;
                let lon = HOME_LON_DEG + f64::from(y) / (metres_per_deg * HOME_LAT_DEG.to_radians().cos());
                let relative_mm = (-f64::from(z) * 1000.0) as i32;
                MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: boot,
                    lat: (lat * 1e7) as i32,
                    lon: (lon * 1e7) as i32,
                    alt: (HOME_AMSL_M * 1000.0) as i32 + relative_mm,
                    relative_alt: relative_mm,
                    ..Default::default()
                })
            }
            1 => MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                voltage_battery: (15_200.0 + 1600.0 * self.battery_percent / 100.0) as u16,
                battery_remaining: self.battery_percent.round() as i8,
                ..Default::default()
            }),
            147 => MavMessage::BATTERY_STATUS(mavlink::dialects::ardupilotmega::BATTERY_STATUS_DATA {
                battery_remaining: self.battery_percent.round() as i8,
                ..Default::default()
            }),
            245 => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                landed_state: match (self.on_ground(), self.task) {
                    (true, Task::Takeoff(_)) if self.armed => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                    (true, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                    (false, Task::Takeoff(_)) => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
                    (false, Task::Land) => MavLandedState::MAV_LANDED_STATE_LANDING,
                    (false, _) => MavLandedState::MAV_LANDED_STATE_IN_AIR,
                },
                ..Default::default()
            }),
            24 => MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: u64::from(boot) * 1000,
                fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
                satellites_visible: 12,
                ..Default::default()
            }),
            132 => {
                let forward = s.attitude * Vector3::x();
                let level = Vector3::new(forward.x, forward.y, 0.0).try_normalize(1e-9)?;
                self.distance_sensor(boot, &level, 0, MavSensorOrientation::MAV_SENSOR_ROTATION_NONE)
            }
            330 => MavMessage::OBSTACLE_DISTANCE(self.obstacle_distance(now_s)),
            _ => return None,
        })
    }

    /// The downward rangefinder's `DISTANCE_SENSOR` (the range along the body's down axis), or
    /// with `up` the upward one's (along its up axis).
    fn vertical_range(&self, now_s: f64, up: bool) -> Message {
        let (axis, id, orientation) = if up {
            (Vector3::z(), 2, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_90)
        } else {
            (-Vector3::z(), 1, MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270)
        };
        self.distance_sensor(self.boot_ms(now_s), &(self.sim.state().attitude * axis), id, orientation)
    }

    /// A laser `DISTANCE_SENSOR` with `id` and `orientation`: the range from the vehicle's
    /// centre along `direction` (world frame), within 0.2 m to [`OBSTACLE_RANGE_M`].
    fn distance_sensor(
        &self,
        boot_ms: u32,
        direction: &Vector3<f64>,
        id: u8,
        orientation: MavSensorOrientation,
    ) -> Message {
        let cm = self.range_cm(&self.sim.state().position_m, direction);
        MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
            time_boot_ms: boot_ms,
            min_distance: MIN_RANGE_CM,
            max_distance: (OBSTACLE_RANGE_M * 100.0) as u16,
            current_distance: cm.min((OBSTACLE_RANGE_M * 100.0) as u16),
            mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_LASER,
            id,
            orientation,
            ..Default::default()
        })
    }

    /// The range along `direction` from `origin`, cm (`max + 1` when nothing is in reach).
    fn range_cm(&self, origin: &Point3<f64>, direction: &Vector3<f64>) -> u16 {
        let world = self.sim.world().at(self.sim.state().time_s);
        match world.cast(origin, direction, OBSTACLE_RANGE_M) {
            Some(hit) => (hit.distance_m * 100.0).round().max(1.0) as u16,
            None => (OBSTACLE_RANGE_M * 100.0) as u16 + 1,
        }
    }

    fn obstacle_distance(&self, now_s: f64) -> OBSTACLE_DISTANCE_DATA {
        let s = self.sim.state();
        let yaw = s.yaw_rad();
        let mut distances = [u16::MAX; 72];
        for (i, d) in distances.iter_mut().enumerate() {
            let clockwise = (i as f64 * 5.0).to_radians();
            if self.config.rear_unknown && clockwise.cos() < 0.0 {
                continue;
            }
            // Clockwise from the nose in FRD is counter-clockwise negative in ours.
            let bearing = yaw - clockwise;
            let direction = Vector3::new(bearing.cos(), bearing.sin(), 0.0);
            *d = self.range_cm(&s.position_m, &direction);
        }
        OBSTACLE_DISTANCE_DATA {
            time_usec: u64::from(self.boot_ms(now_s)) * 1000,
            distances,
            increment: 5,
            min_distance: MIN_RANGE_CM,
            max_distance: (OBSTACLE_RANGE_M * 100.0) as u16,
            increment_f: 5.0,
            angle_offset: 0.0,
            frame: MavFrame::MAV_FRAME_BODY_FRD,
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::session::{Incoming, Session, SessionConfig};
    use mavlink::MavHeader;
    use std::net::SocketAddr;
    use std::path::Path;

    fn scene(extra: &str) -> Scene {
        Scene::parse(&format!("name = \"m\"\n{extra}"), Path::new("m.toml")).unwrap()
    }

    /// Flies a session against the emulated autopilot with no network between, at 100 Hz.
    fn fly(
        autopilot: Autopilot,
        seconds: f64,
        command: impl Fn(f64, &Session) -> VehicleCommand,
    ) -> (Session, EmulatedAutopilot) {
        fly_with_silence(autopilot, seconds, command, (f64::INFINITY, f64::INFINITY))
    }

    /// As [`fly`], the vehicle's packets lost between `silence.0` and `silence.1`.
    fn fly_with_silence(
        autopilot: Autopilot,
        seconds: f64,
        command: impl Fn(f64, &Session) -> VehicleCommand,
        silence: (f64, f64),
    ) -> (Session, EmulatedAutopilot) {
        fly_in(&scene(""), session_config(), autopilot, seconds, command, silence)
    }

    /// The session's settings in these tests: a take-off to 1.2 m.
    fn session_config() -> SessionConfig {
        SessionConfig { takeoff_height_m: 1.2, ..Default::default() }
    }

    /// As [`fly_with_silence`], in `scene`, with the session's settings `config`.
    fn fly_in(
        scene: &Scene,
        config: SessionConfig,
        autopilot: Autopilot,
        seconds: f64,
        command: impl Fn(f64, &Session) -> VehicleCommand,
        silence: (f64, f64),
    ) -> (Session, EmulatedAutopilot) {
        let mut vehicle = EmulatedAutopilot::new(scene, AutopilotConfig { autopilot, ..Default::default() });
        let mut session = Session::new(config);
        let from: SocketAddr = "127.0.0.1:14580".parse().unwrap();
        let (mut seq_v, dt) = (0u8, 0.01);
        let mut t = 0.0;
        while t < seconds {
            vehicle.step(t, dt);
            for message in vehicle.outgoing(t) {
                if t >= silence.0 && t < silence.1 {
                    continue;
                }
                let header = MavHeader { system_id: 1, component_id: 1, sequence: seq_v };
                seq_v = seq_v.wrapping_add(1);
                for reply in session.receive(t, &Incoming { from, header, message }) {
                    vehicle.receive(t, &reply);
                }
            }
            let c = command(t, &session);
            for m in session.tick(t, &c, 0.0, false) {
                vehicle.receive(t, &m);
            }
            t += dt;
        }
        (session, vehicle)
    }

    fn forward(t: f64, s: &Session) -> VehicleCommand {
        let z = s.state(t).position_m.z;
        let v = if z < 1.0 { Vector3::new(0.0, 0.0, 0.5) } else { Vector3::new(1.0, 0.0, 0.0) };
        VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps: 0.0 }
    }

    #[test]
    fn an_upward_rangefinder_is_reported_facing_up_and_read_as_the_ceiling() {
        let roof = "[[obstacle]]\nshape = \"box\"\ncenter = [0.0, 0.0, 3.2]\nsize = [20.0, 20.0, 0.4]\n";
        let with = scene(&format!("[vehicle]\nupward_rangefinder_m = 6.0\n{roof}"));
        let (session, vehicle) =
            fly_in(&with, session_config(), Autopilot::Px4, 6.0, forward, (f64::INFINITY, f64::INFINITY));
        let z = vehicle.sim().state().position_m.z;
        assert!(z > 1.0, "took off: {z}");
        let ranges = session.ranges(6.0);
        let ceiling_m = ranges.ceiling_m.expect("the upward DISTANCE_SENSOR is read");
        assert!((ceiling_m - (3.0 - z)).abs() < 0.05, "{ceiling_m} with the roof 3 m up, the centre at {z}");
        assert!(ranges.ground_m.is_some_and(|g| (g - z).abs() < 0.05), "{ranges:?} at {z}");
        // Without one fitted, no ceiling is reported under the same roof.
        let (session, _) =
            fly_in(&scene(roof), session_config(), Autopilot::Px4, 6.0, forward, (f64::INFINITY, f64::INFINITY));
        assert_eq!(session.ranges(6.0).ceiling_m, None);
    }

    #[test]
    fn both_autopilots_take_off_below_a_roof_lower_than_the_take_off_height() {
        // The roof's underside 1.6 m up: with a 0.65 m stop distance the vehicle's centre may
        // rise to 0.95 m (0.6 m above its resting 0.35 m), below the 1.2 m take-off height.
        let roof = "[vehicle]\nupward_rangefinder_m = 6.0\n[[obstacle]]\nshape = \"box\"\ncenter = [0.0, 0.0, 1.8]\nsize = [20.0, 20.0, 0.4]\n";
        let hover =
            |_: f64, _: &Session| VehicleCommand::Velocity { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 };
        for autopilot in [Autopilot::Px4, Autopilot::ArduPilot] {
            let kept = SessionConfig { ceiling_stop_m: Some(0.65), ..session_config() };
            let (session, vehicle) = fly_in(&scene(roof), kept, autopilot, 8.0, hover, (f64::INFINITY, f64::INFINITY));
            let z = vehicle.sim().state().position_m.z;
            assert!((0.85..=1.0).contains(&z), "{autopilot}: took off to {z} m below the roof");
            assert!(vehicle.min_obstacle_clearance_m() > 0.25, "{autopilot}: {}", vehicle.min_obstacle_clearance_m());
            // Done there: the velocity setpoints follow (ArduPilot's only after its take-off).
            let counts = session.report(8.0).counts;
            assert!(counts.setpoints > 100, "{autopilot}: the take-off counts as done there: {counts:?}");
            // Not kept, the autopilot climbs to 1.2 m, into the roof.
            let (_, vehicle) =
                fly_in(&scene(roof), session_config(), autopilot, 8.0, hover, (f64::INFINITY, f64::INFINITY));
            assert!(vehicle.min_obstacle_clearance_m() < 0.0, "{autopilot}: {}", vehicle.min_obstacle_clearance_m());
        }
    }

    #[test]
    fn px4_takes_off_by_itself_then_flies_offboard() {
        let (session, vehicle) = fly(Autopilot::Px4, 10.0, forward);
        assert!(vehicle.armed());
        assert_eq!(vehicle.mode(), FlightMode::External, "{:?}", session.report(10.0).notices);
        let p = vehicle.sim().state().position_m;
        assert!(p.x > 2.0, "flew forward on setpoints: {p}");
        assert!((p.z - vehicle.resting_z_m - 1.2).abs() < 0.3, "at the take-off height: {p}");
        let report = session.report(10.0);
        assert_eq!(report.mode, "OFFBOARD");
        assert!(report.counts.setpoints > 300, "{:?}", report.counts);
        assert_eq!(session.status(10.0).not_ready, Some(crate::NotReady::NotOnGround));
    }

    #[test]
    fn ardupilot_goes_guided_arms_takes_off_and_flies() {
        let (session, vehicle) = fly(Autopilot::ArduPilot, 10.0, forward);
        assert_eq!(vehicle.mode(), FlightMode::External);
        let p = vehicle.sim().state().position_m;
        assert!(p.x > 2.0, "flew forward: {p}; {:?}", session.report(10.0).notices);
        assert_eq!(session.report(10.0).mode, "GUIDED");
    }

    #[test]
    fn land_then_disarm_both_autopilots() {
        for autopilot in [Autopilot::Px4, Autopilot::ArduPilot] {
            let (session, vehicle) =
                fly(autopilot, 16.0, |t, s| if t < 7.0 { forward(t, s) } else { VehicleCommand::MotorsOff });
            assert!(!vehicle.armed(), "{autopilot}: disarmed after landing; {:?}", session.report(16.0).notices);
            assert!(vehicle.on_ground(), "{autopilot}");
            assert!(vehicle.sim().contacts().first_collision_s.is_none(), "{autopilot}: a soft touchdown");
        }
    }

    #[test]
    fn after_a_land_failsafe_the_vehicle_stays_down_though_the_stick_still_says_forward() {
        for autopilot in [Autopilot::Px4, Autopilot::ArduPilot] {
            let (session, vehicle) = fly_with_silence(autopilot, 20.0, forward, (7.0, 9.5));
            let notices: Vec<String> = session.report(20.0).notices.iter().map(|n| n.text.clone()).collect();
            assert!(!vehicle.armed(), "{autopilot}: landed and disarmed: {notices:?}");
            assert!(vehicle.on_ground(), "{autopilot}: still down after the silence ended; {notices:?}");
            assert!(notices.iter().any(|n| n.starts_with("land failsafe")), "{notices:?}");
        }
    }

    #[test]
    fn emergency_is_a_forced_disarm_in_the_air() {
        let (_, vehicle) =
            fly(Autopilot::Px4, 8.0, |t, s| if t < 6.0 { forward(t, s) } else { VehicleCommand::Emergency });
        assert!(!vehicle.armed());
        assert!(vehicle.cut, "motors cut in the air");
    }

    #[test]
    fn px4_refuses_offboard_without_setpoints_and_leaves_it_when_they_stop() {
        let scene = scene("");
        let mut v = EmulatedAutopilot::new(&scene, AutopilotConfig::default());
        let mode = |custom: u32| [1.0, ((custom >> 16) & 0xff) as f32, ((custom >> 24) & 0xff) as f32, 0.0];
        let offboard = FlightMode::External.encode(Autopilot::Px4).unwrap();
        assert_eq!(
            v.command(0.0, MavCmd::MAV_CMD_DO_SET_MODE, mode(offboard)),
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        );
        let sp = crate::mavlink::wire::velocity_setpoint(
            crate::mavlink::sequence::Sender { system: 1, component: 1 },
            0,
            &Vector3::zeros(),
            0.0,
        );
        v.receive(0.1, &sp);
        assert_eq!(v.command(0.2, MavCmd::MAV_CMD_DO_SET_MODE, mode(offboard)), MavResult::MAV_RESULT_ACCEPTED);
        v.step(1.0, 0.01);
        assert_eq!(v.mode(), FlightMode::External);
        v.step(1.2, 0.01);
        assert_eq!(v.mode(), FlightMode::Hold, "COM_OF_LOSS_T after the last setpoint");
    }

    #[test]
    fn obstacle_bins_see_a_wall_ahead_and_the_session_places_it() {
        let wall = "[[obstacle]]\nshape = \"box\"\ncenter = [3.0, 0.0, 1.0]\nsize = [0.2, 4.0, 2.0]\n";
        let scene = scene(wall);
        let mut v = EmulatedAutopilot::new(&scene, AutopilotConfig { rear_unknown: true, ..Default::default() });
        let m = v.obstacle_distance(0.0);
        let start_x = v.sim().state().position_m.x;
        let ahead = f64::from(m.distances[0]) / 100.0;
        assert!((ahead - (2.9 - start_x)).abs() < 0.02, "wall ahead at {ahead} m");
        assert_eq!(m.distances[36], u16::MAX, "behind: unknown");
        assert!(m.distances[18] > m.max_distance, "to the right: free");
        v.step(0.01, 0.01);
    }
}
