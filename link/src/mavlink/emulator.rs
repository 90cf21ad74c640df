//! The emulator's socket (`groundstation emulate-mavlink`): an [`EmulatedAutopilot`] on UDP, as
//! PX4's SITL talks to a ground station: it sends to the ground station's port (`--gcs`,
//! `127.0.0.1:14550` by default, where `fly --mavlink udpin:0.0.0.0:14550` listens) from its own
//! bound port, and also answers every address that sends it MAVLink (a pymavlink script, a
//! second ground station), up to [`MAX_PEERS`]. The physics advance every 10 ms. A stand-in for
//! tests and demos, not SITL: no autopilot code runs here.
//!
//! With a signing key the vehicle signs every packet and takes only validly signed ones.
//!
//! With [`Faults`] on, every datagram in and out goes through the dice (loss, jitter,
//! duplication) and a [`DelayQueue`]; telemetry blacks out on request and garbage datagrams are
//! slipped into its stream.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::net::UdpSocket;
use tokio::sync::watch;

use super::autopilot::{AutopilotConfig, EmulatedAutopilot};
use super::sequence::Sender;
use super::wire;
use crate::error::network;
use crate::faults::{DelayQueue, FaultDice, FaultHandle, Faults};
use crate::scene::Scene;
use crate::LinkError;

/// Ground stations answered at most.
pub const MAX_PEERS: usize = 4;
/// Physics step.
const STEP: Duration = Duration::from_millis(10);

/// Where the emulator listens and sends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorConfig {
    /// Address to bind (loopback by default; port 0 picks one).
    pub bind: SocketAddr,
    /// The ground station to send to before it has sent anything.
    pub gcs: Option<SocketAddr>,
    /// The autopilot it behaves as.
    pub autopilot: AutopilotConfig,
    /// Faults to inject from the start.
    pub faults: Faults,
    /// Seed of the fault dice.
    pub seed: u64,
    /// MAVLink 2 signing's secret key: the vehicle signs what it sends and takes only packets
    /// whose signature verifies.
    pub signing_key: Option<[u8; 32]>,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 18570)),
            gcs: Some(SocketAddr::from(([127, 0, 0, 1], 14550))),
            autopilot: AutopilotConfig::default(),
            faults: Faults::default(),
            seed: 1,
            signing_key: None,
        }
    }
}

/// What the emulator counted, returned when it stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    /// Packets taken.
    pub received: u64,
    /// Datagrams that held no valid packet (or, with signing, none validly signed).
    pub rejected: u64,
    /// Packets sent (to each peer).
    pub sent: u64,
    /// Datagrams the faults dropped (both ways, blackouts included).
    pub dropped: u64,
    /// Extra copies the faults sent.
    pub duplicated: u64,
    /// Garbage datagrams sent.
    pub garbage_sent: u64,
}

/// An emulator serving on its own thread ([`Emulator::spawn`]).
pub struct RunningEmulator {
    /// Its bound address.
    pub addr: SocketAddr,
    /// Its live fault settings.
    pub faults: FaultHandle,
    camera: Option<crate::video::emulated::RunningCamera>,
    stop: watch::Sender<bool>,
    thread: std::thread::JoinHandle<(EmulatorStats, EmulatedAutopilot)>,
}

impl RunningEmulator {
    /// Stops it; returns the counts and the vehicle as it ended.
    pub fn stop(self) -> Result<(EmulatorStats, EmulatedAutopilot), LinkError> {
        self.stop_with_camera().map(|(stats, vehicle, _)| (stats, vehicle))
    }

    /// Stops it; returns the counts, the vehicle as it ended, and the camera's counts and times
    /// when it had one.
    pub fn stop_with_camera(
        self,
    ) -> Result<(EmulatorStats, EmulatedAutopilot, Option<crate::video::emulated::CameraStats>), LinkError> {
        let camera = self.camera.map(crate::video::emulated::RunningCamera::stop);
        self.stop.send_replace(true);
        let (stats, vehicle) = self.thread.join().map_err(|_| LinkError::Stopped("the MAVLink emulator's thread"))?;
        Ok((stats, vehicle, camera))
    }
}

