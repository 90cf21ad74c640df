//! The emulator's sockets (`groundstation emulate-ardrone`): the drone's side of the protocol on
//! UDP, around an [`EmulatedDrone`]. AT commands arrive on the AT port from any address; the
//! navdata port learns the client's address from its handshake datagram (`01 00 00 00` or a
//! single `01`) and streams to it at about 15 Hz; the drone's physics advance every 10 ms.
//! Binds loopback unless told otherwise. Garbage datagrams are counted and ignored.
//!
//! With [`Faults`] on, every AT datagram in and navdata packet out goes through the dice
//! (loss, jitter, duplication) and a [`DelayQueue`]; navdata blacks out on request and garbage
//! datagrams are slipped into its stream.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::net::UdpSocket;
use tokio::sync::watch;

use super::drone::EmulatedDrone;
use super::parse::parse_datagram;
use super::video::{self, EmulatorCamera};
use crate::error::network;
use crate::faults::{DelayQueue, FaultDice, FaultHandle, Faults};
use crate::scene::Scene;
use crate::video::emulated::{CameraShared, CameraStats, RunningCamera};
use crate::LinkError;

/// Where the emulator listens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorConfig {
    /// Address to bind (loopback by default).
    pub bind: IpAddr,
    /// AT command port (the drone's 5556; 0 picks a free one).
    pub at_port: u16,
    /// Navdata port (the drone's 5554; 0 picks a free one).
    pub navdata_port: u16,
    /// Faults to inject from the start.
    pub faults: Faults,
    /// Seed of the fault dice.
    pub seed: u64,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            at_port: 5556,
            navdata_port: 5554,
            faults: Faults::default(),
            seed: 1,
        }
    }
}

/// Physics step.
const STEP: Duration = Duration::from_millis(10);
/// Navdata period (about 15 Hz).
const NAVDATA_EVERY_STEPS: u32 = 7;

/// What the emulator counted, returned when it stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorStats {
    /// Commands taken.
    pub commands: u64,
    /// Commands that did not parse, or came with an old sequence number.
    pub rejected: u64,
    /// Navdata packets sent.
    pub navdata_sent: u64,
    /// Datagrams the faults dropped (both ways, blackouts included).
    pub dropped: u64,
    /// Extra copies the faults sent.
    pub duplicated: u64,
    /// Garbage datagrams sent.
    pub garbage_sent: u64,
}

/// Bound sockets, ready to run.
pub struct Emulator {
    at: UdpSocket,
    navdata: UdpSocket,
    drone: EmulatedDrone,
    faults: FaultHandle,
    dice: FaultDice,
    camera: Option<Arc<CameraShared>>,
}

/// An emulator serving on its own thread ([`Emulator::spawn`]).
pub struct RunningEmulator {
    /// Its AT command address.
    pub at: SocketAddr,
    /// Its navdata address.
    pub navdata: SocketAddr,
    /// Its live fault settings.
    pub faults: FaultHandle,
    /// Its video address (PaVE on TCP), when it has a camera.
    pub video: Option<SocketAddr>,
    camera: Option<RunningCamera>,
    stop: watch::Sender<bool>,
    thread: std::thread::JoinHandle<(EmulatorStats, EmulatedDrone)>,
}

impl RunningEmulator {
    /// Stops it; returns the counts and the drone as it ended.
    pub fn stop(self) -> Result<(EmulatorStats, EmulatedDrone), LinkError> {
        self.stop_with_camera().map(|(stats, drone, _)| (stats, drone))
    }

    /// Stops it; returns the counts, the drone as it ended, and the camera's counts and times
    /// when it had one.
    pub fn stop_with_camera(self) -> Result<(EmulatorStats, EmulatedDrone, Option<CameraStats>), LinkError> {
        let camera = self.camera.map(RunningCamera::stop);
        self.stop.send_replace(true);
        let (stats, drone) = self.thread.join().map_err(|_| LinkError::Stopped("the emulator's thread"))?;
        Ok((stats, drone, camera))
    }
}

/// The datagrams in flight inside the emulator.
#[derive(Default)]
struct Queues {
    at_in: DelayQueue,
    navdata_out: DelayQueue,
}

impl Emulator {
    /// Binds both ports for a drone in `scene`.
    pub async fn bind(scene: &Scene, config: EmulatorConfig) -> Result<Self, LinkError> {
        let bind = |port: u16| UdpSocket::bind(SocketAddr::new(config.bind, port));
        let at = bind(config.at_port).await.map_err(network(&format!("binding the AT port {}", config.at_port)))?;
        let navdata = bind(config.navdata_port)
            .await
            .map_err(network(&format!("binding the navdata port {}", config.navdata_port)))?;
        Ok(Self {
            at,
            navdata,
            drone: EmulatedDrone::new(scene),
            faults: FaultHandle::new(config.faults),
            dice: FaultDice::new(config.seed),
            camera: None,
        })
    }

