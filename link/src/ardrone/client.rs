//! The AR.Drone 2.0 client's network side: a tokio task on its own thread that owns the two
//! UDP sockets and the [`Session`].
//!
//! It sends the navdata handshake (again after a second of silence), answers what the session
//! asks (configuration, ACK, COMWDG), and sends REF + PCMD from the [`Commander`] every
//! `send_period_s` (30 ms) and at once whenever the control loop hands it a new command or a
//! failsafe deadline passes: a stick change reaches the drone without waiting for the next
//! tick, and the hover after 300 ms of navdata silence goes out at the deadline itself. The
//! pilot's commands have deadlines too: older than `hover_after_s` they hover, older than
//! `land_after_s` they land, so a stalled console cannot leave the drone flying its last stick.
//! The newest pose (dead-reckoned, or external when fresh) and status go to the control side
//! through a mutex held only to copy.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::time::Instant;

use super::at::{AtCommand, AtEncoder};
use super::commander::{Commander, CommanderConfig};
use super::navdata::decode;
use super::pose::{self, ExternalPose, EXTERNAL_POSE_FRESH_S};
use super::session::{Deadlines, Failsafe, LinkPhase, Origin, Reckoned, Session};
use crate::frame::VehicleCommand;
use crate::status::{NotReady, PoseSource};

/// The navdata handshake datagram.
const HANDSHAKE: [u8; 4] = [1, 0, 0, 0];
/// Handshake again after this much navdata silence.
const HANDSHAKE_AGAIN_S: f64 = 1.0;

/// Everything the client is told.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientConfig {
    /// The drone's AT command address (192.168.1.1:5556).
    pub at_addr: SocketAddr,
    /// The drone's navdata address (192.168.1.1:5554).
    pub navdata_addr: SocketAddr,
    /// Where to listen for an external pose stream, if one is used.
    pub pose_bind: Option<SocketAddr>,
    /// Whose poses are taken.
    pub pose_from: PoseFrom,
    /// Failsafe deadlines, for navdata and for the pilot's commands alike.
    pub deadlines: Deadlines,
    /// The command translation.
    pub commander: CommanderConfig,
    /// `control:altitude_max`, metres.
    pub altitude_max_m: f64,
    /// Metres per altimeter unit (UNCONFIRMED in the spec: mm by default).
    pub altitude_scale_m: f64,
    /// The keep-alive period of the command stream (the drone wants one every 30 ms or less).
    pub send_period_s: f64,
    /// Send a flat trim once, on the ground, before the first take-off.
    pub flat_trim: bool,
}

impl ClientConfig {
    /// The defaults for a drone at `at_addr`'s host, with the spec's ports.
    pub fn for_drone(host: std::net::IpAddr) -> Self {
        Self {
            at_addr: SocketAddr::new(host, 5556),
            navdata_addr: SocketAddr::new(host, 5554),
            pose_bind: None,
            pose_from: PoseFrom::Loopback,
            deadlines: Deadlines::default(),
            commander: CommanderConfig::default(),
            altitude_max_m: 3.0,
            altitude_scale_m: 0.001,
            send_period_s: 0.03,
            flat_trim: true,
        }
    }
}

/// Whose external poses the client takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseFrom {
    /// Senders on this machine only (127.0.0.0/8, ::1): the default.
    Loopback,
    /// This host, from any port.
    Host(std::net::IpAddr),
    /// This host and port.
    Exactly(SocketAddr),
}

impl PoseFrom {
    /// Whether a datagram from `from` is taken.
    pub fn admits(&self, from: SocketAddr) -> bool {
        match self {
            Self::Loopback => from.ip().is_loopback(),
            Self::Host(ip) => from.ip() == *ip,
            Self::Exactly(addr) => from == *addr,
        }
    }
}

/// The latest command from the control loop and when it came.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outgoing {
    pub(crate) command: VehicleCommand,
    pub(crate) at: Instant,
}

/// What the task shares with the control side.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shared {
    pub(crate) pose: Reckoned,
    pub(crate) pose_source: PoseSource,
    pub(crate) phase: LinkPhase,
    pub(crate) navdata_at: Option<Instant>,
    pub(crate) failsafe: Failsafe,
    pub(crate) failsafe_age_s: Option<f64>,
    pub(crate) battery_low: bool,
    pub(crate) drone_emergency: bool,
    pub(crate) not_ready: Option<NotReady>,
    pub(crate) counters: Counters,
}

