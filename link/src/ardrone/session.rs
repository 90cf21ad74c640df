//! The client's view of the drone, as pure state the UDP client drives: the link phase
//! (connecting, bootstrap, ready, flying, watchdog, lost), the bootstrap handshake (ask for
//! demo navdata, acknowledge the ACK), the answer to the com watchdog, the navdata failsafes
//! (silent over `hover_after_s`: hover; over `land_after_s`: land) and dead reckoning of the
//! pose from demo navdata (heading from psi, the heading-frame velocity integrated, height from
//! the altimeter, from the origin the scene puts the drone at). Configuration keys go out one
//! at a time: each waits for the drone's ACK bit, is acknowledged with `AT*CTRL=..,5,0`, and is
//! sent again if no ACK came within half a second (a lost datagram).

use std::collections::VecDeque;

use nalgebra::{Point3, Vector3};

use super::at::AtCommand;
use super::frame::{attitude_from_drone, velocity_from_drone};
use super::navdata::{state, Navdata};
pub use crate::frame::Origin;
pub use crate::status::{Deadlines, Failsafe, LinkState as LinkPhase};

/// The longest gap between packets that dead reckoning integrates.
const MAX_RECKONING_GAP_S: f64 = 1.0;
/// How long a configuration key waits for its ACK before it is sent again.
const CONFIG_RESEND_S: f64 = 0.5;

/// A jump ahead wider than this many sequence numbers (5 s of navdata at the drone's full
/// 200 Hz) is not taken on one packet's word.
pub const MAX_SEQUENCE_JUMP: u32 = 1000;
/// Packets in order, after a jump or a step back, that make the new sequence the stream's.
pub const SEQUENCE_CONFIRM: u8 = 3;

/// Which navdata sequence numbers are new, so that no single datagram can make the genuine ones
/// after it look old: a packet a little ahead of the last is new; one far ahead
/// ([`MAX_SEQUENCE_JUMP`]) or behind (a drone that rebooted, a replay, a forgery) starts a
/// candidate stream, which becomes the stream only when [`SEQUENCE_CONFIRM`] packets in order
/// follow it with no genuine packet between. A genuine packet drops the candidate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SequenceGuard {
    last: Option<u32>,
    candidate: Option<(u32, u8)>,
    /// Packets refused as old, repeated or unconfirmed.
    pub refused: u64,
}

impl SequenceGuard {
    /// Whether `seq` is new; takes it if so.
    pub fn accept(&mut self, seq: u32) -> bool {
        let ahead = |from: u32| seq > from && seq - from <= MAX_SEQUENCE_JUMP;
        match self.last {
            None => {
                self.last = Some(seq);
                true
            }
            Some(last) if ahead(last) => {
                self.last = Some(seq);
                self.candidate = None;
                true
            }
            Some(_) => {
                let confirmed = match self.candidate {
                    Some((c, n)) if ahead(c) => n + 1,
                    _ => 1,
                };
                if confirmed >= SEQUENCE_CONFIRM {
                    self.last = Some(seq);
                    self.candidate = None;
                    true
                } else {
                    self.candidate = Some((seq, confirmed));
                    self.refused += 1;
                    false
                }
            }
        }
    }
}

/// The pose reckoned from navdata.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reckoned {
    /// Position, our world frame.
    pub position_m: Point3<f64>,
    /// Velocity, our world frame.
    pub velocity_mps: Vector3<f64>,
    /// Heading, counter-clockwise.
    pub yaw_rad: f64,
    /// Roll, positive right side down.
    pub roll_rad: f64,
    /// Pitch, positive nose down.
    pub pitch_rad: f64,
    /// Height above the ground from the altimeter.
    pub altitude_m: f64,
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
    sequence: SequenceGuard,
    configs: VecDeque<(String, String)>,
    /// Every key configured, to send again to a drone that rebooted.
    configured: Vec<(String, String)>,
    config_sent_s: Option<f64>,
    restarts: u32,
    origin: Origin,
    yaw_offset_rad: Option<f64>,
    retie_heading: bool,
    pose: Reckoned,
    flags: u32,
}

impl Session {
    /// A session that has heard nothing yet, with the drone at the world's origin.
    pub fn new(deadlines: Deadlines) -> Self {
        Self::at(deadlines, Origin::default())
    }