    /// The live fault settings.
    pub fn faults(&self) -> FaultHandle {
        self.faults.clone()
    }

    /// The emulated drone (its simulator holds the true pose and contacts).
    pub fn drone(&self) -> &EmulatedDrone {
        &self.drone
    }

    /// The bound AT and navdata addresses.
    pub fn local_addrs(&self) -> Result<(SocketAddr, SocketAddr), LinkError> {
        let addr = |s: &UdpSocket| s.local_addr().map_err(network("local address"));
        Ok((addr(&self.at)?, addr(&self.navdata)?))
    }

    /// Serves until `stop` turns true; returns the counts and the drone as it ended.
    pub async fn run(mut self, mut stop: watch::Receiver<bool>) -> (EmulatorStats, EmulatedDrone) {
        let mut stats = EmulatorStats::default();
        let mut client: Option<SocketAddr> = None;
        let mut tick = tokio::time::interval(STEP);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let started = Instant::now();
        let (mut at_buf, mut nav_buf) = (vec![0u8; 2048], vec![0u8; 64]);
        let mut queues = Queues::default();
        let mut steps = 0u32;
        let mut seen_reboots = self.faults.faults().reboots;
        loop {
            let next_due = [queues.at_in.next_due(), queues.navdata_out.next_due()].into_iter().flatten().min();
            let far = Instant::now() + Duration::from_secs(3600);
            tokio::select! {
                _ = stop.changed() => {
                    if *stop.borrow() {
                        return (stats, self.drone);
                    }
                }
                received = self.at.recv_from(&mut at_buf) => {
                    if let Ok((n, _)) = received {
                        let faults = self.faults.faults();
                        let copies = self.dice.copies(&faults);
                        self.count_copies(&copies, &mut stats);
                        for delay in copies {
                            if delay.is_zero() {
                                self.take_commands(started, &at_buf[..n], &mut stats);
                            } else {
                                queues.at_in.push(Instant::now() + delay, at_buf[..n].to_vec());
                            }
                        }
                    }
                }
                received = self.navdata.recv_from(&mut nav_buf) => {
                    if let Ok((n, from)) = received {
                        if n >= 1 && nav_buf[0] == 1 {
                            client = Some(from);
                            self.drone.handshake(started.elapsed().as_secs_f64());
                        }
                    }
                }
                _ = tokio::time::sleep_until(next_due.unwrap_or(far).into()) => {
                    let now = Instant::now();
                    while let Some(bytes) = queues.at_in.pop_due(now) {
                        self.take_commands(started, &bytes, &mut stats);
                    }
                    while let Some(bytes) = queues.navdata_out.pop_due(now) {
                        if let Some(to) = client {
                            self.send_navdata(&bytes, to, &mut stats).await;
                        }
                    }
                }
                _ = tick.tick() => {
                    let now_s = started.elapsed().as_secs_f64();
                    let reboots = self.faults.faults().reboots;
                    if reboots != seen_reboots {
                        // A rebooted drone knows no client until the next handshake.
                        seen_reboots = reboots;
                        self.drone.reboot();
                        client = None;
                    }
                    self.drone.step(now_s, STEP.as_secs_f64());
                    if let Some(camera) = &self.camera {
                        camera.set_state(&self.drone.sim().state());
                    }
                    steps += 1;
                    if steps.is_multiple_of(NAVDATA_EVERY_STEPS) {
                        if let Some(to) = client {
                            let packet = self.drone.navdata(now_s);
                            self.emit_navdata(packet, to, &mut queues, &mut stats).await;
                        }
                    }
                }
            }
        }
    }

    /// Binds and serves on a thread of its own (with its own tokio runtime) until stopped.
    pub fn spawn(scene: &Scene, config: EmulatorConfig) -> Result<RunningEmulator, LinkError> {
        Self::spawn_with_camera(scene, config, None)
    }