/// What the client counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// AT datagrams sent.
    pub datagrams_sent: u64,
    /// Sends that failed (nothing listening, no route).
    pub send_errors: u64,
    /// Navdata packets taken.
    pub navdata: u64,
    /// Navdata datagrams rejected by the decoder.
    pub garbage: u64,
    /// Navdata packets dropped as old or duplicated.
    pub stale: u64,
    /// Times the failsafe went to hover.
    pub hovers: u64,
    /// Times the failsafe went to land.
    pub lands: u64,
    /// External poses taken.
    pub external_poses: u64,
    /// External pose datagrams rejected.
    pub external_rejected: u64,
    /// Navdata datagrams from another address than the drone's navdata port, ignored.
    pub foreign: u64,
    /// Pose datagrams from a sender not admitted by `--pose-from`, ignored.
    pub foreign_poses: u64,
}

impl Shared {
    pub(crate) fn new(origin: Origin) -> Self {
        Self {
            pose: Session::at(Deadlines::default(), origin).pose(),
            pose_source: PoseSource::DeadReckoning,
            phase: LinkPhase::Connecting,
            navdata_at: None,
            failsafe: Failsafe::Land,
            failsafe_age_s: None,
            battery_low: false,
            drone_emergency: false,
            not_ready: Some(NotReady::NoTelemetry),
            counters: Counters::default(),
        }
    }
}

/// The bound sockets.
pub(crate) struct Sockets {
    pub(crate) at: UdpSocket,
    pub(crate) navdata: UdpSocket,
    pub(crate) pose: Option<UdpSocket>,
}

/// The task's state.
pub(crate) struct Client {
    config: ClientConfig,
    sockets: Sockets,
    session: Session,
    commander: Commander,
    encoder: AtEncoder,
    shared: Arc<Mutex<Shared>>,
    epoch: Instant,
    external: Option<(ExternalPose, f64)>,
    failsafe: Failsafe,
    failsafe_age_s: Option<f64>,
    trimmed: bool,
    handshake_s: Option<f64>,
    last_sent: Option<[AtCommand; 2]>,
    counters: Counters,
}

/// A new command goes out at once only if its PCMD moved by more than this fraction of full
/// scale (or its REF changed); smaller changes wait for the next keep-alive, so a control loop
/// at 100 Hz does not triple the drone's command rate.
const SEND_NOW_CHANGE: f32 = 0.02;

fn differs(a: &[AtCommand; 2], b: &[AtCommand; 2]) -> bool {
    let fields = |c: &AtCommand| match c {
        AtCommand::Pcmd { flag, roll, pitch, gaz, yaw } => Some((*flag, [*roll, *pitch, *gaz, *yaw])),
        _ => None,
    };
    match (fields(&a[1]), fields(&b[1])) {
        (Some((fa, pa)), Some((fb, pb))) => {
            a[0] != b[0] || fa != fb || pa.iter().zip(pb).any(|(x, y)| (x - y).abs() > SEND_NOW_CHANGE)
        }
        _ => a != b,
    }
}

fn worse(a: Failsafe, b: Failsafe) -> Failsafe {
    let rank = |f: Failsafe| match f {
        Failsafe::None => 0,
        Failsafe::Hover => 1,
        Failsafe::Land => 2,
    };
    if rank(a) >= rank(b) {
        a
    } else {
        b
    }
}

impl Client {
    pub(crate) fn new(config: ClientConfig, sockets: Sockets, origin: Origin, shared: Arc<Mutex<Shared>>) -> Self {
        let mut session = Session::at(config.deadlines, origin);
        session.altitude_scale_m = config.altitude_scale_m;
        let l = config.commander.limits;
        session.configure("control:euler_angle_max", &format!("{:.4}", l.euler_max_rad));
        session.configure("control:control_vz_max", &format!("{:.0}", l.vz_max_mps * 1000.0));
        session.configure("control:control_yaw", &format!("{:.4}", l.yaw_max_rps));
        session.configure("control:altitude_max", &format!("{:.0}", config.altitude_max_m * 1000.0));
        Self {
            commander: Commander::new(config.commander),
            config,
            sockets,
            session,
            encoder: AtEncoder::default(),
            shared,
            epoch: Instant::now(),
            external: None,
            failsafe: Failsafe::Land,
            failsafe_age_s: None,
            trimmed: false,
            handshake_s: None,
            last_sent: None,
            counters: Counters::default(),
        }
    }

    fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Serves until `stop` turns true or the link is dropped, then sends land.
    pub(crate) async fn run(mut self, mut commands: watch::Receiver<Outgoing>, mut stop: watch::Receiver<bool>) {
        let mut tick = tokio::time::interval(Duration::from_secs_f64(self.config.send_period_s));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut nav_buf = vec![0u8; 8192];
        let mut pose_buf = vec![0u8; 512];
        loop {
            let deadline = self.next_deadline(&commands.borrow());
            tokio::select! {
                changed = stop.changed() => {
                    if changed.is_err() || *stop.borrow() {
                        break;
                    }
                }
                received = self.sockets.navdata.recv_from(&mut nav_buf) => {
                    if let Ok((n, from)) = received {
                        // Navdata only from the drone's own address and port: anyone else on
                        // its Wi-Fi is counted and ignored.
                        if from != self.config.navdata_addr {
                            self.counters.foreign += 1;
                            self.publish();
                            continue;
                        }
                        let answers = self.navdata(&nav_buf[..n]);
                        if !answers.is_empty() {
                            let out = *commands.borrow();
                            self.send(&out, answers).await;
                        }
                    }
                }
                received = recv_optional(self.sockets.pose.as_ref(), &mut pose_buf) => {
                    if let Some((n, from)) = received {
                        if self.config.pose_from.admits(from) {
                            self.external_pose(&pose_buf[..n]);
                        } else {
                            self.counters.foreign_poses += 1;
                            self.publish();
                        }
                    }
                }
                changed = commands.changed() => {
                    if changed.is_err() {
                        break;
                    }
                    let out = *commands.borrow_and_update();
                    self.send_if_changed(&out).await;
                }
                _ = tick.tick() => {
                    self.handshake_if_silent().await;
                    let out = *commands.borrow();
                    self.send(&out, Vec::new()).await;
                }
                _ = tokio::time::sleep_until(deadline) => {
                    let out = *commands.borrow();
                    self.send(&out, Vec::new()).await;
                }
            }
        }
        let land = Outgoing { command: VehicleCommand::MotorsOff, at: Instant::now() };
        for _ in 0..3 {
            self.send(&land, Vec::new()).await;
        }
    }

    /// The next instant a failsafe changes by the clock alone: navdata or the pilot's command
    /// passing its hover or land deadline.
    fn next_deadline(&self, out: &Outgoing) -> Instant {
        let d = self.session.deadlines();
        let now = Instant::now();
        let mut next = now + Duration::from_secs(3600);
        let mut consider = |since: Instant| {
            for after in [d.hover_after_s, d.land_after_s] {
                let at = since + Duration::from_secs_f64(after) + Duration::from_micros(100);
                if at > now && at < next {
                    next = at;
                }
            }
        };
        consider(out.at);
        if let Some(t) = self.session.last_navdata_s() {
            consider(self.epoch + Duration::from_secs_f64(t));
        }
        next
    }

    async fn handshake_if_silent(&mut self) {
        let now_s = self.now_s();
        let silent = self.session.navdata_age_s(now_s) > HANDSHAKE_AGAIN_S;
        if silent && self.handshake_s.is_none_or(|t| now_s - t >= HANDSHAKE_AGAIN_S) {
            self.handshake_s = Some(now_s);
            if self.sockets.navdata.send_to(&HANDSHAKE, self.config.navdata_addr).await.is_err() {
                self.counters.send_errors += 1;
            }
        }
    }

    fn navdata(&mut self, bytes: &[u8]) -> Vec<AtCommand> {
        let now_s = self.now_s();
        let Ok(packet) = decode(bytes) else {
            self.counters.garbage += 1;
            self.publish();
            return Vec::new();
        };
        let (before, restarts) = (self.session.last_navdata_s(), self.session.restarts());
        let answers = self.session.on_navdata(now_s, &packet);
        if self.session.restarts() != restarts {
            // A rebooted drone has lost its flat trim too.
            self.trimmed = false;
        }
        if self.session.last_navdata_s() == before {
            self.counters.stale += 1;
        } else {
            self.counters.navdata += 1;
        }
        self.publish();
        answers
    }

    fn external_pose(&mut self, bytes: &[u8]) {
        match pose::parse(bytes) {
            Ok(p) => {
                self.external = Some((p, self.now_s()));
                self.counters.external_poses += 1;
            }
            Err(_) => self.counters.external_rejected += 1,
        }
        self.publish();
    }

    /// The pose the assist and the velocity loop use: external while fresh, else reckoned.
    fn pose(&self) -> (Reckoned, PoseSource) {
        let reckoned = self.session.pose();
        match self.external {
            Some((p, t)) if self.now_s() - t <= EXTERNAL_POSE_FRESH_S => {
                (pose::fuse(&reckoned, &p), PoseSource::External)
            }
            _ => (reckoned, PoseSource::DeadReckoning),
        }
    }