    /// A session that has heard nothing yet, with the drone standing at `origin`. The first
    /// configuration key is the demo navdata the handshake asks for.
    pub fn at(deadlines: Deadlines, origin: Origin) -> Self {
        Self {
            deadlines,
            altitude_scale_m: 0.001,
            phase: LinkPhase::Connecting,
            last_navdata_s: None,
            sequence: SequenceGuard::default(),
            configs: VecDeque::from([("general:navdata_demo".to_owned(), "TRUE".to_owned())]),
            configured: vec![("general:navdata_demo".to_owned(), "TRUE".to_owned())],
            config_sent_s: None,
            restarts: 0,
            origin,
            yaw_offset_rad: None,
            retie_heading: false,
            pose: Reckoned {
                position_m: origin.position_m,
                velocity_mps: Vector3::zeros(),
                yaw_rad: origin.yaw_rad,
                roll_rad: 0.0,
                pitch_rad: 0.0,
                altitude_m: 0.0,
                battery_percent: 0,
            },
            flags: 0,
        }
    }

    /// Queues a configuration key (`control:euler_angle_max` and the like) to send once the
    /// keys before it are acknowledged.
    pub fn configure(&mut self, key: &str, value: &str) {
        self.configs.push_back((key.to_owned(), value.to_owned()));
        self.configured.push((key.to_owned(), value.to_owned()));
    }

    /// Configuration keys not yet acknowledged.
    pub fn configs_pending(&self) -> usize {
        self.configs.len()
    }

    /// Times the drone came back in bootstrap after demo navdata (a reboot), so far.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// Navdata packets refused by sequence so far.
    pub fn sequence_refused(&self) -> u64 {
        self.sequence.refused
    }

    /// The deadlines in force.
    pub fn deadlines(&self) -> Deadlines {
        self.deadlines
    }