    /// [`Emulator::spawn`], with the front camera streaming PaVE when `camera` is given
    /// (`super::video`).
    pub fn spawn_with_camera(
        scene: &Scene,
        config: EmulatorConfig,
        camera: Option<EmulatorCamera>,
    ) -> Result<RunningEmulator, LinkError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(network("starting the emulator's runtime"))?;
        let mut emulator = runtime.block_on(Self::bind(scene, config))?;
        let (at, navdata) = emulator.local_addrs()?;
        let faults = emulator.faults();
        let (video, camera) = match camera {
            Some(camera) => {
                let shared = CameraShared::new();
                emulator.camera = Some(Arc::clone(&shared));
                let (address, camera) = video::start(&runtime, config.bind, camera, shared)?;
                (Some(address), Some(camera))
            }
            None => (None, None),
        };
        let (stop, stopped) = watch::channel(false);
        let thread = std::thread::Builder::new()
            .name("ardrone-emulator".into())
            .spawn(move || runtime.block_on(emulator.run(stopped)))
            .map_err(network("starting the emulator's thread"))?;
        Ok(RunningEmulator { at, navdata, faults, video, camera, stop, thread })
    }

    fn count_copies(&self, copies: &[Duration], stats: &mut EmulatorStats) {
        match copies.len() {
            0 => stats.dropped += 1,
            2 => stats.duplicated += 1,
            _ => {}
        }
    }

    fn take_commands(&mut self, started: Instant, bytes: &[u8], stats: &mut EmulatorStats) {
        let now_s = started.elapsed().as_secs_f64();
        for command in parse_datagram(bytes) {
            match command {
                Ok((seq, c)) if self.drone.receive(now_s, seq, &c) => stats.commands += 1,
                _ => stats.rejected += 1,
            }
        }
    }

    /// One navdata packet through the faults: blacked out, lost, delayed, doubled, followed by
    /// garbage.
    async fn emit_navdata(&mut self, packet: Vec<u8>, to: SocketAddr, queues: &mut Queues, stats: &mut EmulatorStats) {
        let faults = self.faults.faults();
        if faults.blackout_until.is_some_and(|t| Instant::now() < t) {
            stats.dropped += 1;
            return;
        }
        let copies = self.dice.copies(&faults);
        self.count_copies(&copies, stats);
        for delay in copies {
            if delay.is_zero() {
                self.send_navdata(&packet, to, stats).await;
            } else {
                queues.navdata_out.push(Instant::now() + delay, packet.clone());
            }
        }
        if let Some(garbage) = self.dice.garbage(&faults, &packet) {
            if self.navdata.send_to(&garbage, to).await.is_ok() {
                stats.garbage_sent += 1;
            }
        }
    }

    async fn send_navdata(&self, packet: &[u8], to: SocketAddr, stats: &mut EmulatorStats) {
        if self.navdata.send_to(packet, to).await.is_ok() {
            stats.navdata_sent += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ardrone::at::{AtCommand, AtEncoder};
    use crate::ardrone::navdata::{decode, state, Navdata};
    use std::path::Path;

    async fn next(socket: &UdpSocket) -> Navdata {
        let mut buf = vec![0u8; 4096];
        let (n, _) = tokio::time::timeout(Duration::from_secs(2), socket.recv_from(&mut buf))
            .await
            .expect("navdata within 2 s")
            .expect("a datagram");
        decode(&buf[..n]).expect("a valid packet")
    }

    #[tokio::test(flavor = "current_thread")]
    async fn handshake_bootstrap_demo_and_takeoff_over_loopback() {
        let scene =
            Scene::parse("name = \"e\"\n[sensor]\nhorizontal_rays = 4\nvertical_rays = 2\n", Path::new("e.toml"))
                .unwrap();
        let config = EmulatorConfig { at_port: 0, navdata_port: 0, ..Default::default() };
        let emulator = Emulator::bind(&scene, config).await.unwrap();
        let (at_addr, nav_addr) = emulator.local_addrs().unwrap();
        let (stop_tx, stop_rx) = watch::channel(false);
        let server = tokio::spawn(emulator.run(stop_rx));

        let nav = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let at = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        nav.send_to(&[1, 0, 0, 0], nav_addr).await.unwrap();
        let first = next(&nav).await;
        assert!(first.has(state::BOOTSTRAP));
        at.send_to(b"garbage\r", at_addr).await.unwrap();
        let mut enc = AtEncoder::default();
        let config = AtCommand::Config { key: "general:navdata_demo".into(), value: "TRUE".into() };
        for d in enc.datagrams(&[config]) {
            at.send_to(&d, at_addr).await.unwrap();
        }
        let mut demo = next(&nav).await;
        while demo.demo.is_none() {
            demo = next(&nav).await;
        }
        assert!(demo.has(state::COMMAND_ACK));
        for _ in 0..130 {
            for d in enc.datagrams(&[AtCommand::takeoff(), AtCommand::hover()]) {
                at.send_to(&d, at_addr).await.unwrap();
            }
            tokio::time::sleep(Duration::from_millis(30)).await;
        }
        // The newest packet: drain what queued while the commands went out.
        let mut flying = next(&nav).await;
        let mut buf = vec![0u8; 4096];
        while let Ok((n, _)) = nav.try_recv_from(&mut buf) {
            flying = decode(&buf[..n]).unwrap();
        }
        assert!(flying.sequence > demo.sequence);
        assert!(flying.has(state::FLYING), "{:#x}", flying.state);
        let d = flying.demo.unwrap();
        assert!(d.altitude_mm > 700, "climbed: {} mm", d.altitude_mm);
        stop_tx.send(true).unwrap();
        let (stats, _) = server.await.unwrap();
        assert!(stats.rejected >= 1, "the garbage was counted");
        assert!(stats.commands > 200 && stats.navdata_sent > 40, "{stats:?}");
    }
}
