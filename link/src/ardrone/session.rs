//! The client's view of the drone, as pure state the UDP client drives: the link phase
//! (connecting, bootstrap, ready, flying, watchdog, lost), the bootstrap handshake (ask for
//! demo navdata, acknowledge the ACK), the answer to the com watchdog, the navdata failsafes
//! (silent over `hover_after_s`: hover; over `land_after_s`: land) and dead reckoning of the
//! pose from demo navdata (heading from psi, the heading-frame velocity integrated, height from
//! the altimeter).

use nalgebra::{Point3, Vector3};

use super::at::AtCommand;
use super::frame::{attitude_from_drone, velocity_from_drone};
use super::navdata::{state, Navdata};

/// What the link reports to the console.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkPhase {
    /// No navdata yet.
    Connecting,
    /// The drone is in bootstrap mode; demo navdata asked for.
    Bootstrap,
    /// Demo navdata streaming, on the ground.
    Ready,
    /// Demo navdata streaming, flying.
    Flying,
    /// The drone reports its com watchdog (we answer with COMWDG).
    Watchdog,
    /// Navdata silent beyond the hover deadline.
    Lost,
}

/// What the failsafes demand now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failsafe {
    /// Nothing: fly the pilot's command.
    None,
    /// Navdata too old: hover at once.
    Hover,
    /// Navdata gone for long: land.
    Land,
}

/// Deadlines of the navdata failsafes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deadlines {
    /// Hover when navdata is older than this (spec: 300 ms).
    pub hover_after_s: f64,
    /// Land when older than this (spec: 2 s; configurable).
    pub land_after_s: f64,
}

impl Default for Deadlines {
    fn default() -> Self {
        Self { hover_after_s: 0.3, land_after_s: 2.0 }
    }
}

/// The pose reckoned from navdata.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reckoned {
    /// Position, our world frame (the start on the ground is the origin).
    pub position_m: Point3<f64>,
    /// Velocity, our world frame.
    pub velocity_mps: Vector3<f64>,
    /// Heading, counter-clockwise.
    pub yaw_rad: f64,
    /// Battery, percent.
    pub battery_percent: u32,
}

/// The session.
#[derive(Debug, Clone)]
pub struct Session {
    deadlines: Deadlines,
    /// Metres per altimeter unit: 0.001 for millimetres (UNCONFIRMED: some firmware reports cm).
    pub altitude_scale_m: f64,
    phase: LinkPhase,
    last_navdata_s: Option<f64>,
    last_seq: u32,
    demo_asked: bool,
    pose: Reckoned,
    flags: u32,
}

impl Session {
    /// A session that has heard nothing yet.
    pub fn new(deadlines: Deadlines) -> Self {
        Self {
            deadlines,
            altitude_scale_m: 0.001,
            phase: LinkPhase::Connecting,
            last_navdata_s: None,
            last_seq: 0,
            demo_asked: false,
            pose: Reckoned {
                position_m: Point3::origin(),
                velocity_mps: Vector3::zeros(),
                yaw_rad: 0.0,
                battery_percent: 0,
            },
            flags: 0,
        }
    }

    /// The phase now.
    pub fn phase(&self) -> LinkPhase {
        self.phase
    }

    /// The reckoned pose.
    pub fn pose(&self) -> Reckoned {
        self.pose
    }

    /// The last state bits.
    pub fn state_bits(&self) -> u32 {
        self.flags
    }

    /// Age of the newest navdata, infinite before the first.
    pub fn navdata_age_s(&self, now_s: f64) -> f64 {
        self.last_navdata_s.map_or(f64::INFINITY, |t| now_s - t)
    }

    /// Takes one decoded packet; returns the commands to send in answer. A packet whose
    /// sequence is not above the last one is dropped (empty answer), as is a reordered one.
    pub fn on_navdata(&mut self, now_s: f64, n: &Navdata) -> Vec<AtCommand> {
        if n.sequence <= self.last_seq && n.sequence != 1 {
            return Vec::new();
        }
        let dt = self.last_navdata_s.map_or(0.0, |t| (now_s - t).clamp(0.0, 0.2));
        self.last_seq = n.sequence;
        self.last_navdata_s = Some(now_s);
        self.flags = n.state;
        let mut answer = Vec::new();
        if n.has(state::BOOTSTRAP) && n.demo.is_none() {
            self.phase = LinkPhase::Bootstrap;
            if !self.demo_asked {
                answer.push(AtCommand::Config { key: "general:navdata_demo".into(), value: "TRUE".into() });
                self.demo_asked = true;
            }
        }
        if n.has(state::COMMAND_ACK) {
            answer.push(AtCommand::Ctrl { mode: 5 });
        }
        if n.has(state::COM_WATCHDOG) {
            answer.push(AtCommand::Comwdg);
        }
        if let Some(d) = &n.demo {
            let (_, _, yaw) = attitude_from_drone(d.phi_mdeg, d.theta_mdeg, d.psi_mdeg);
            let body = velocity_from_drone(d.velocity_mmps);
            let (s, c) = yaw.sin_cos();
            let v = Vector3::new(c * body.x - s * body.y, s * body.x + c * body.y, body.z);
            let p = &mut self.pose;
            p.position_m.x += v.x * dt;
            p.position_m.y += v.y * dt;
            p.position_m.z = f64::from(d.altitude_mm) * self.altitude_scale_m;
            p.velocity_mps = v;
            p.yaw_rad = yaw;
            p.battery_percent = d.battery_percent;
            self.phase = if n.has(state::COM_WATCHDOG) {
                LinkPhase::Watchdog
            } else if n.has(state::FLYING) {
                LinkPhase::Flying
            } else {
                LinkPhase::Ready
            };
        }
        answer
    }