/// A bound socket, ready to run.
pub struct Emulator {
    socket: UdpSocket,
    vehicle: EmulatedAutopilot,
    config: EmulatorConfig,
    faults: FaultHandle,
    dice: FaultDice,
    peers: Vec<SocketAddr>,
    sequence: u8,
    signing: Option<mavlink::SigningData>,
    camera: Option<Arc<crate::video::emulated::CameraShared>>,
}

impl Emulator {
    /// Binds the socket for a vehicle in `scene`.
    pub async fn bind(scene: &Scene, config: EmulatorConfig) -> Result<Self, LinkError> {
        let socket = UdpSocket::bind(config.bind)
            .await
            .map_err(network(&format!("binding the MAVLink port {}", config.bind)))?;
        Ok(Self {
            socket,
            vehicle: EmulatedAutopilot::new(scene, config.autopilot),
            peers: config.gcs.into_iter().collect(),
            config,
            faults: FaultHandle::new(config.faults),
            dice: FaultDice::new(config.seed),
            sequence: 0,
            signing: config.signing_key.map(|key| wire::signing(key, 1)),
            camera: None,
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> Result<SocketAddr, LinkError> {
        self.socket.local_addr().map_err(network("local address"))
    }

    /// Serves until `stop` turns true; returns the counts and the vehicle as it ended.
    pub async fn run(mut self, mut stop: watch::Receiver<bool>) -> (EmulatorStats, EmulatedAutopilot) {
        let mut stats = EmulatorStats::default();
        let mut tick = tokio::time::interval(STEP);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let started = Instant::now();
        let mut buf = vec![0u8; 4096];
        let (mut inbound, mut outbound) = (DelayQueue::default(), DelayQueue::default());
        // A delayed out-going datagram carries its peer's index as a one-byte prefix.
        loop {
            let next_due = [inbound.next_due(), outbound.next_due()].into_iter().flatten().min();
            let far = Instant::now() + Duration::from_secs(3600);
            tokio::select! {
                _ = stop.changed() => {
                    if *stop.borrow() {
                        return (stats, self.vehicle);
                    }
                }
                received = self.socket.recv_from(&mut buf) => {
                    if let Ok((n, from)) = received {
                        if !self.peers.contains(&from) && self.peers.len() < MAX_PEERS + usize::from(self.config.gcs.is_some()) {
                            self.peers.push(from);
                        }
                        let faults = self.faults.faults();
                        let copies = self.dice.copies(&faults);
                        count_copies(&copies, &mut stats);
                        for delay in copies {
                            if delay.is_zero() {
                                self.take(started, &buf[..n], &mut stats);
                            } else {
                                inbound.push(Instant::now() + delay, buf[..n].to_vec());
                            }
                        }
                    }
                }
                _ = tokio::time::sleep_until(next_due.unwrap_or(far).into()) => {
                    let now = Instant::now();
                    while let Some(bytes) = inbound.pop_due(now) {
                        self.take(started, &bytes, &mut stats);
                    }
                    while let Some(bytes) = outbound.pop_due(now) {
                        self.send_now(&bytes[1..], bytes[0] as usize, &mut stats).await;
                    }
                }
                _ = tick.tick() => {
                    let now_s = started.elapsed().as_secs_f64();
                    self.vehicle.step(now_s, STEP.as_secs_f64());
                    if let Some(camera) = &self.camera {
                        camera.set_state(&self.vehicle.sim().state());
                    }
                    for message in self.vehicle.outgoing(now_s) {
                        let packet = wire::encode_signed(
                            Sender { system: self.config.autopilot.system_id, component: 1 },
                            self.sequence,
                            &message,
                            self.signing.as_ref(),
                        );
                        self.sequence = self.sequence.wrapping_add(1);
                        self.emit(packet, &mut outbound, &mut stats).await;
                    }
                }
            }
        }
    }

    /// Binds and serves on a thread of its own (with its own tokio runtime) until stopped.
    pub fn spawn(scene: &Scene, config: EmulatorConfig) -> Result<RunningEmulator, LinkError> {
        Self::spawn_with_camera(scene, config, None)
    }

    /// [`Emulator::spawn`], with a camera streaming RTP/H.264 when `camera` is given
    /// (`super::video`).
    pub fn spawn_with_camera(
        scene: &Scene,
        config: EmulatorConfig,
        camera: Option<super::video::MavlinkCamera>,
    ) -> Result<RunningEmulator, LinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(network("starting the MAVLink emulator's runtime"))?;
        let mut emulator = runtime.block_on(Self::bind(scene, config))?;
        let addr = emulator.local_addr()?;
        let faults = emulator.faults.clone();
        let camera = match camera {
            Some(camera) => {
                let shared = crate::video::emulated::CameraShared::new();
                emulator.camera = Some(Arc::clone(&shared));
                Some(super::video::start(&runtime, camera, shared)?)
            }
            None => None,
        };
        let (stop, stopped) = watch::channel(false);
        let thread = std::thread::Builder::new()
            .name("mavlink-emulator".into())
            .spawn(move || runtime.block_on(emulator.run(stopped)))
            .map_err(network("starting the MAVLink emulator's thread"))?;
        Ok(RunningEmulator { addr, faults, camera, stop, thread })
    }

    fn take(&mut self, started: Instant, bytes: &[u8], stats: &mut EmulatorStats) {
        let now_s = started.elapsed().as_secs_f64();
        match wire::decode_all_signed(bytes, self.signing.as_ref()) {
            Ok(packets) if !packets.is_empty() => {
                for (_, message) in packets {
                    stats.received += 1;
                    self.vehicle.receive(now_s, &message);
                }
            }
            _ => stats.rejected += 1,
        }
    }

    /// One packet to every peer through the faults: blacked out, lost, delayed, doubled,
    /// followed by garbage.
    async fn emit(&mut self, packet: Vec<u8>, outbound: &mut DelayQueue, stats: &mut EmulatorStats) {
        let faults = self.faults.faults();
        if faults.blackout_until.is_some_and(|t| Instant::now() < t) {
            stats.dropped += 1;
            return;
        }
        for peer in 0..self.peers.len() {
            let copies = self.dice.copies(&faults);
            count_copies(&copies, stats);
            for delay in copies {
                if delay.is_zero() {
                    self.send_now(&packet, peer, stats).await;
                } else {
                    let mut held = Vec::with_capacity(packet.len() + 1);
                    held.push(peer as u8);
                    held.extend_from_slice(&packet);
                    outbound.push(Instant::now() + delay, held);
                }
            }
            if let Some(garbage) = self.dice.garbage(&faults, &packet) {
                if self.socket.send_to(&garbage, self.peers[peer]).await.is_ok() {
                    stats.garbage_sent += 1;
                }
            }
        }
    }

    async fn send_now(&self, packet: &[u8], peer: usize, stats: &mut EmulatorStats) {
        if let Some(to) = self.peers.get(peer) {
            if self.socket.send_to(packet, to).await.is_ok() {
                stats.sent += 1;
            }
        }
    }
}

fn count_copies(copies: &[Duration], stats: &mut EmulatorStats) {
    match copies.len() {
        0 => stats.dropped += 1,
        2 => stats.duplicated += 1,
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::VehicleCommand;
    use crate::link::Link;
    use crate::mavlink::address::Address;
    use crate::mavlink::client::MavlinkConfig;
    use crate::mavlink::mode::FlightMode;
    use crate::mavlink::setpoint::Autopilot;
    use crate::mavlink::MavlinkLink;
    use nalgebra::Vector3;
    use std::path::Path;

    /// The link flies the emulator over loopback: found, streams, take-off, offboard, forward,
    /// land; a stray sender on the link's port is refused.
    #[test]
    fn the_link_flies_the_emulator_over_loopback() {
        let scene = Scene::parse("name = \"e\"\n", Path::new("e.toml")).unwrap();
        for autopilot in [Autopilot::Px4, Autopilot::ArduPilot] {
            let listen = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let port = listen.local_addr().unwrap();
            drop(listen);
            let mut config = MavlinkConfig::at(Address::UdpIn(port));
            config.session.takeoff_height_m = 1.0;
            let mut link = MavlinkLink::connect(config, &scene).unwrap();
            let emulator = Emulator::spawn(
                &scene,
                EmulatorConfig {
                    bind: "127.0.0.1:0".parse().unwrap(),
                    gcs: Some(port),
                    autopilot: AutopilotConfig { autopilot, ..Default::default() },
                    ..Default::default()
                },
            )
            .unwrap();
            let stray = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let start = std::time::Instant::now();
            let mut flew_x = 0.0;
            let mut cycle = 0u64;
            // The downward rangefinder's reading less the height the pose gives, while up.
            let mut below = Vec::new();
            while start.elapsed() < Duration::from_secs(14) {
                let t = start.elapsed().as_secs_f64();
                let s = link.state();
                let command = if t < 9.0 {
                    let v =
                        if s.position_m.z < 1.2 { Vector3::new(0.0, 0.0, 0.5) } else { Vector3::new(1.0, 0.0, 0.0) };
                    VehicleCommand::Velocity { velocity_mps: v, yaw_rate_rps: 0.0 }
                } else {
                    VehicleCommand::MotorsOff
                };
                if t < 9.0 {
                    flew_x = s.position_m.x;
                }
                if t < 9.0 && s.position_m.z > 1.0 {
                    if let Some(g) = link.ranges().ground_m {
                        below.push(g - s.position_m.z);
                    }
                }
                link.command(&command, 0.01).unwrap();
                cycle += 1;
                if cycle.is_multiple_of(50) {
                    // A heartbeat from another "autopilot" on the same system id, elsewhere.
                    let hb = wire::encode_from(Sender { system: 1, component: 1 }, 0, &wire::gcs_heartbeat());
                    stray.send_to(&hb, port).unwrap();
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let report = link.vehicle_report().unwrap();
            let counts = link.counts();
            drop(link);
            let (stats, vehicle) = emulator.stop().unwrap();
            assert!(flew_x > 1.0, "{autopilot}: flew forward {flew_x} m; {:?}", report.notices);
            let (low, high) = below.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &d| (l.min(d), h.max(d)));
            assert!(below.len() > 100, "{autopilot}: the downward DISTANCE_SENSOR read {} times", below.len());
            assert!(high - low < 0.05, "{autopilot}: it follows the height, tilt-corrected: {low}..{high}");
            assert!(
                !vehicle.armed(),
                "{autopilot}: landed and disarmed; mode {:?}; {:?}",
                vehicle.mode(),
                report.notices
            );
            assert_ne!(vehicle.mode(), FlightMode::External, "{autopilot}");
            assert!(counts.refused > 0, "{autopilot}: the stray sender was refused: {counts:?}");
            assert!(counts.setpoints > 100 && stats.received > 100, "{autopilot}: {counts:?} {stats:?}");
            assert_eq!(report.autopilot, Some(autopilot));
        }
    }

    /// With signing, the link believes the vehicle that shares its key and refuses, counting
    /// them, the packets of one that signs with another.
    #[test]
    fn a_signed_link_believes_only_packets_signed_with_its_key() {
        let scene = Scene::parse("name = \"e\"\n", Path::new("e.toml")).unwrap();
        let mut outcomes = Vec::new();
        for (vehicle_key, link_key) in [([3u8; 32], [3u8; 32]), ([3u8; 32], [4u8; 32])] {
            let listen = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
            let port = listen.local_addr().unwrap();
            drop(listen);
            let mut config = MavlinkConfig::at(Address::UdpIn(port));
            config.signing_key = Some(link_key);
            let link = MavlinkLink::connect(config, &scene).unwrap();
            let emulator = Emulator::spawn(
                &scene,
                EmulatorConfig {
                    bind: "127.0.0.1:0".parse().unwrap(),
                    gcs: Some(port),
                    signing_key: Some(vehicle_key),
                    ..Default::default()
                },
            )
            .unwrap();
            std::thread::sleep(Duration::from_secs(2));
            outcomes.push((link.status().state, link.counts(), link.vehicle_report().unwrap().autopilot));
            drop(link);
            emulator.stop().unwrap();
        }
        let (same, other) = (outcomes[0], outcomes[1]);
        assert_eq!(same.2, Some(Autopilot::Px4), "same key: found, {:?}", same.1);
        assert!(same.1.received >= 20 && same.1.refused == 0, "{:?}", same.1);
        assert_eq!(other.0, crate::LinkState::Connecting, "another key: never found");
        assert!(other.1.refused >= 20 && other.1.received == 0, "{:?}", other.1);
    }

    /// A flood at the link's port from another host, 20,000 datagrams a second for 2 s (forged
    /// heartbeats claiming the vehicle's system id, and garbage): every one refused or dropped,
    /// the vehicle still believed and fresh.
    #[test]
    fn a_flood_from_another_host_leaves_the_vehicle_believed() {
        let scene = Scene::parse("name = \"e\"\n", Path::new("e.toml")).unwrap();
        let listen = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let port = listen.local_addr().unwrap();
        drop(listen);
        let link = MavlinkLink::connect(MavlinkConfig::at(Address::UdpIn(port)), &scene).unwrap();
        let emulator = Emulator::spawn(
            &scene,
            EmulatorConfig { bind: "127.0.0.1:0".parse().unwrap(), gcs: Some(port), ..Default::default() },
        )
        .unwrap();
        std::thread::sleep(Duration::from_secs(1));
        let intruder = std::net::UdpSocket::bind("127.0.0.2:0").expect("127.0.0.2 is loopback on Linux");
        let forged = wire::encode_from(Sender { system: 1, component: 1 }, 0, &wire::gcs_heartbeat());
        let (start, mut sent) = (std::time::Instant::now(), 0u64);
        let mut worst_age = 0.0f64;
        while start.elapsed() < Duration::from_secs(2) {
            for k in 0..100 {
                let packet: &[u8] = if k % 2 == 0 { &forged } else { &[0x55; 40] };
                if intruder.send_to(packet, port).is_ok() {
                    sent += 1;
                }
            }
            worst_age = worst_age.max(link.status().data_age_s.unwrap_or(f64::INFINITY));
            let due = Duration::from_micros(5_000 * (sent / 100));
            std::thread::sleep(due.saturating_sub(start.elapsed()));
        }
        std::thread::sleep(Duration::from_millis(200));
        let (status, counts) = (link.status(), link.counts());
        drop(link);
        emulator.stop().unwrap();
        assert!(sent > 30_000, "{sent}");
        assert!(counts.refused + counts.garbage > 1_000, "{counts:?}");
        assert!(worst_age < 0.3, "the vehicle's telemetry stayed fresh through the flood: {worst_age} s");
        assert_eq!(status.state, crate::LinkState::Ready, "{status:?}");
        assert_eq!(status.refused_packets, counts.refused);
    }

    /// A scene's obstacles reach the held scan through the link's virtual sensor, beside the
    /// vehicle's own (here free) obstacle bins: a wall the emulated vehicle cannot see is in the
    /// link's scans, where the scene puts it.
    #[test]
    fn a_scenes_virtual_wall_joins_the_vehicles_own_obstacle_data() {
        let open = Scene::parse("name = \"open\"\n", Path::new("open.toml")).unwrap();
        let wall = "name = \"wall\"\n[[obstacle]]\nshape = \"box\"\ncenter = [4.1, 0.0, 1.0]\nsize = [0.2, 6.0, 4.0]\n";
        let walled = Scene::parse(wall, Path::new("wall.toml")).unwrap();
        let listen = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let port = listen.local_addr().unwrap();
        drop(listen);
        let mut link = MavlinkLink::connect(MavlinkConfig::at(Address::UdpIn(port)), &walled).unwrap();
        let emulator = Emulator::spawn(
            &open,
            EmulatorConfig { bind: "127.0.0.1:0".parse().unwrap(), gcs: Some(port), ..Default::default() },
        )
        .unwrap();
        let start = std::time::Instant::now();
        let mut on_the_wall = 0usize;
        while start.elapsed() < Duration::from_secs(3) {
            link.command(&VehicleCommand::MotorsOff, 0.01).unwrap();
            if let Some(scan) = link.take_scan() {
                on_the_wall = scan.points.iter().filter(|p| (scan.world_point(p).x - 4.0).abs() < 0.05).count();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        drop(link);
        emulator.stop().unwrap();
        assert!(on_the_wall > 10, "the virtual wall's face at x = 4 m is in the scan: {on_the_wall} points");
    }
}