    /// When the newest navdata arrived, if any did.
    pub fn last_navdata_s(&self) -> Option<f64> {
        self.last_navdata_s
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

    /// Takes one decoded packet; returns the commands to send in answer. A packet the
    /// [`SequenceGuard`] does not take as new is dropped (empty answer): old, reordered,
    /// repeated, or a jump not yet confirmed.
    pub fn on_navdata(&mut self, now_s: f64, n: &Navdata) -> Vec<AtCommand> {
        if !self.sequence.accept(n.sequence) {
            return Vec::new();
        }
        // Gaps from lost packets are integrated in full (up to a second: beyond that the drone
        // has been hovering on the failsafe and the velocities say little).
        let dt = self.last_navdata_s.map_or(0.0, |t| (now_s - t).clamp(0.0, MAX_RECKONING_GAP_S));
        self.last_navdata_s = Some(now_s);
        self.flags = n.state;
        let mut answer = Vec::new();
        if n.has(state::BOOTSTRAP) && n.demo.is_none() {
            if matches!(self.phase, LinkPhase::Ready | LinkPhase::Flying | LinkPhase::Watchdog | LinkPhase::Lost)
                && self.configs.is_empty()
            {
                // Bootstrap after demo navdata: the drone rebooted and forgot its
                // configuration. Configure it again, and tie its new heading to ours.
                self.configs = self.configured.iter().cloned().collect();
                self.config_sent_s = None;
                self.yaw_offset_rad = None;
                self.retie_heading = true;
                self.restarts += 1;
            }
            self.phase = LinkPhase::Bootstrap;
        }
        self.configuration(now_s, n, &mut answer);
        if n.has(state::COM_WATCHDOG) {
            answer.push(AtCommand::Comwdg);
        }
        if let Some(d) = &n.demo {
            let (roll, pitch, psi_yaw) = attitude_from_drone(d.phi_mdeg, d.theta_mdeg, d.psi_mdeg);
            // The drone's heading is relative to whatever it woke up facing: the first packet
            // ties it to the origin's heading.
            // After a reboot the new heading is tied to where the pose was heading.
            let tie = if std::mem::take(&mut self.retie_heading) { self.pose.yaw_rad } else { self.origin.yaw_rad };
            let offset = *self.yaw_offset_rad.get_or_insert(tie - psi_yaw);
            let yaw = crate::sim::quadrotor::wrap_angle(psi_yaw + offset);
            let body = velocity_from_drone(d.velocity_mmps);
            let (s, c) = yaw.sin_cos();
            let v = Vector3::new(c * body.x - s * body.y, s * body.x + c * body.y, body.z);
            let p = &mut self.pose;
            // Trapezoids: the mean of the last and the new velocity over the gap.
            p.position_m.x += 0.5 * (p.velocity_mps.x + v.x) * dt;
            p.position_m.y += 0.5 * (p.velocity_mps.y + v.y) * dt;
            p.altitude_m = f64::from(d.altitude_mm) * self.altitude_scale_m;
            p.position_m.z = self.origin.position_m.z + p.altitude_m;
            p.velocity_mps = v;
            p.yaw_rad = yaw;
            p.roll_rad = roll;
            p.pitch_rad = pitch;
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

    /// The configuration handshake: answer an ACK with `AT*CTRL=..,5,0` (and count the key
    /// sent as taken), then, with the ACK bit clear, send the next key, again if it went
    /// unanswered for [`CONFIG_RESEND_S`].
    fn configuration(&mut self, now_s: f64, n: &Navdata, answer: &mut Vec<AtCommand>) {
        if n.has(state::COMMAND_ACK) {
            answer.push(AtCommand::Ctrl { mode: 5 });
            if self.config_sent_s.take().is_some() {
                self.configs.pop_front();
            }
            return;
        }
        let due = self.config_sent_s.is_none_or(|t| now_s - t >= CONFIG_RESEND_S);
        if let (true, Some((key, value))) = (due, self.configs.front()) {
            answer.push(AtCommand::Config { key: key.clone(), value: value.clone() });
            self.config_sent_s = Some(now_s);
        }
    }

    /// The failsafe at `now_s`; marks the link lost once navdata misses the hover deadline.
    pub fn failsafe(&mut self, now_s: f64) -> Failsafe {
        let age = self.navdata_age_s(now_s);
        // Never heard from: stay on the ground rather than take off blind.
        if self.last_navdata_s.is_none() {
            return Failsafe::Land;
        }
        let failsafe = self.deadlines.failsafe(age);
        if failsafe != Failsafe::None {
            self.phase = LinkPhase::Lost;
        }
        failsafe
    }

    /// Whether the drone warns of a low battery (state bit 15).
    pub fn battery_low(&self) -> bool {
        self.flags & state::BATTERY_LOW != 0
    }

    /// Whether the drone reports its emergency state (bit 31).
    pub fn drone_emergency(&self) -> bool {
        self.flags & state::EMERGENCY != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_forged_sequence_far_ahead_does_not_make_the_genuine_ones_old() {
        let mut g = SequenceGuard::default();
        assert!(g.accept(100) && g.accept(101));
        assert!(!g.accept(0xFFFF_FF00), "a jump far ahead is held, not taken");
        for seq in 102..200 {
            assert!(g.accept(seq), "genuine {seq} after the forgery");
        }
        // Even a forged packet of sequence 1 (what a reboot starts with) is only a candidate.
        assert!(!g.accept(1));
        assert!(g.accept(200));
        assert_eq!(g.refused, 2);
    }

    #[test]
    fn a_rebooted_drone_is_adopted_on_its_own_packets_in_order() {
        let mut g = SequenceGuard::default();
        for seq in 5000..5010 {
            assert!(g.accept(seq));
        }
        assert!(!g.accept(1) && !g.accept(2), "not on one or two packets");
        assert!(g.accept(3), "the third in order adopts the new stream");
        assert!(g.accept(4) && !g.accept(5009), "and the old numbers are old now");
        assert!(!g.accept(4), "a repeat is not new");
    }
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
        assert_eq!(s.failsafe(0.0), Failsafe::Land, "no navdata yet: stay down");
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
        // The drone woke facing psi 30 degrees; the scene starts it at (2, 3) facing 90 degrees
        // counter-clockwise. 1 m/s forward in the drone's frame is then world +y.
        let origin = Origin { position_m: Point3::new(2.0, 3.0, 0.2), yaw_rad: std::f64::consts::FRAC_PI_2 };
        let mut s = Session::at(Deadlines::default(), origin);
        let demo =
            Demo { psi_mdeg: 30_000.0, velocity_mmps: [1000.0, 0.0, 0.0], altitude_mm: 1200, ..Default::default() };
        for k in 0..=10 {
            s.on_navdata(f64::from(k) * 0.1, &packet(state::NAVDATA_DEMO | state::FLYING, k as u32 + 1, Some(demo)));
        }
        let p = s.pose();
        assert!((p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{}", p.yaw_rad);
        assert!((p.position_m.x - 2.0).abs() < 1e-6 && (p.position_m.y - 4.0).abs() < 1e-6, "{}", p.position_m);
        assert!((p.position_m.z - 1.4).abs() < 1e-9, "resting height plus the altimeter");
        // Turning: psi 60 degrees (clockwise 30 more) is heading 60 degrees in the world.
        let turned = Demo { psi_mdeg: 60_000.0, ..demo };
        s.on_navdata(1.1, &packet(state::NAVDATA_DEMO | state::FLYING, 12, Some(turned)));
        assert!((s.pose().yaw_rad - 60f64.to_radians()).abs() < 1e-6, "{}", s.pose().yaw_rad);
    }

    #[test]
    fn a_drone_back_in_bootstrap_is_configured_again_and_keeps_its_heading() {
        let mut s = Session::new(Deadlines::default());
        s.configure("control:euler_angle_max", "0.2094");
        let demo = Demo { psi_mdeg: 30_000.0, ..Default::default() };
        s.on_navdata(0.0, &packet(state::BOOTSTRAP, 1, None));
        s.on_navdata(0.1, &packet(state::NAVDATA_DEMO | state::COMMAND_ACK, 2, Some(demo)));
        s.on_navdata(0.2, &packet(state::NAVDATA_DEMO, 3, Some(demo)));
        s.on_navdata(0.3, &packet(state::NAVDATA_DEMO | state::COMMAND_ACK, 4, Some(demo)));
        s.on_navdata(0.4, &packet(state::NAVDATA_DEMO, 5, Some(demo)));
        assert_eq!((s.configs_pending(), s.phase(), s.restarts()), (0, LinkPhase::Ready, 0));
        let yaw = s.pose().yaw_rad;
        // The reboot: sequence from 1, bootstrap; taken on the third packet in order.
        for seq in 1..=3 {
            s.on_navdata(0.5 + f64::from(seq) * 0.07, &packet(state::BOOTSTRAP, seq, None));
        }
        assert_eq!((s.phase(), s.restarts(), s.configs_pending()), (LinkPhase::Bootstrap, 1, 2), "both keys again");
        // It woke facing another way (psi 0): the heading carries on from the pose's.
        let woke = Demo { psi_mdeg: 0.0, ..Default::default() };
        s.on_navdata(0.8, &packet(state::NAVDATA_DEMO | state::COMMAND_ACK, 4, Some(woke)));
        assert!((s.pose().yaw_rad - yaw).abs() < 1e-9, "{} vs {yaw}", s.pose().yaw_rad);
    }

    #[test]
    fn configuration_keys_go_one_at_a_time_and_again_when_unanswered() {
        let mut s = Session::new(Deadlines::default());
        s.configure("control:euler_angle_max", "0.2094");
        let config = |k: &str, v: &str| AtCommand::Config { key: k.into(), value: v.into() };
        let demo = Some(Demo::default());
        let a = s.on_navdata(0.0, &packet(state::BOOTSTRAP, 1, None));
        assert_eq!(a, vec![config("general:navdata_demo", "TRUE")]);
        // The datagram was lost: no ACK; half a second later it goes again.
        assert!(s.on_navdata(0.3, &packet(state::BOOTSTRAP, 2, None)).is_empty());
        assert_eq!(s.on_navdata(0.6, &packet(state::BOOTSTRAP, 3, None)), vec![config("general:navdata_demo", "TRUE")]);
        let a = s.on_navdata(0.7, &packet(state::NAVDATA_DEMO | state::COMMAND_ACK, 4, demo));
        assert_eq!(a, vec![AtCommand::Ctrl { mode: 5 }], "acknowledged; the next key waits for the bit to clear");
        assert_eq!(s.configs_pending(), 1);
        let a = s.on_navdata(0.8, &packet(state::NAVDATA_DEMO, 5, demo));
        assert_eq!(a, vec![config("control:euler_angle_max", "0.2094")]);
        s.on_navdata(0.9, &packet(state::NAVDATA_DEMO | state::COMMAND_ACK, 6, demo));
        assert_eq!(s.configs_pending(), 0);
        assert!(s.on_navdata(1.0, &packet(state::NAVDATA_DEMO, 7, demo)).is_empty());
    }
}
