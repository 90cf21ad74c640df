//! Stick event to AT*PCMD datagram on loopback: how long from the control cycle taking a new
//! stick (the assist's step over a real scan, then `Link::command`) to the datagram carrying
//! the new PCMD arriving at the drone's AT port. A fake drone streams flying demo navdata so
//! the client is in its normal state; the stick flips between full forward and full backward
//! every 15 ms (out of phase with the 30 ms keep-alive), and each event's latency is the time
//! to the first datagram whose PCMD pitch has the new sign.
//!
//! Baseline, same run: one bare loopback UDP datagram of the same size, sent and received by
//! blocking sockets on two threads. Prints p50, p99 and max of both and their ratios.

use std::net::{SocketAddr, UdpSocket};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use assist::{AssistInput, Command, ObstaclePoint};
use link::ardrone::navdata::{encode, state, Demo};
use link::ardrone::{ArDroneLink, ClientConfig};
use link::{Link, Scene, Simulator, VehicleCommand};
use nalgebra::Vector3;

const EVENTS: usize = 2000;
const SPACING: Duration = Duration::from_millis(15);

/// A fake drone: navdata out to whoever shakes hands, AT datagrams in, each parsed for its
/// PCMD pitch and stamped on arrival.
fn fake_drone() -> (SocketAddr, SocketAddr, mpsc::Receiver<(Instant, f32)>) {
    let at = UdpSocket::bind("127.0.0.1:0").expect("an AT socket");
    let navdata = UdpSocket::bind("127.0.0.1:0").expect("a navdata socket");
    let addrs = (at.local_addr().expect("its address"), navdata.local_addr().expect("its address"));
    std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        let Ok((_, client)) = navdata.recv_from(&mut buf) else { return };
        let demo = Demo { ctrl_state: 3, battery_percent: 80, altitude_mm: 1000, ..Default::default() };
        for seq in 1u32.. {
            let packet = encode(state::FLYING | state::NAVDATA_DEMO, seq, Some(&demo));
            if navdata.send_to(&packet, client).is_err() {
                return;
            }
            std::thread::sleep(Duration::from_millis(66));
        }
    });
    // Room for every datagram of the run, so the receiving thread never blocks.
    let (tx, rx) = mpsc::sync_channel(EVENTS * 8);
    std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        while let Ok(n) = at.recv(&mut buf) {
            let arrived = Instant::now();
            let text = String::from_utf8_lossy(&buf[..n]);
            for pitch in text.split('\r').filter_map(pcmd_pitch) {
                if tx.send((arrived, pitch)).is_err() {
                    return;
                }
            }
        }
    });
    (addrs.0, addrs.1, rx)
}

fn pcmd_pitch(command: &str) -> Option<f32> {
    let args = command.strip_prefix("AT*PCMD=")?;
    let bits: i32 = args.split(',').nth(3)?.parse().ok()?;
    Some(f32::from_bits(bits as u32))
}

fn percentiles(mut us: Vec<f64>) -> (f64, f64, f64) {
    us.sort_by(f64::total_cmp);
    let at = |q: f64| app::percentile(&us, q);
    (at(0.5), at(0.99), at(1.0))
}

/// The bare loopback baseline: one datagram of `len` bytes each way per sample.
fn baseline(len: usize) -> Vec<f64> {
    let rx = UdpSocket::bind("127.0.0.1:0").expect("a socket");
    let tx = UdpSocket::bind("127.0.0.1:0").expect("a socket");
    let to = rx.local_addr().expect("its address");
    let (stamps, arrivals) = mpsc::sync_channel(EVENTS * 8);
    std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        while rx.recv(&mut buf).is_ok() {
            if stamps.send(Instant::now()).is_err() {
                return;
            }
        }
    });
    let payload = vec![b'A'; len];
    (0..EVENTS)
        .map(|_| {
            let t0 = Instant::now();
            tx.send_to(&payload, to).expect("a send");
            let t1 = arrivals.recv().expect("an arrival");
            std::thread::sleep(SPACING);
            (t1 - t0).as_secs_f64() * 1e6
        })
        .collect()
}

fn main() {
    let scene = Scene::load(&e2e::scene_path("playground")).expect("the playground scene");
    let mut sim = Simulator::new(&scene);
    sim.step(&VehicleCommand::Velocity { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 }, 0.2);
    let scan = sim.take_scan().expect("a scan");
    let points: Vec<ObstaclePoint> =
        scan.points.iter().map(|p| ObstaclePoint::fixed(scan.world_from_body_rotation * p.position_body_m)).collect();
    let mut assist = assist::build_avoidance(scene.assist_config(&e2e::scene_path("playground")).expect("[assist]"))
        .expect("the assist");

    let (at, navdata, pcmds) = fake_drone();
    let mut config = ClientConfig::for_drone(at.ip());
    config.at_addr = at;
    config.navdata_addr = navdata;
    let mut link = ArDroneLink::connect(config, &scene).expect("the client");
    let ready = Instant::now();
    while link.status().state != link::LinkState::Flying && ready.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(link.status().state, link::LinkState::Flying, "the fake drone's navdata");

    let mut latencies = Vec::with_capacity(EVENTS);
    for k in 0..EVENTS {
        let forward = k % 2 == 0;
        let stick = Vector3::new(if forward { 0.8 } else { -0.8 }, 0.0, 0.0);
        let t0 = Instant::now();
        let input = AssistInput {
            command: Command::Velocity(stick),
            vehicle_velocity_mps: Vector3::zeros(),
            points: &points,
            scan: Default::default(),
            spread_m: 0.0,
            ranges: assist::VerticalRanges::default(),
        };
        let out = assist.step(&input);
        link.command(&VehicleCommand::Velocity { velocity_mps: out.reference, yaw_rate_rps: 0.0 }, 0.01)
            .expect("the link");
        // Forward is nose down: negative PCMD pitch.
        let t1 = loop {
            let (arrived, pitch) = pcmds.recv_timeout(Duration::from_secs(1)).expect("a PCMD");
            if arrived > t0 && (pitch < 0.0) == forward && pitch != 0.0 {
                break arrived;
            }
        };
        latencies.push((t1 - t0).as_secs_f64() * 1e6);
        std::thread::sleep(SPACING);
        while pcmds.try_recv().is_ok() {}
    }
    let counters = link.counters();
    drop(link);
    // About the size of one REF + PCMD datagram.
    let base = baseline(56);
    let (p50, p99, max) = percentiles(latencies);
    let (b50, b99, bmax) = percentiles(base);
    println!(
        "stick event to AT*PCMD on loopback, {EVENTS} events (assist step over {} points + Link::command):",
        points.len()
    );
    println!("  ours:      p50 {p50:8.1} us   p99 {p99:8.1} us   max {max:8.1} us");
    println!("  bare UDP:  p50 {b50:8.1} us   p99 {b99:8.1} us   max {bmax:8.1} us");
    println!("  ratio:     p50 {:8.2}x     p99 {:8.2}x", p50 / b50, p99 / b99);
    println!("  target p99 < 2000 us: {}", if p99 < 2000.0 { "met" } else { "NOT met" });
    println!("  client: {} datagrams sent, {} navdata taken", counters.datagrams_sent, counters.navdata);
}
