//! `groundstation bench link-latency`: how long a changed command takes from the control loop's
//! `Link::command` to a `SET_POSITION_TARGET_LOCAL_NED` arriving at the vehicle's socket on
//! loopback, against the baseline of a bare datagram sent and received on the same loopback in
//! the same run, same pacing and same receiving thread.
//!
//! The "vehicle" here is a small responder of our own: it sends a PX4 HEARTBEAT (armed,
//! OFFBOARD), an in-air `LOCAL_POSITION_NED` and `EXTENDED_SYS_STATE` every 20 ms and accepts
//! every command, so the link streams setpoints as it does in flight; it stamps each setpoint's
//! arrival. Each sample changes the commanded forward speed to a value of its own, so the
//! arrival that carries it is the one measured.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use link::mavlink::address::Address;
use link::mavlink::mode::{FlightMode, ARMED_FLAG, CUSTOM_MODE_FLAG};
use link::mavlink::sequence::Sender;
use link::mavlink::setpoint::Autopilot;
use link::mavlink::wire::dialect::{
    MavAutopilot, MavLandedState, MavMessage, MavModeFlag, MavResult, MavState, MavType, COMMAND_ACK_DATA,
    EXTENDED_SYS_STATE_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
};
use link::mavlink::{wire, MavlinkConfig, MavlinkLink};
use link::{Link, Scene, VehicleCommand};
use nalgebra::Vector3;
use serde::Serialize;

use crate::flight::stats::percentile;

/// Between samples: about two control periods, so each sample's setpoint is its own.
const PACE: Duration = Duration::from_millis(23);

/// One side's figures, milliseconds.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Latency {
    /// Samples that arrived.
    pub samples: usize,
    /// Median.
    pub p50_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Slowest.
    pub max_ms: f64,
}