    /// The failsafe at `now_s`; marks the link lost once navdata misses the hover deadline.
    pub fn failsafe(&mut self, now_s: f64) -> Failsafe {
        let age = self.navdata_age_s(now_s);
        if self.last_navdata_s.is_none() {
            return Failsafe::Hover;
        }
        if age > self.deadlines.hover_after_s {
            self.phase = LinkPhase::Lost;
        }
        if age > self.deadlines.land_after_s {
            Failsafe::Land
        } else if age > self.deadlines.hover_after_s {
            Failsafe::Hover
        } else {
            Failsafe::None
        }
    }

    /// Whether the drone warns of a low battery (state bit 15).
    pub fn battery_low(&self) -> bool {
        self.flags & state::BATTERY_LOW != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ardrone::navdata::{decode, encode, Demo};

    fn packet(state: u32, seq: u32, demo: Option<Demo>) -> Navdata {
        decode(&encode(state, seq, demo.as_ref())).unwrap()
    }

    #[test]
    fn the_handshake_asks_for_demo_acknowledges_and_answers_the_watchdog() {
        let mut s = Session::new(Deadlines::default());
        assert_eq!(s.phase(), LinkPhase::Connecting);
        let a = s.on_navdata(0.0, &packet(0x4F80_0C10, 1, None));
        assert_eq!(s.phase(), LinkPhase::Bootstrap);
        // The real bootstrap state also carries bit 30: the watchdog is answered too.
        let ask = AtCommand::Config { key: "general:navdata_demo".into(), value: "TRUE".into() };
        assert_eq!(a, vec![ask, AtCommand::Comwdg]);
        assert_eq!(s.on_navdata(0.05, &packet(state::BOOTSTRAP, 2, None)), vec![], "asked once");
        let demo = Demo { ctrl_state: 2, battery_percent: 90, ..Default::default() };
        let a = s.on_navdata(0.1, &packet(state::NAVDATA_DEMO | state::COMMAND_ACK, 3, Some(demo)));
        assert_eq!(a, vec![AtCommand::Ctrl { mode: 5 }]);
        assert_eq!(s.phase(), LinkPhase::Ready);
        let a = s.on_navdata(0.2, &packet(state::NAVDATA_DEMO | state::COM_WATCHDOG, 4, Some(demo)));
        assert_eq!(a, vec![AtCommand::Comwdg]);
        assert_eq!(s.phase(), LinkPhase::Watchdog);
        assert!(s.on_navdata(0.3, &packet(state::NAVDATA_DEMO, 2, Some(demo))).is_empty(), "old sequence dropped");
        assert_eq!(s.phase(), LinkPhase::Watchdog, "the dropped packet changed nothing");
    }

    #[test]
    fn failsafes_fire_at_their_deadlines() {
        let mut s = Session::new(Deadlines::default());
        assert_eq!(s.failsafe(0.0), Failsafe::Hover, "no navdata yet: hover");
        s.on_navdata(1.0, &packet(state::NAVDATA_DEMO | state::FLYING, 1, Some(Demo::default())));
        assert_eq!(s.failsafe(1.29), Failsafe::None);
        assert_eq!(s.failsafe(1.31), Failsafe::Hover);
        assert_eq!(s.phase(), LinkPhase::Lost);
        assert_eq!(s.failsafe(2.99), Failsafe::Hover);
        assert_eq!(s.failsafe(3.01), Failsafe::Land);
        s.on_navdata(3.1, &packet(state::NAVDATA_DEMO | state::FLYING | state::BATTERY_LOW, 2, Some(Demo::default())));
        assert_eq!((s.failsafe(3.2), s.phase()), (Failsafe::None, LinkPhase::Flying), "navdata back");
        assert!(s.battery_low());
    }

    #[test]
    fn dead_reckoning_turns_the_heading_frame_velocity_into_the_world() {
        let mut s = Session::new(Deadlines::default());
        // Heading 90 degrees counter-clockwise (psi -90,000 mdeg), 1 m/s forward in the drone's frame.
        let demo =
            Demo { psi_mdeg: -90_000.0, velocity_mmps: [1000.0, 0.0, 0.0], altitude_mm: 1200, ..Default::default() };
        for k in 0..=10 {
            s.on_navdata(f64::from(k) * 0.1, &packet(state::NAVDATA_DEMO | state::FLYING, k as u32 + 1, Some(demo)));
        }
        let p = s.pose();
        assert!((p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(p.position_m.x.abs() < 1e-6 && (p.position_m.y - 1.0).abs() < 1e-6, "{}", p.position_m);
        assert!((p.position_m.z - 1.2).abs() < 1e-9);
    }
}
