//! The drone's side of the protocol, as pure state for the emulator: it takes parsed AT
//! commands with their arrival time, flies the simulator's dynamics with them, and writes
//! navdata packets. Phases: landed -> taking off (to about 1 m) -> hovering or flying (PCMD
//! progressive flag) -> landing -> landed; emergency cuts the motors until the vehicle is down.
//! Bootstrap: until `general:navdata_demo` is set TRUE the packets are bootstrap packets (state
//! bit 11, checksum only); the CONFIG sets the ACK bit, `AT*CTRL=..,5,0` clears it. Watchdog:
//! after 50 ms without a command bit 30 is set; after 2 s a flying drone lands.

use nalgebra::Vector3;

use super::at::{AtCommand, REF_EMERGENCY, REF_TAKEOFF};
use super::frame::{attitude_to_drone, ours_from_pcmd, velocity_to_drone, PcmdLimits};
use super::navdata::{self, state, Demo};
use crate::frame::VehicleCommand;
use crate::scene::Scene;
use crate::sim::Simulator;

/// Seconds without a command before bit 30 (com watchdog) is set.
pub const COM_WATCHDOG_S: f64 = 0.05;
/// Seconds without a command before a flying drone lands by itself.
pub const LAND_WATCHDOG_S: f64 = 2.0;
/// Height the take-off climbs to (above resting).
const TAKEOFF_HEIGHT_M: f64 = 1.0;

/// The drone's flight phase, as its `ctrl_state` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DronePhase {
    /// On the ground (ctrl_state 2).
    Landed,
    /// Climbing to the take-off height (6).
    TakingOff,
    /// Holding position (4).
    Hovering,
    /// Flying on PCMD (3).
    Flying,
    /// Descending (8).
    Landing,
    /// Motors cut (0).
    Emergency,
}

impl DronePhase {
    /// The navdata `ctrl_state` major value.
    pub fn ctrl_state(self) -> u32 {
        match self {
            Self::Landed => 2,
            Self::TakingOff => 6,
            Self::Hovering => 4,
            Self::Flying => 3,
            Self::Landing => 8,
            Self::Emergency => 0,
        }
    }
}

/// When the emulated drone first saw each step of a client's start-up, seconds since the
/// emulator started (a fixed set, so it costs nothing over a long run).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Milestones {
    /// The navdata handshake datagram.
    pub handshake_s: Option<f64>,
    /// `general:navdata_demo` configured.
    pub demo_config_s: Option<f64>,
    /// The configuration ACK cleared by `CTRL 5` after the demo key.
    pub demo_ack_s: Option<f64>,
    /// `FTRIM`.
    pub flat_trim_s: Option<f64>,
    /// The first `REF` with the take-off bit.
    pub takeoff_s: Option<f64>,
}

/// The emulated drone.
#[derive(Debug)]
pub struct EmulatedDrone {
    milestones: Milestones,
    sim: Simulator,
    resting_z_m: f64,
    phase: DronePhase,
    demo: bool,
    ack: bool,
    last_command_s: Option<f64>,
    last_seq: u32,
    emergency_bit: bool,
    pcmd: Option<[f32; 4]>,
    limits: PcmdLimits,
    navdata_seq: u32,
    battery_percent: f64,
    radius_m: f64,
    min_obstacle_clearance_m: f64,
}

impl EmulatedDrone {
    /// A landed drone in `scene` (its start set down on the ground).
    pub fn new(scene: &Scene) -> Self {
        let mut landed = scene.clone();
        landed.vehicle.start[2] = scene.vehicle.radius_m;
        Self {
            milestones: Milestones::default(),
            // The real drone has no range sensor (the link's virtual one stands in for it).
            sim: Simulator::new(&landed).without_sensor(),
            resting_z_m: scene.vehicle.radius_m,
            phase: DronePhase::Landed,
            demo: false,
            ack: false,
            last_command_s: None,
            last_seq: 0,
            emergency_bit: false,
            pcmd: None,
            limits: PcmdLimits::default(),
            navdata_seq: 0,
            battery_percent: 100.0,
            radius_m: scene.vehicle.radius_m,
            min_obstacle_clearance_m: f64::INFINITY,
        }
    }

    /// A power cycle on the ground: the protocol starts again (navdata sequence from 1,
    /// bootstrap until the demo key, no ACK, the AT sequence forgotten); the physics go on.
    pub fn reboot(&mut self) {
        self.navdata_seq = 0;
        self.demo = false;
        self.ack = false;
        self.last_seq = 0;
        self.last_command_s = None;
    }

    /// The simulated vehicle.
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// The smallest true gap between the vehicle and any obstacle (the ground left out) so far.
    pub fn min_obstacle_clearance_m(&self) -> f64 {
        self.min_obstacle_clearance_m
    }