impl Latency {
    fn of(mut ms: Vec<f64>) -> Self {
        ms.sort_by(f64::total_cmp);
        Self {
            samples: ms.len(),
            p50_ms: percentile(&ms, 0.5),
            p99_ms: percentile(&ms, 0.99),
            max_ms: ms.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The run's result.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct LatencyReport {
    /// `Link::command` to the setpoint's arrival.
    pub setpoint: Latency,
    /// `send_to` to `recv_from` of a bare datagram.
    pub bare_datagram: Latency,
    /// p99 ratio, setpoint over bare.
    pub p99_ratio: f64,
}

/// Measures `samples` of each.
pub fn run(samples: usize) -> anyhow::Result<LatencyReport> {
    let vehicle = UdpSocket::bind("127.0.0.1:0").context("binding the responder")?;
    vehicle.set_read_timeout(Some(Duration::from_millis(5)))?;
    let vehicle_addr = vehicle.local_addr()?;
    let mut config = MavlinkConfig::at(Address::UdpOut(vehicle_addr));
    config.session.takeoff_height_m = 1.0;
    let scene = Scene::parse("name = \"latency\"\n", std::path::Path::new("(built in)"))?;
    let mut link = MavlinkLink::connect(config, &scene)?;

    // Arrivals: the setpoint's vx (our sample's key) or the bare datagram's key, and when.
    let arrivals: Arc<Mutex<Vec<(u32, Instant)>>> = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let responder = {
        let (arrivals, stop) = (Arc::clone(&arrivals), Arc::clone(&stop));
        std::thread::Builder::new().name("responder".into()).spawn(move || respond(&vehicle, &arrivals, &stop))?
    };
    // Let the link find the vehicle, ask for its streams and start streaming.
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_secs(3) {
        link.command(&fly(0.0), 0.01)?;
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut sent = Vec::with_capacity(samples);
    for k in 1..=samples as u32 {
        // A step well over the link's send-now threshold each time, and a key of its own.
        let key = if k % 2 == 0 { 5000 + k } else { 10_000 + k };
        let t0 = Instant::now();
        link.command(&fly(f64::from(key) * 1e-4), 0.01)?;
        sent.push((key, t0));
        std::thread::sleep(PACE);
    }
    let setpoints = matched(&sent, &arrivals);
    let bare = UdpSocket::bind("127.0.0.1:0")?;
    let mut sent = Vec::with_capacity(samples);
    for k in 1..=samples as u32 {
        let key = 0x8000_0000 | k;
        let t0 = Instant::now();
        bare.send_to(&key.to_le_bytes(), vehicle_addr)?;
        sent.push((key, t0));
        std::thread::sleep(PACE);
    }
    let bare_ms = matched(&sent, &arrivals);
    stop.store(true, Ordering::Relaxed);
    responder.join().map_err(|_| anyhow::anyhow!("the responder panicked"))??;
    let (setpoint, bare_datagram) = (Latency::of(setpoints), Latency::of(bare_ms));
    Ok(LatencyReport { setpoint, bare_datagram, p99_ratio: setpoint.p99_ms / bare_datagram.p99_ms })
}

fn fly(vx: f64) -> VehicleCommand {
    VehicleCommand::Velocity { velocity_mps: Vector3::new(vx, 0.0, 0.0), yaw_rate_rps: 0.0 }
}

/// Each sent key's first arrival, milliseconds after it was sent.
fn matched(sent: &[(u32, Instant)], arrivals: &Mutex<Vec<(u32, Instant)>>) -> Vec<f64> {
    let arrivals = arrivals.lock().map(|a| a.clone()).unwrap_or_default();
    sent.iter()
        .filter_map(|(key, t0)| {
            arrivals.iter().find(|(k, at)| k == key && at >= t0).map(|(_, at)| (*at - *t0).as_secs_f64() * 1000.0)
        })
        .collect()
}

fn respond(socket: &UdpSocket, arrivals: &Mutex<Vec<(u32, Instant)>>, stop: &AtomicBool) -> anyhow::Result<()> {
    let me = Sender { system: 1, component: 1 };
    let offboard = FlightMode::External.encode(Autopilot::Px4).unwrap_or(0);
    let mut buf = [0u8; 2048];
    let (mut seq, mut gcs, mut last_tx) = (0u8, None, Instant::now() - Duration::from_secs(1));
    while !stop.load(Ordering::Relaxed) {
        if let Ok((n, from)) = socket.recv_from(&mut buf) {
            let at = Instant::now();
            if n == 4 {
                let key = u32::from_le_bytes([buf[0], buf[1], buf[2], buf[3]]);
                if let Ok(mut a) = arrivals.lock() {
                    a.push((key, at));
                }
                continue;
            }
            gcs = Some(from);
            for (_, message) in wire::decode_all(&buf[..n]).unwrap_or_default() {
                match message {
                    MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) => {
                        let key = (f64::from(s.vx) * 1e4).round() as u32;
                        if let Ok(mut a) = arrivals.lock() {
                            a.push((key, at));
                        }
                    }
                    MavMessage::COMMAND_LONG(c) => {
                        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                            command: c.command,
                            result: MavResult::MAV_RESULT_ACCEPTED,
                            ..Default::default()
                        });
                        socket.send_to(&wire::encode_from(me, seq, &ack), from)?;
                        seq = seq.wrapping_add(1);
                    }
                    _ => {}
                }
            }
        }
        if let Some(to) = gcs.filter(|_| last_tx.elapsed() >= Duration::from_millis(20)) {
            last_tx = Instant::now();
            let messages = [
                MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                    custom_mode: offboard,
                    mavtype: MavType::MAV_TYPE_QUADROTOR,
                    autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                    base_mode: MavModeFlag::from_bits_truncate(ARMED_FLAG | CUSTOM_MODE_FLAG),
                    system_status: MavState::MAV_STATE_ACTIVE,
                    mavlink_version: 3,
                }),
                MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { z: -1.5, ..Default::default() }),
                MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                    landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
                    ..Default::default()
                }),
            ];
            for m in &messages {
                socket.send_to(&wire::encode_from(me, seq, m), to)?;
                seq = seq.wrapping_add(1);
            }
        }
    }
    Ok(())
}