    fn command_failsafe(&self, out: &Outgoing) -> Failsafe {
        self.session.deadlines().failsafe(out.at.elapsed().as_secs_f64())
    }

    /// Sends a new command at once if it differs enough from the last one sent.
    async fn send_if_changed(&mut self, out: &Outgoing) {
        let (pose, _) = self.pose();
        let failsafe = worse(self.session.failsafe(self.now_s()), self.command_failsafe(out));
        // A dry run on a copy: the real send below updates the commander's memory.
        let next = self.commander.clone().commands(
            self.now_s(),
            &out.command,
            &pose,
            self.session.drone_emergency(),
            failsafe,
        );
        if self.last_sent.as_ref().is_none_or(|last| differs(last, &next)) {
            self.send(out, Vec::new()).await;
        }
    }

    /// One datagram (or more, if long): the session's answers, a flat trim if due, REF, PCMD.
    async fn send(&mut self, out: &Outgoing, mut commands: Vec<AtCommand>) {
        let now_s = self.now_s();
        let (navdata, stale) = (self.session.failsafe(now_s), self.command_failsafe(out));
        let failsafe = worse(navdata, stale);
        if failsafe != self.failsafe {
            // The age of whichever stream set it off.
            let age =
                if navdata == failsafe { self.session.navdata_age_s(now_s) } else { out.at.elapsed().as_secs_f64() };
            self.failsafe_age_s = (failsafe != Failsafe::None && age.is_finite()).then_some(age);
            match failsafe {
                Failsafe::Hover => self.counters.hovers += 1,
                Failsafe::Land => self.counters.lands += 1,
                Failsafe::None => {}
            }
            self.failsafe = failsafe;
        }
        // The flat trim goes out once the drone is on the ground, streaming and configured, so
        // it is done before a take-off can be asked for (readiness waits for it).
        let on_ground = self.session.phase() == LinkPhase::Ready;
        if self.config.flat_trim
            && !self.trimmed
            && on_ground
            && navdata == Failsafe::None
            && self.session.configs_pending() == 0
        {
            commands.push(AtCommand::Ftrim);
            self.trimmed = true;
        }
        let (pose, _) = self.pose();
        let emergency = self.session.drone_emergency();
        let sent = self.commander.commands(now_s, &out.command, &pose, emergency, failsafe);
        commands.extend(sent.iter().cloned());
        self.last_sent = Some(sent);
        for datagram in self.encoder.datagrams(&commands) {
            match self.sockets.at.send_to(&datagram, self.config.at_addr).await {
                Ok(_) => self.counters.datagrams_sent += 1,
                Err(_) => self.counters.send_errors += 1,
            }
        }
        self.publish();
    }

    /// Why a take-off would be refused now: fresh demo navdata, every configuration key
    /// acknowledged, on the ground, no emergency, and the flat trim sent.
    fn not_ready(&self) -> Option<NotReady> {
        let fresh = self.session.navdata_age_s(self.now_s()) < self.session.deadlines().hover_after_s;
        match self.session.phase() {
            LinkPhase::Connecting | LinkPhase::Bootstrap | LinkPhase::Lost => Some(NotReady::NoTelemetry),
            _ if !fresh => Some(NotReady::NoTelemetry),
            _ if self.session.configs_pending() > 0 => Some(NotReady::Configuring),
            _ if self.session.drone_emergency() => Some(NotReady::VehicleEmergency),
            LinkPhase::Ready if self.config.flat_trim && !self.trimmed => Some(NotReady::NotTrimmed),
            LinkPhase::Ready => None,
            _ => Some(NotReady::NotOnGround),
        }
    }

    fn publish(&self) {
        let (pose, pose_source) = self.pose();
        let navdata_at = self.session.last_navdata_s().map(|t| self.epoch + Duration::from_secs_f64(t));
        let shared = Shared {
            pose,
            pose_source,
            phase: self.session.phase(),
            navdata_at,
            failsafe: self.failsafe,
            failsafe_age_s: self.failsafe_age_s,
            battery_low: self.session.battery_low(),
            drone_emergency: self.session.drone_emergency(),
            not_ready: self.not_ready(),
            counters: self.counters,
        };
        if let Ok(mut s) = self.shared.lock() {
            *s = shared;
        }
    }
}

/// Receives on `socket` if there is one; never completes otherwise.
async fn recv_optional(socket: Option<&UdpSocket>, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
    match socket {
        Some(s) => s.recv_from(buf).await.ok(),
        None => std::future::pending().await,
    }
}
