//! The MAVLink link's network side: a tokio task on its own thread that owns the connection and
//! the [`Session`], ticks it every [`TICK_S`] (the session keeps its own 50 Hz setpoint and 1 Hz
//! heartbeat rates) and at once whenever the control loop hands over a changed command, so a
//! stick change reaches the vehicle without waiting for the next tick. The newest state, status,
//! report and scan go to the control side through a mutex held only to copy.
//!
//! UDP uses our own socket and the `mavlink` crate's parser and serializer rather than the
//! crate's UDP connection: that connection answers whoever sent last and does not say who sent a
//! packet, and the link must know each packet's source address to believe only its vehicle. TCP
//! and serial use the crate's async connection, where the peer is fixed by the transport; a task
//! of its own reads it, so a half-read frame is never dropped by a `select!`.
//!
//! With a signing key, every packet out is signed (MAVLink 2 signing, link id 0) and a packet in
//! is believed only when its signature verifies with a newer timestamp than the last from its
//! stream; the others are refused and counted.
//!
//! With a `.tlog` path, every packet in and out is written as QGroundControl writes its
//! telemetry logs: a big-endian `u64` of microseconds since the Unix epoch, then the packet
//! (re-encoded from its decoded form: a signature is not kept).

use std::io::Write as _;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use mavlink::{AsyncMavConnection, MavHeader, MavlinkVersion};
use tokio::net::UdpSocket;
use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

use super::address::Address;
use super::report::{Counts, VehicleReport};
use super::sequence::Sender;
use super::session::{Incoming, Session, SessionConfig};
use super::wire::{self, Message, GCS_COMPONENT_ID, GCS_SYSTEM_ID};
use crate::frame::{Scan, VehicleCommand, VehicleState};
use crate::status::LinkStatus;
use assist::VerticalRanges;

/// The task's tick.
pub const TICK_S: f64 = 0.01;
/// The report is copied out at most this often (it carries the sectors and notices).
const REPORT_EVERY_S: f64 = 0.1;
/// How long dropping the link waits for the vehicle to take its land command.
const LAND_ON_DROP_S: f64 = 1.0;

/// Everything the link is told.
#[derive(Debug, Clone, PartialEq)]
pub struct MavlinkConfig {
    /// Where the vehicle is.
    pub address: Address,
    /// Our system and component ids (255 and 190 by default, as QGroundControl's).
    pub gcs: Sender,
    /// The session's settings.
    pub session: SessionConfig,
    /// Write a `.tlog` of every packet here.
    pub tlog: Option<PathBuf>,
    /// MAVLink 2 signing's secret key: every packet out is signed, and packets in are believed
    /// only when their signature verifies.
    pub signing_key: Option<[u8; 32]>,
}