    /// When each start-up step first came.
    pub fn milestones(&self) -> Milestones {
        self.milestones
    }

    /// Notes the client's handshake at `now_s`.
    pub fn handshake(&mut self, now_s: f64) {
        self.milestones.handshake_s.get_or_insert(now_s);
    }

    /// The phase now.
    pub fn phase(&self) -> DronePhase {
        self.phase
    }

    /// Takes one command that arrived at `now_s`. Sequence 1 resets the counter; a sequence not
    /// above the last one is dropped (returns false), as the drone does.
    pub fn receive(&mut self, now_s: f64, seq: u32, command: &AtCommand) -> bool {
        if seq != 1 && seq <= self.last_seq {
            return false;
        }
        self.last_seq = seq;
        self.last_command_s = Some(now_s);
        let m = &mut self.milestones;
        match command {
            AtCommand::Config { key, .. } if key == "general:navdata_demo" => {
                m.demo_config_s.get_or_insert(now_s);
            }
            AtCommand::Ctrl { mode: 5 } if m.demo_config_s.is_some() => {
                m.demo_ack_s.get_or_insert(now_s);
            }
            AtCommand::Ftrim => {
                m.flat_trim_s.get_or_insert(now_s);
            }
            AtCommand::Ref(bits) if bits & REF_TAKEOFF != 0 => {
                m.takeoff_s.get_or_insert(now_s);
            }
            _ => {}
        }
        match command {
            AtCommand::Ref(bits) => self.reference(*bits),
            AtCommand::Pcmd { flag, roll, pitch, gaz, yaw }
            | AtCommand::PcmdMag { flag, roll, pitch, gaz, yaw, .. } => {
                self.pcmd = (flag & 1 != 0).then_some([*roll, *pitch, *gaz, *yaw]);
                if matches!(self.phase, DronePhase::Hovering | DronePhase::Flying) {
                    self.phase = if self.pcmd.is_some() { DronePhase::Flying } else { DronePhase::Hovering };
                }
            }
            AtCommand::Config { key, value } => {
                self.configure(key, value);
                self.ack = true;
            }
            AtCommand::Ctrl { mode: 5 } => self.ack = false,
            _ => {}
        }
        true
    }