impl MavlinkConfig {
    /// The defaults for a vehicle at `address`.
    pub fn at(address: Address) -> Self {
        Self {
            address,
            gcs: Sender { system: GCS_SYSTEM_ID, component: GCS_COMPONENT_ID },
            session: SessionConfig::default(),
            tlog: None,
            signing_key: None,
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
#[derive(Debug, Clone)]
pub(crate) struct Shared {
    pub(crate) state: VehicleState,
    pub(crate) status: LinkStatus,
    pub(crate) report: VehicleReport,
    pub(crate) scan: Option<Scan>,
    /// The vertical rangefinders' readings at the last publication.
    pub(crate) ranges: VerticalRanges,
    pub(crate) counts: Counts,
    pub(crate) error: Option<String>,
}

/// The open connection.
pub(crate) enum Transport {
    /// Our own socket; `peer` is fixed for `udpout`, learned from the vehicle for `udpin`.
    Udp { socket: UdpSocket, peer: Option<SocketAddr> },
    /// The crate's connection (TCP, serial), read by its own task into `incoming`.
    Stream {
        connection: Arc<mavlink::AsyncConnection<Message>>,
        incoming: mpsc::Receiver<(MavHeader, Message)>,
        peer: SocketAddr,
    },
}

impl Transport {
    /// Opens `address` (binding or connecting); the error names it. A stream connection signs
    /// with `signing_key` itself.
    pub(crate) async fn open(address: &Address, signing_key: Option<[u8; 32]>) -> std::io::Result<Self> {
        match address {
            Address::UdpIn(bind) => Ok(Self::Udp { socket: UdpSocket::bind(bind).await?, peer: None }),
            Address::UdpOut(to) => {
                let any: SocketAddr =
                    if to.is_ipv4() { ([0, 0, 0, 0], 0).into() } else { (std::net::Ipv6Addr::UNSPECIFIED, 0).into() };
                Ok(Self::Udp { socket: UdpSocket::bind(any).await?, peer: Some(*to) })
            }
            Address::TcpOut(to) => Self::stream(&address.to_string(), *to, signing_key).await,
            // A serial line has one peer; it stands in the session as the unspecified address.
            Address::Serial { .. } => Self::stream(&address.to_string(), ([0, 0, 0, 0], 0).into(), signing_key).await,
        }
    }

    async fn stream(address: &str, peer: SocketAddr, signing_key: Option<[u8; 32]>) -> std::io::Result<Self> {
        let mut connection = mavlink::connect_async::<Message>(address).await?;
        connection.set_protocol_version(MavlinkVersion::V2);
        connection.set_allow_recv_any_version(signing_key.is_none());
        connection.setup_signing(signing_key.map(|key| mavlink::SigningConfig::new(key, 0, true, false)));
        let connection = Arc::new(connection);
        let (tx, incoming) = mpsc::channel(256);
        let reader = Arc::clone(&connection);
        tokio::spawn(async move {
            while let Ok(packet) = reader.recv().await {
                if tx.send(packet).await.is_err() {
                    break;
                }
            }
        });
        Ok(Self::Stream { connection, incoming, peer })
    }

    /// The local address, for UDP.
    pub(crate) fn local_addr(&self) -> Option<SocketAddr> {
        match self {
            Self::Udp { socket, .. } => socket.local_addr().ok(),
            Self::Stream { .. } => None,
        }
    }
}

/// What one receive gave.
enum Received {
    Packets(SocketAddr, Vec<(MavHeader, Message)>),
    Garbage,
    /// MAVLink packets without a valid signature, while signing is on.
    Unsigned(u64),
    Closed,
}

/// The task's state.
pub(crate) struct Client {
    config: MavlinkConfig,
    transport: Transport,
    session: Session,
    shared: Arc<Mutex<Shared>>,
    epoch: Instant,
    sequence: u8,
    tlog: Option<std::io::BufWriter<std::fs::File>>,
    report_s: f64,
    stray: u64,
    signing: Option<mavlink::SigningData>,
}

impl Client {
    pub(crate) fn new(
        config: MavlinkConfig,
        transport: Transport,
        shared: Arc<Mutex<Shared>>,
        epoch: Instant,
        tlog: Option<std::fs::File>,
    ) -> Self {
        Self {
            session: Session::new(config.session),
            signing: config.signing_key.map(|key| wire::signing(key, 0)),
            config,
            transport,
            shared,
            epoch,
            sequence: 0,
            tlog: tlog.map(std::io::BufWriter::new),
            report_s: f64::NEG_INFINITY,
            stray: 0,
        }
    }

    fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Serves until `stop` turns true or the link is dropped; then, if the vehicle flies, asks
    /// it to land.
    pub(crate) async fn run(mut self, mut commands: watch::Receiver<Outgoing>, mut stop: watch::Receiver<bool>) {
        let mut tick = tokio::time::interval(Duration::from_secs_f64(TICK_S));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut buf = vec![0u8; 65_536];
        loop {
            tokio::select! {
                changed = stop.changed() => {
                    if changed.is_err() || *stop.borrow() {
                        break;
                    }
                }
                received = receive(&mut self.transport, &mut buf, self.signing.as_ref()) => {
                    match received {
                        Received::Packets(from, packets) => {
                            let out = *commands.borrow();
                            self.receive(from, packets, &out).await;
                        }
                        Received::Garbage => self.session.garbage(),
                        Received::Unsigned(n) => self.stray += n,
                        Received::Closed => {
                            self.fail("the connection closed".to_owned());
                            break;
                        }
                    }
                }
                changed = commands.changed() => {
                    if changed.is_err() {
                        break;
                    }
                    let out = *commands.borrow_and_update();
                    self.tick(&out, true).await;
                }
                _ = tick.tick() => {
                    let out = *commands.borrow();
                    self.tick(&out, false).await;
                }
            }
            self.publish();
        }
        self.land_on_drop(&mut buf).await;
        if let Some(tlog) = &mut self.tlog {
            if let Err(e) = tlog.flush() {
                self.fail(format!("writing the .tlog: {e}"));
            }
        }
        self.publish();
    }

    async fn land_on_drop(&mut self, buf: &mut [u8]) {
        if self.session.status(self.now_s()).state != crate::status::LinkState::Flying {
            return;
        }
        let land = Outgoing { command: VehicleCommand::MotorsOff, at: Instant::now() };
        let until = Instant::now() + Duration::from_secs_f64(LAND_ON_DROP_S);
        while Instant::now() < until {
            self.tick(&land, false).await;
            if self.session.landing() {
                return;
            }
            let wait = tokio::time::sleep(Duration::from_secs_f64(TICK_S));
            tokio::select! {
                received = receive(&mut self.transport, buf, self.signing.as_ref()) => {
                    if let Received::Packets(from, packets) = received {
                        self.receive(from, packets, &land).await;
                    }
                }
                _ = wait => {}
            }
        }
    }

    async fn receive(&mut self, from: SocketAddr, packets: Vec<(MavHeader, Message)>, out: &Outgoing) {
        // A udpout link knows its vehicle's address: anything else is refused before the
        // session sees it.
        if let Transport::Udp { peer: Some(peer), .. } = &self.transport {
            if from != *peer {
                self.stray += packets.len() as u64;
                return;
            }
        }
        let now_s = self.now_s();
        for (header, message) in packets {
            self.log(&header, &message);
            let replies = self.session.receive(now_s, &Incoming { from, header, message });
            for reply in replies {
                self.send(&reply).await;
            }
        }
        if self.session.vehicle().is_none_or(|(_, addr)| addr != from) {
            return;
        }
        // A fresh pose may make a failsafe or an action due.
        self.tick(out, false).await;
    }

    async fn tick(&mut self, out: &Outgoing, changed: bool) {
        let now_s = self.now_s();
        let age_s = out.at.elapsed().as_secs_f64();
        for message in self.session.tick(now_s, &out.command, age_s, changed) {
            self.send(&message).await;
        }
    }

    async fn send(&mut self, message: &Message) {
        let sequence = self.sequence;
        self.sequence = self.sequence.wrapping_add(1);
        let header = MavHeader {
            system_id: u32::from(self.config.gcs.system),
            component_id: self.config.gcs.component,
            sequence,
        };
        self.log(&header, message);
        let sent = match &self.transport {
            Transport::Udp { socket, peer } => {
                let to = peer.or_else(|| self.session.vehicle().map(|(_, addr)| addr));
                match to {
                    Some(to) => {
                        socket.send_to(&wire::encode_from(self.config.gcs, sequence, message), to).await.is_ok()
                    }
                    // udpin before the vehicle is heard: nobody to send to yet.
                    None => return,
                }
            }
            Transport::Stream { connection, .. } => connection.send(&header, message).await.is_ok(),
        };
        if sent {
            self.session.sent();
        }
    }

    fn log(&mut self, header: &MavHeader, message: &Message) {
        let Some(tlog) = &mut self.tlog else { return };
        let us = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros() as u64);
        let from = Sender { system: header.system_id as u8, component: header.component_id };
        let packet = wire::encode_from(from, header.sequence, message);
        let written = tlog.write_all(&us.to_be_bytes()).and_then(|()| tlog.write_all(&packet));
        if let Err(e) = written {
            self.tlog = None;
            self.fail(format!("writing the .tlog: {e}"));
        }
    }

    fn fail(&mut self, error: String) {
        if let Ok(mut s) = self.shared.lock() {
            s.error = Some(error);
        }
    }

    fn publish(&mut self) {
        let now_s = self.now_s();
        let scan = self.session.take_scan(now_s);
        let report = (now_s - self.report_s >= REPORT_EVERY_S).then(|| {
            self.report_s = now_s;
            self.session.report(now_s)
        });
        let (state, mut status) = (self.session.state(now_s), self.session.status(now_s));
        let ranges = self.session.ranges(now_s);
        let mut counts = self.session.counts();
        counts.refused += self.stray;
        status.refused_packets = counts.refused;
        status.signed = Some(self.signing.is_some() || self.config.signing_key.is_some());
        if let Ok(mut s) = self.shared.lock() {
            s.state = state;
            s.status = status;
            s.ranges = ranges;
            s.counts = counts;
            if let Some(mut r) = report {
                r.counts = counts;
                s.report = r;
            }
            if scan.is_some() {
                s.scan = scan;
            }
        }
    }
}

async fn receive(transport: &mut Transport, buf: &mut [u8], signing: Option<&mavlink::SigningData>) -> Received {
    match transport {
        Transport::Udp { socket, .. } => match socket.recv_from(buf).await {
            Ok((n, from)) => match wire::decode_all_signed(&buf[..n], signing) {
                Ok(packets) if !packets.is_empty() => Received::Packets(from, packets),
                // Signing on and nothing verified: MAVLink without a valid signature is refused,
                // anything else is garbage.
                _ => match wire::decode_all(&buf[..n]) {
                    Ok(unsigned) if signing.is_some() && !unsigned.is_empty() => {
                        Received::Unsigned(unsigned.len() as u64)
                    }
                    _ => Received::Garbage,
                },
            },
            // An ICMP port-unreachable from a udpout peer that is not up yet: keep listening.
            Err(_) => Received::Garbage,
        },
        Transport::Stream { incoming, peer, .. } => match incoming.recv().await {
            Some(packet) => Received::Packets(*peer, vec![packet]),
            None => Received::Closed,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::Link;
    use crate::mavlink::wire::dialect::{
        MavAutopilot, MavModeFlag, MavResult, MavState, MavType, COMMAND_ACK_DATA, HEARTBEAT_DATA,
        LOCAL_POSITION_NED_DATA,
    };
    use crate::mavlink::MavlinkLink;
    use std::io::Read as _;

    /// `tcpout` goes through the `mavlink` crate's async connection: against a TCP "vehicle"
    /// (as ArduPilot SITL serves on 5760), the link adopts it, asks for its streams and takes
    /// its answers.
    #[test]
    fn a_tcpout_link_finds_the_vehicle_and_asks_for_its_streams() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        let vehicle = std::thread::spawn(move || {
            let (mut stream, _) = listener.accept().unwrap();
            stream.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
            let me = Sender { system: 1, component: 1 };
            let (mut seq, mut got, mut buf) = (0u8, Vec::new(), [0u8; 4096]);
            let mut received = Vec::new();
            let start = std::time::Instant::now();
            while start.elapsed() < Duration::from_secs(3) {
                let hb = Message::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: 0,
                    mavtype: MavType::MAV_TYPE_QUADROTOR,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                    base_mode: MavModeFlag::empty(),
                    system_status: MavState::MAV_STATE_STANDBY,
                    mavlink_version: 3,
                });
                let pos = Message::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA::default());
                for m in [hb, pos] {
                    std::io::Write::write_all(&mut stream, &wire::encode_from(me, seq, &m)).unwrap();
                    seq = seq.wrapping_add(1);
                }
                if let Ok(n) = stream.read(&mut buf) {
                    got.extend_from_slice(&buf[..n]);
                    // Everything so far, parsed again; a partial packet at the end waits.
                    let mut reader = mavlink::MavlinkReader::new(&got[..]);
                    let mut all = Vec::new();
                    while let Ok((_, m)) = reader.read_message::<Message>(MavlinkVersion::V2) {
                        all.push(m);
                    }
                    for m in all.into_iter().skip(received.len()) {
                        if let Message::COMMAND_LONG(c) = &m {
                            let ack = Message::COMMAND_ACK(COMMAND_ACK_DATA {
                                command: c.command,
                                result: MavResult::MAV_RESULT_ACCEPTED,
                                ..Default::default()
                            });
                            std::io::Write::write_all(&mut stream, &wire::encode_from(me, seq, &ack)).unwrap();
                            seq = seq.wrapping_add(1);
                        }
                        received.push(m);
                    }
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            received
        });
        let scene = crate::Scene::parse("name = \"t\"\n", std::path::Path::new("t.toml")).unwrap();
        let link = MavlinkLink::connect(MavlinkConfig::at(Address::TcpOut(addr)), &scene).unwrap();
        let received = vehicle.join().unwrap();
        let report = link.vehicle_report().unwrap();
        assert_eq!(report.autopilot, Some(crate::mavlink::setpoint::Autopilot::ArduPilot), "{:?}", report.notices);
        let heartbeats = received.iter().filter(|m| matches!(m, Message::HEARTBEAT(_))).count();
        let intervals = received
            .iter()
            .filter(|m| matches!(m, Message::COMMAND_LONG(c) if c.command == wire::dialect::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL))
            .count();
        assert!(heartbeats >= 2, "our heartbeats over TCP: {heartbeats}");
        assert_eq!(intervals, super::super::session::STREAMS.len(), "one interval each, all answered");
        assert_ne!(link.status().not_ready, Some(crate::NotReady::Configuring));
    }
}