    /// The keys the emulator honours: demo navdata and the PCMD maxima. Others are
    /// acknowledged and ignored, as a drone ignores keys it does not know.
    fn configure(&mut self, key: &str, value: &str) {
        let number = value.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0);
        match (key, number) {
            ("general:navdata_demo", _) => self.demo = value.eq_ignore_ascii_case("TRUE"),
            ("control:euler_angle_max", Some(rad)) => self.limits.euler_max_rad = rad.min(0.52),
            ("control:control_vz_max", Some(mmps)) => self.limits.vz_max_mps = mmps / 1000.0,
            ("control:control_yaw", Some(rps)) => self.limits.yaw_max_rps = rps,
            _ => {}
        }
    }

    /// The PCMD maxima in force.
    pub fn limits(&self) -> PcmdLimits {
        self.limits
    }

    fn reference(&mut self, bits: u32) {
        let emergency = bits & REF_EMERGENCY != 0;
        let rising = emergency && !self.emergency_bit;
        self.emergency_bit = emergency;
        if rising {
            self.phase = match self.phase {
                DronePhase::Emergency => DronePhase::Landed,
                _ => DronePhase::Emergency,
            };
            return;
        }
        let takeoff = bits & REF_TAKEOFF != 0;
        self.phase = match (self.phase, takeoff) {
            (DronePhase::Landed, true) => DronePhase::TakingOff,
            (DronePhase::TakingOff | DronePhase::Hovering | DronePhase::Flying, false) => DronePhase::Landing,
            (p, _) => p,
        };
    }

    fn silence_s(&self, now_s: f64) -> f64 {
        self.last_command_s.map_or(f64::INFINITY, |t| now_s - t)
    }

    /// Advances the drone by `dt_s` to `now_s`.
    pub fn step(&mut self, now_s: f64, dt_s: f64) {
        let z = self.sim.state().position_m.z;
        let down = z <= self.resting_z_m + 0.02;
        let airborne = matches!(self.phase, DronePhase::TakingOff | DronePhase::Hovering | DronePhase::Flying);
        if airborne && self.silence_s(now_s) > LAND_WATCHDOG_S {
            self.phase = DronePhase::Landing;
        }
        match self.phase {
            DronePhase::TakingOff if z >= self.resting_z_m + TAKEOFF_HEIGHT_M - 0.05 => {
                self.phase = DronePhase::Hovering
            }
            // An emergency stays one on the ground until a REF toggles it off.
            DronePhase::Landing if down && self.sim.on_ground() => self.phase = DronePhase::Landed,
            _ => {}
        }
        let command = match self.phase {
            DronePhase::Landed | DronePhase::Emergency => VehicleCommand::MotorsOff,
            DronePhase::TakingOff => {
                let climb = (self.resting_z_m + TAKEOFF_HEIGHT_M - z).clamp(0.15, 0.7);
                VehicleCommand::Velocity { velocity_mps: Vector3::new(0.0, 0.0, climb), yaw_rate_rps: 0.0 }
            }
            DronePhase::Hovering => VehicleCommand::Velocity { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 },
            DronePhase::Flying => {
                let (roll_rad, pitch_rad, climb_rate_mps, yaw_rate_rps) =
                    ours_from_pcmd(self.pcmd.unwrap_or_default(), &self.limits);
                VehicleCommand::Attitude { roll_rad, pitch_rad, yaw_rate_rps, climb_rate_mps }
            }
            DronePhase::Landing => {
                VehicleCommand::Velocity { velocity_mps: Vector3::new(0.0, 0.0, -0.4), yaw_rate_rps: 0.0 }
            }
        };
        self.sim.step(&command, dt_s);
        let s = self.sim.state();
        if let Some(c) = self.sim.world().at(s.time_s).clearance(&s.position_m, self.radius_m, false) {
            self.min_obstacle_clearance_m = self.min_obstacle_clearance_m.min(c.distance_m);
        }
        if self.phase != DronePhase::Landed {
            self.battery_percent = (self.battery_percent - dt_s * 100.0 / 720.0).max(0.0);
        }
    }

    /// The state bits now.
    pub fn state_bits(&self, now_s: f64) -> u32 {
        let mut bits = 0;
        let set = |bits: &mut u32, bit: u32, on: bool| {
            if on {
                *bits |= bit;
            }
        };
        set(&mut bits, state::FLYING, !matches!(self.phase, DronePhase::Landed | DronePhase::Emergency));
        set(&mut bits, state::COMMAND_ACK, self.ack);
        set(&mut bits, state::NAVDATA_DEMO, self.demo);
        set(&mut bits, state::BOOTSTRAP, !self.demo);
        set(&mut bits, state::BATTERY_LOW, self.battery_percent < 20.0);
        set(&mut bits, state::COM_WATCHDOG, self.silence_s(now_s) > COM_WATCHDOG_S);
        set(&mut bits, state::EMERGENCY, self.phase == DronePhase::Emergency);
        bits
    }

    /// The next navdata packet: bootstrap until demo mode is on, then demo navdata.
    pub fn navdata(&mut self, now_s: f64) -> Vec<u8> {
        self.navdata_seq += 1;
        let bits = self.state_bits(now_s);
        if !self.demo {
            return navdata::encode(bits, self.navdata_seq, None);
        }
        let s = self.sim.state();
        let (roll, pitch, yaw) = s.attitude.euler_angles();
        let (phi, theta, psi) = attitude_to_drone(roll, pitch, yaw);
        // The drone reports horizontal velocity in its heading frame.
        let (sy, cy) = yaw.sin_cos();
        let v = s.velocity_mps;
        let body = Vector3::new(cy * v.x + sy * v.y, -sy * v.x + cy * v.y, v.z);
        let demo = Demo {
            ctrl_state: self.phase.ctrl_state(),
            battery_percent: self.battery_percent.round() as u32,
            theta_mdeg: theta,
            phi_mdeg: phi,
            psi_mdeg: psi,
            altitude_mm: ((s.position_m.z - self.resting_z_m) * 1000.0).round() as i32,
            velocity_mmps: velocity_to_drone(&body),
        };
        navdata::encode(bits, self.navdata_seq, Some(&demo))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ardrone::navdata::decode;
    use std::path::Path;

    fn drone() -> EmulatedDrone {
        let scene =
            Scene::parse("name = \"e\"\n[sensor]\nhorizontal_rays = 4\nvertical_rays = 2\n", Path::new("e.toml"))
                .unwrap();
        EmulatedDrone::new(&scene)
    }

    /// Runs `seconds` at 10 ms, sending `command` every 30 ms with climbing sequence numbers.
    fn fly(d: &mut EmulatedDrone, t: &mut f64, seq: &mut u32, seconds: f64, command: Option<&AtCommand>) {
        let steps = (seconds / 0.01).round() as usize;
        for i in 0..steps {
            if let Some(c) = command {
                if i % 3 == 0 {
                    *seq += 1;
                    d.receive(*t, *seq, c);
                }
            }
            *t += 0.01;
            d.step(*t, 0.01);
        }
    }

    #[test]
    fn bootstrap_then_demo_after_config_and_ack() {
        let mut d = drone();
        let first = decode(&d.navdata(0.0)).unwrap();
        assert!(first.has(state::BOOTSTRAP) && first.demo.is_none());
        d.receive(0.0, 1, &AtCommand::Config { key: "general:navdata_demo".into(), value: "TRUE".into() });
        let acked = decode(&d.navdata(0.01)).unwrap();
        assert!(acked.has(state::COMMAND_ACK) && acked.has(state::NAVDATA_DEMO) && acked.demo.is_some());
        d.receive(0.02, 2, &AtCommand::Ctrl { mode: 5 });
        let cleared = decode(&d.navdata(0.03)).unwrap();
        assert!(!cleared.has(state::COMMAND_ACK));
        assert_eq!(cleared.demo.unwrap().ctrl_state, 2, "landed");
        assert!(cleared.sequence > acked.sequence);
    }

    #[test]
    fn takes_off_to_a_metre_flies_on_pcmd_and_lands_when_told() {
        let (mut d, mut t, mut seq) = (drone(), 0.0, 0);
        d.receive(t, 1, &AtCommand::Config { key: "general:navdata_demo".into(), value: "TRUE".into() });
        seq += 1;
        fly(&mut d, &mut t, &mut seq, 4.0, Some(&AtCommand::takeoff()));
        assert_eq!(d.phase(), DronePhase::Hovering);
        let n = decode(&d.navdata(t)).unwrap();
        assert!(n.has(state::FLYING));
        assert!((n.demo.unwrap().altitude_mm - 1000).abs() < 100, "{:?}", n.demo);
        let forward = AtCommand::Pcmd { flag: 1, roll: 0.0, pitch: -0.5, gaz: 0.0, yaw: 0.0 };
        fly(&mut d, &mut t, &mut seq, 1.5, Some(&forward));
        assert_eq!(d.phase(), DronePhase::Flying);
        let demo = decode(&d.navdata(t)).unwrap().demo.unwrap();
        assert!(demo.velocity_mmps[0] > 300.0, "pitch down flies forward: {:?}", demo.velocity_mmps);
        assert!(demo.theta_mdeg < 0.0, "nose down is negative theta: {}", demo.theta_mdeg);
        fly(&mut d, &mut t, &mut seq, 6.0, Some(&AtCommand::land()));
        assert_eq!(d.phase(), DronePhase::Landed);
        assert!(d.sim().contacts().first_collision_s.is_none(), "a landing, not a crash");
    }

    #[test]
    fn control_keys_set_the_pcmd_maxima() {
        let mut d = drone();
        let set = |d: &mut EmulatedDrone, seq: u32, k: &str, v: &str| {
            d.receive(0.0, seq, &AtCommand::Config { key: k.into(), value: v.into() })
        };
        set(&mut d, 1, "control:euler_angle_max", "0.25");
        set(&mut d, 2, "control:control_vz_max", "1000");
        set(&mut d, 3, "control:control_yaw", "3.0");
        set(&mut d, 4, "control:euler_angle_max", "nonsense");
        assert_eq!(d.limits(), PcmdLimits { euler_max_rad: 0.25, vz_max_mps: 1.0, yaw_max_rps: 3.0 });
    }

    #[test]
    fn watchdogs_and_emergency() {
        let (mut d, mut t, mut seq) = (drone(), 0.0, 0);
        fly(&mut d, &mut t, &mut seq, 4.0, Some(&AtCommand::takeoff()));
        assert!(d.state_bits(t) & state::COM_WATCHDOG == 0);
        fly(&mut d, &mut t, &mut seq, 0.1, None);
        assert!(d.state_bits(t) & state::COM_WATCHDOG != 0, "silent for 100 ms");
        assert_eq!(d.phase(), DronePhase::Hovering, "not landing before 2 s");
        fly(&mut d, &mut t, &mut seq, 2.0, None);
        assert_eq!(d.phase(), DronePhase::Landing, "the 2 s watchdog lands it");
        let (mut e, mut t, mut seq) = (drone(), 0.0, 0);
        fly(&mut e, &mut t, &mut seq, 4.0, Some(&AtCommand::takeoff()));
        seq += 1;
        e.receive(t, seq, &AtCommand::emergency());
        assert_eq!(e.phase(), DronePhase::Emergency);
        fly(&mut e, &mut t, &mut seq, 1.5, None);
        assert!(e.sim().on_ground(), "motors off: it falls");
        assert!(!e.receive(t, 3, &AtCommand::takeoff()), "an old sequence number is dropped");
    }
}
