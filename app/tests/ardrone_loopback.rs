//! The AR.Drone client against the emulator on loopback, through the console's real control
//! loop: take off, fly full stick at a virtual wall with the assist on, stop short, land; the
//! same under injected faults (loss, jitter, duplication and reordering, garbage, a navdata
//! blackout), and the failsafes' deadlines measured from the telemetry.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

// Each test flies over a loopback link against its deadlines (a navdata gap of 300 ms is a
// failsafe): run side by side on two cores, one starved another (a hover failsafe on a clean
// link, seen once in CI).
#[path = "support/serial.rs"]
mod serial;

use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::time::{Duration, Instant};

use serial::one_at_a_time;

use app::{AngleMode, ControlLoop, FlightCycle, Phase, Phases, Request, Telemetry, ToControl};
use link::ardrone::drone::{DronePhase, EmulatedDrone};
use link::ardrone::emulator::{Emulator, EmulatorConfig, EmulatorStats, RunningEmulator};
use link::ardrone::faults::Faults;
use link::ardrone::{ArDroneLink, ClientConfig};
use link::sim::operator::ScriptedOperator;
use link::{Failsafe, LinkState, Scene};

fn scene() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/ardrone-wall.toml");
    Scene::load(&path).unwrap()
}

/// The wall's face.
const WALL_X_M: f64 = 4.0;

fn emulate(scene: &Scene, faults: Faults, seed: u64) -> RunningEmulator {
    Emulator::spawn(scene, EmulatorConfig { at_port: 0, navdata_port: 0, faults, seed, ..Default::default() }).unwrap()
}

/// A console control loop flying the emulated drone.
struct Console {
    to: SyncSender<ToControl>,
    from: Receiver<Telemetry>,
    thread: std::thread::JoinHandle<app::Finished>,
    log: Vec<(f64, Telemetry)>,
    epoch: Instant,
    /// The client's navdata socket, where an intruder aims.
    navdata_local: std::net::SocketAddr,
}

impl Console {
    fn start(scene: &Scene, emulated: &RunningEmulator) -> Self {
        Self::start_in(scene, emulated, None)
    }

    fn start_in(scene: &Scene, emulated: &RunningEmulator, angle_mode: Option<AngleMode>) -> Self {
        let mut config = ClientConfig::for_drone(IpAddr::V4(Ipv4Addr::LOCALHOST));
        config.at_addr = emulated.at;
        config.navdata_addr = emulated.navdata;
        let link = ArDroneLink::connect(config, scene).unwrap();
        let navdata_local = link.local_addrs().0.unwrap();
        let epoch = Instant::now();
        let config = scene.assist_config(Path::new("ardrone-wall")).unwrap();
        let control = ControlLoop::new(
            Box::new(link),
            FlightCycle::new(config, scene.vehicle.radius_m, angle_mode).unwrap(),
            Phases::landed(scene.vehicle.radius_m, scene.vehicle.start[2]),
            epoch,
        )
        .with_script(ScriptedOperator::new(&scene.operator, scene.vehicle.max_speed_mps));
        let (to, inbox) = sync_channel(64);
        let (outbox, from) = sync_channel(256);
        let thread = std::thread::spawn(move || control.run(inbox, outbox));
        Self { to, from, thread, log: Vec::new(), epoch, navdata_local }
    }

    /// Keeps every telemetry message for `wait`.
    fn record(&mut self, wait: Duration) -> &Telemetry {
        let until = Instant::now() + wait;
        while Instant::now() < until {
            if let Ok(t) = self.from.recv_timeout(Duration::from_millis(20)) {
                self.log.push((self.epoch.elapsed().as_secs_f64(), t));
            }
        }
        &self.log.last().unwrap().1
    }

    /// Records until `done` holds or `limit` passes; whether it held.
    fn until(&mut self, limit: Duration, done: impl Fn(&Telemetry) -> bool) -> bool {
        let until = Instant::now() + limit;
        while Instant::now() < until {
            if let Ok(t) = self.from.recv_timeout(Duration::from_millis(20)) {
                let hit = done(&t);
                self.log.push((self.epoch.elapsed().as_secs_f64(), t));
                if hit {
                    return true;
                }
            }
        }
        false
    }

    fn finish(self) -> Vec<(f64, Telemetry)> {
        self.finish_with().0
    }

    fn finish_with(self) -> (Vec<(f64, Telemetry)>, app::Finished) {
        self.to.send(ToControl::Quit).unwrap();
        let finished = self.thread.join().unwrap();
        // The path counts what the pose did between cycles (navdata), so it is at least the
        // straight line flown; it once counted only motion inside a cycle and read near zero.
        let moved = (finished.state.position_m - finished.start_m).norm();
        assert!(finished.path_m >= moved - 1e-9, "path {} m, moved {moved} m", finished.path_m);
        (self.log, finished)
    }
}

fn stop(emulated: RunningEmulator) -> (EmulatorStats, EmulatedDrone) {
    emulated.stop().unwrap()
}

/// Each failsafe that began in the air, with the data age the client measured as it began.
fn failsafe_onsets(log: &[(f64, Telemetry)]) -> Vec<(Failsafe, f64)> {
    let mut last = (Failsafe::None, None);
    let mut out = Vec::new();
    for (_, t) in log {
        let now = (t.link_status.failsafe, t.link_status.failsafe_age_s);
        if now != last && t.phase != Phase::Landed {
            if let (f @ (Failsafe::Hover | Failsafe::Land), Some(age)) = now {
                out.push((f, age));
            }
        }
        last = now;
    }
    out
}

fn max_x(log: &[(f64, Telemetry)]) -> f64 {
    log.iter().map(|(_, t)| t.state.position_m.x).fold(f64::MIN, f64::max)
}

/// Takes off, flies the scene's full-stick script at the wall for `fly`, lands.
fn wall_flight(
    faults: Faults,
    seed: u64,
    blackout: Option<Duration>,
) -> (Vec<(f64, Telemetry)>, EmulatorStats, EmulatedDrone) {
    let scene = scene();
    let emulated = emulate(&scene, faults, seed);
    let mut console = Console::start(&scene, &emulated);
    assert!(console.until(Duration::from_secs(6), |t| t.link_status.state == LinkState::Ready), "the handshake");
    console.to.send(ToControl::Request(Request::Takeoff)).unwrap();
    // Take-off waits for every configuration key's ACK and the flat trim: under 30 % loss that
    // takes a few round trips more.
    let airborne = console.until(Duration::from_secs(12), |t| t.phase == Phase::Flying);
    let last = &console.log.last().unwrap().1;
    assert!(airborne, "airborne: {:?}, {:?}, {:?}", last.phase, last.link_status, last.notice);
    console.record(Duration::from_secs(5));
    if let Some(b) = blackout {
        emulated.faults.blackout(b);
        console.record(b + Duration::from_millis(1500));
    }
    console.record(Duration::from_secs(6));
    console.to.send(ToControl::Request(Request::Land)).unwrap();
    assert!(console.until(Duration::from_secs(10), |t| t.phase == Phase::Landed), "landed");
    console.record(Duration::from_secs(1));
    let log = console.finish();
    let (stats, drone) = stop(emulated);
    (log, stats, drone)
}

fn assert_stopped_short(log: &[(f64, Telemetry)], drone: &EmulatedDrone, radius_m: f64) {
    let contacts = drone.sim().contacts();
    assert!(contacts.first_collision_s.is_none(), "the emulated drone touched something: {contacts:?}");
    let true_clearance = drone.min_obstacle_clearance_m();
    assert!(true_clearance > 0.1, "true clearance to the wall {true_clearance} m");
    assert!(true_clearance < 0.8, "it came up to the wall before stopping: {true_clearance} m");
    let reckoned = max_x(log);
    assert!(reckoned + radius_m < WALL_X_M, "reckoned front {} m, wall at {WALL_X_M} m", reckoned + radius_m);
    assert!(reckoned > 2.5, "it did fly toward the wall: {reckoned} m");
    let (_, last_flying) = log.iter().rev().find(|(_, t)| t.phase == Phase::Flying).unwrap();
    assert!(last_flying.state.velocity_mps.norm() < 0.2, "stopped, full stick: {}", last_flying.state.velocity_mps);
}

#[test]
fn takes_off_flies_at_the_wall_stops_short_and_lands() {
    let _serial = one_at_a_time();
    let (log, stats, drone) = wall_flight(Faults::default(), 1, None);
    assert_stopped_short(&log, &drone, scene().vehicle.radius_m);
    assert_eq!(drone.phase(), DronePhase::Landed);
    assert!(stats.rejected == 0, "every command parsed: {stats:?}");
    let onsets = failsafe_onsets(&log);
    assert!(onsets.is_empty(), "no failsafe on a clean link: {onsets:?}");
    let flying = log.iter().filter(|(_, t)| t.link_status.state == LinkState::Flying).count();
    assert!(flying > 500, "the link reported flying: {flying} cycles");
    let ages: Vec<f64> = log.iter().filter_map(|(_, t)| t.link_status.data_age_s).filter(|a| a.is_finite()).collect();
    let worst = ages.iter().copied().fold(0.0, f64::max);
    assert!(worst < 0.2, "navdata at 15 Hz is never 200 ms old on a clean link: {worst}");
    eprintln!("clean: max x {:.2} m, true clearance {:.3} m, {stats:?}", max_x(&log), drone.min_obstacle_clearance_m());
}

#[test]
fn under_faults_the_failsafes_fire_on_time_and_the_wall_holds() {
    let _serial = one_at_a_time();
    let faults = Faults { loss: 0.3, jitter_s: 0.1, duplicate: 0.1, garbage: 0.2, ..Default::default() };
    let (log, stats, drone) = wall_flight(faults, 7, Some(Duration::from_secs(1)));
    assert_stopped_short(&log, &drone, scene().vehicle.radius_m);
    assert_eq!(drone.phase(), DronePhase::Landed, "landed");
    assert!(stats.dropped > 100 && stats.duplicated > 20 && stats.garbage_sent > 20, "faults were injected: {stats:?}");
    let onsets = failsafe_onsets(&log);
    let hovers: Vec<f64> = onsets.iter().filter(|(f, _)| *f == Failsafe::Hover).map(|(_, a)| *a).collect();
    assert!(!hovers.is_empty(), "the blackout made it hover: {onsets:?}");
    // The client sends the hover at the deadline itself: a timer, late only by scheduling on a
    // loaded machine (40 ms allowed).
    for age in &hovers {
        assert!((0.3..0.34).contains(age), "hover at navdata age {age} s: {onsets:?}");
    }
    assert!(onsets.iter().all(|(f, _)| *f != Failsafe::Land), "a 1 s blackout does not land: {onsets:?}");
    let lost = log.iter().filter(|(_, t)| t.link_status.state == LinkState::Lost).count();
    assert!(lost >= 60, "the link showed LOST through the blackout: {lost} cycles");
    eprintln!(
        "faults: max x {:.2} m, true clearance {:.3} m, hover onsets at navdata ages {hovers:?}; {stats:?}",
        max_x(&log),
        drone.min_obstacle_clearance_m()
    );
}

#[test]
fn a_long_navdata_blackout_lands_at_the_deadline() {
    let _serial = one_at_a_time();
    let scene = scene();
    let emulated = emulate(&scene, Faults::default(), 3);
    let mut console = Console::start(&scene, &emulated);
    assert!(console.until(Duration::from_secs(3), |t| t.link_status.state == LinkState::Ready));
    console.to.send(ToControl::Request(Request::Takeoff)).unwrap();
    assert!(console.until(Duration::from_secs(8), |t| t.phase == Phase::Flying));
    console.record(Duration::from_millis(500));
    emulated.faults.blackout(Duration::from_secs(8));
    assert!(console.until(Duration::from_secs(3), |t| t.link_status.failsafe == Failsafe::Land), "land failsafe");
    let onsets = failsafe_onsets(&console.log);
    let land_age = onsets.iter().find(|(f, _)| *f == Failsafe::Land).unwrap().1;
    assert!((2.0..2.04).contains(&land_age), "land at navdata age {land_age} s: {onsets:?}");
    std::thread::sleep(Duration::from_secs(5));
    let log = console.finish();
    let (_, drone) = stop(emulated);
    assert!(drone.sim().on_ground(), "the drone landed on the land failsafe: {:?}", drone.phase());
    assert!(drone.sim().contacts().first_collision_s.is_none());
    eprintln!("long blackout: land at navdata age {land_age:.3} s; {} cycles", log.len());
}

#[test]
fn the_emergency_stop_reaches_the_drone_and_it_reports_it() {
    let _serial = one_at_a_time();
    let scene = scene();
    let emulated = emulate(&scene, Faults { loss: 0.3, ..Default::default() }, 5);
    let mut console = Console::start(&scene, &emulated);
    assert!(console.until(Duration::from_secs(3), |t| t.link_status.state == LinkState::Ready));
    console.to.send(ToControl::Request(Request::Takeoff)).unwrap();
    assert!(console.until(Duration::from_secs(8), |t| t.phase == Phase::Flying));
    let sent = Instant::now();
    console.to.send(ToControl::Request(Request::Emergency)).unwrap();
    assert!(console.until(Duration::from_secs(1), |t| t.link_status.vehicle_emergency), "the drone reports emergency");
    let confirmed_s = sent.elapsed().as_secs_f64();
    console.record(Duration::from_secs(2));
    console.finish();
    let (_, drone) = stop(emulated);
    assert_eq!(drone.phase(), DronePhase::Emergency, "motors cut, and not toggled back");
    assert!(drone.sim().on_ground());
    eprintln!("emergency confirmed by navdata {confirmed_s:.3} s after the request (30 % loss)");
}

#[test]
fn angle_mode_flies_at_the_wall_and_stops_short() {
    let _serial = one_at_a_time();
    let scene = scene();
    let emulated = emulate(&scene, Faults::default(), 11);
    let assist = scene.assist_config(Path::new("ardrone-wall")).unwrap();
    let angle = AngleMode { per_mps: assist.angle_per_mps, max_tilt_rad: 12f64.to_radians(), max_speed_mps: 1.0 };
    let mut console = Console::start_in(&scene, &emulated, Some(angle));
    assert!(console.until(Duration::from_secs(6), |t| t.link_status.state == LinkState::Ready));
    console.to.send(ToControl::Request(Request::Takeoff)).unwrap();
    assert!(console.until(Duration::from_secs(8), |t| t.phase == Phase::Flying));
    console.record(Duration::from_secs(11));
    console.to.send(ToControl::Request(Request::Land)).unwrap();
    assert!(console.until(Duration::from_secs(10), |t| t.phase == Phase::Landed), "landed");
    let log = console.finish();
    let (_, drone) = stop(emulated);
    let top = log.iter().map(|(_, t)| t.state.velocity_mps.x).fold(f64::MIN, f64::max);
    eprintln!(
        "angle: max x {:.2} m, top speed {top:.2} m/s, true clearance {:.3} m",
        max_x(&log),
        drone.min_obstacle_clearance_m()
    );
    assert!(log.iter().any(|(_, t)| t.mode == app::CommandMode::Angle));
    assert_stopped_short(&log, &drone, scene.vehicle.radius_m);
}

#[test]
fn take_off_waits_for_the_handshake_the_demo_ack_and_the_flat_trim() {
    let _serial = one_at_a_time();
    let scene = scene();
    let emulated = emulate(&scene, Faults::default(), 3);
    let mut config = ClientConfig::for_drone(IpAddr::V4(Ipv4Addr::LOCALHOST));
    config.at_addr = emulated.at;
    config.navdata_addr = emulated.navdata;
    let link = ArDroneLink::connect(config, &scene).unwrap();
    let assist = scene.assist_config(Path::new("ardrone-wall")).unwrap();
    let control = ControlLoop::new(
        Box::new(link),
        FlightCycle::new(assist, scene.vehicle.radius_m, None).unwrap(),
        Phases::landed(scene.vehicle.radius_m, scene.vehicle.start[2]),
        Instant::now(),
    );
    let (to, inbox) = sync_channel(64);
    let (outbox, from) = sync_channel(256);
    let thread = std::thread::spawn(move || control.run(inbox, outbox));
    // At once, before a single navdata packet: refused, and the pilot is told why.
    to.send(ToControl::Request(Request::Takeoff)).unwrap();
    let until = Instant::now() + Duration::from_secs(1);
    let mut refused = None;
    while refused.is_none() && Instant::now() < until {
        if let Ok(t) = from.recv_timeout(Duration::from_millis(20)) {
            assert_ne!(t.phase, Phase::TakingOff, "took off before the link was ready");
            refused = t.notice.filter(|n| n.starts_with("take-off refused"));
        }
    }
    let refused = refused.expect("a refusal on screen");
    assert!(refused.contains("telemetry") || refused.contains("configuration"), "{refused}");
    // Once the link says it is ready, the same request is taken.
    let until = Instant::now() + Duration::from_secs(6);
    let mut ready = false;
    while !ready && Instant::now() < until {
        if let Ok(t) = from.recv_timeout(Duration::from_millis(20)) {
            ready = t.link_status.not_ready.is_none();
        }
    }
    assert!(ready, "the link became ready");
    to.send(ToControl::Request(Request::Takeoff)).unwrap();
    let until = Instant::now() + Duration::from_secs(4);
    let mut climbing = false;
    while !climbing && Instant::now() < until {
        if let Ok(t) = from.recv_timeout(Duration::from_millis(20)) {
            climbing = t.phase == Phase::TakingOff || t.phase == Phase::Flying;
        }
    }
    assert!(climbing, "taking off");
    std::thread::sleep(Duration::from_millis(300));
    to.send(ToControl::Quit).unwrap();
    thread.join().unwrap();
    let (_, drone) = stop(emulated);
    let m = drone.milestones();
    let order = [m.handshake_s, m.demo_config_s, m.demo_ack_s, m.flat_trim_s, m.takeoff_s];
    let times: Vec<f64> = order.iter().map(|t| t.unwrap_or_else(|| panic!("a step is missing: {m:?}"))).collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "handshake, demo, ACK, FTRIM, take-off in order: {m:?}");
    eprintln!("start-up: {m:?}");
}

/// Issue 19's attack, mid-flight: one valid navdata packet with sequence 0xFFFFFF00 from another
/// host (127.0.0.2) at the client's navdata port, then a burst of them. The client takes only
/// the drone's address and port: no failsafe fires, the flight goes on, the packets are counted.
#[test]
fn forged_navdata_from_another_host_is_refused_and_the_flight_goes_on() {
    let _serial = one_at_a_time();
    use link::ardrone::navdata::{encode, state, Demo};
    let scene = scene();
    let emulated = emulate(&scene, Faults::default(), 1);
    let mut console = Console::start(&scene, &emulated);
    assert!(console.until(Duration::from_secs(6), |t| t.link_status.state == LinkState::Ready), "the handshake");
    console.to.send(ToControl::Request(Request::Takeoff)).unwrap();
    assert!(console.until(Duration::from_secs(12), |t| t.phase == Phase::Flying), "airborne");
    console.record(Duration::from_secs(2));
    let intruder = std::net::UdpSocket::bind("127.0.0.2:0").expect("127.0.0.2 is loopback on Linux");
    let demo = Demo { ctrl_state: 2, battery_percent: 5, ..Default::default() };
    let forged = encode(state::NAVDATA_DEMO, 0xFFFF_FF00, Some(&demo));
    intruder.send_to(&forged, console.navdata_local).unwrap();
    console.record(Duration::from_secs(2));
    for k in 0..200u32 {
        intruder.send_to(&encode(state::NAVDATA_DEMO, 0xFFFF_FF01 + k, Some(&demo)), console.navdata_local).unwrap();
    }
    console.record(Duration::from_secs(3));
    let log = console.finish();
    stop(emulated);
    let after: Vec<&Telemetry> = log.iter().filter(|(t, _)| *t > 0.0).map(|(_, t)| t).collect();
    let last = after.last().unwrap();
    assert_eq!(failsafe_onsets(&log), vec![], "no failsafe fired");
    assert_eq!(last.phase, Phase::Flying, "still flying: {:?}", last.link_status);
    assert_eq!(last.link_status.state, LinkState::Flying);
    assert!(last.link_status.data_age_s.unwrap() < 0.3, "genuine navdata still taken: {:?}", last.link_status);
    assert_eq!(last.link_status.refused_packets, 201, "every forged packet counted: {:?}", last.link_status);
    assert!(last.link_status.battery_percent.unwrap() > 50.0, "the forged 5 % battery was not believed");
}

/// External poses are taken only from the sender `--pose-from` names (here the host 127.0.0.1;
/// the default is any loopback address): a pose from 127.0.0.2 is counted and ignored, the same
/// pose from 127.0.0.1 replaces dead reckoning.
#[test]
fn external_poses_come_only_from_the_admitted_sender() {
    let _serial = one_at_a_time();
    let scene = scene();
    let emulated = emulate(&scene, Faults::default(), 1);
    for (from, taken) in [("127.0.0.2:0", false), ("127.0.0.1:0", true)] {
        let mut config = ClientConfig::for_drone(IpAddr::V4(Ipv4Addr::LOCALHOST));
        config.at_addr = emulated.at;
        config.navdata_addr = emulated.navdata;
        config.pose_bind = Some("127.0.0.1:0".parse().unwrap());
        config.pose_from = link::ardrone::client::PoseFrom::Host(IpAddr::V4(Ipv4Addr::LOCALHOST));
        let link = ArDroneLink::connect(config, &scene).unwrap();
        let pose_port = link.local_addrs().1.unwrap();
        let sender = std::net::UdpSocket::bind(from).unwrap();
        let start = Instant::now();
        let mut source = link::PoseSource::DeadReckoning;
        while start.elapsed() < Duration::from_millis(600) {
            sender.send_to(b"pose 2.0 1.0 1.5 0.3", pose_port).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            source = link::Link::status(&link).pose;
        }
        let counters = link.counters();
        let at = link::Link::state(&link).position_m;
        drop(link);
        if taken {
            assert_eq!(source, link::PoseSource::External, "{counters:?}");
            assert!((at.x - 2.0).abs() < 1e-9 && (at.y - 1.0).abs() < 1e-9, "{at}");
            assert_eq!(counters.foreign_poses, 0);
        } else {
            assert_eq!(source, link::PoseSource::DeadReckoning, "{counters:?}");
            assert!(counters.foreign_poses >= 20 && counters.external_poses == 0, "{counters:?}");
        }
    }
    stop(emulated);
}

/// A flood at the client's navdata port from another host: 20,000 datagrams a second for 2 s,
/// garbage and forged navdata mixed, in mid-flight. The genuine stream stays accepted and no
/// failsafe fires; the loop's period and the command cadence are printed beside a flight without
/// the flood (figures for the closing note, not a timing assertion).
#[test]
fn a_flood_at_the_navdata_port_leaves_the_genuine_stream_accepted() {
    let _serial = one_at_a_time();
    use link::ardrone::navdata::{encode, state, Demo};
    let scene = scene();
    let mut rows = Vec::new();
    for flood in [false, true] {
        let emulated = emulate(&scene, Faults::default(), 1);
        let mut console = Console::start(&scene, &emulated);
        assert!(console.until(Duration::from_secs(6), |t| t.link_status.state == LinkState::Ready), "the handshake");
        console.to.send(ToControl::Request(Request::Takeoff)).unwrap();
        assert!(console.until(Duration::from_secs(12), |t| t.phase == Phase::Flying), "airborne");
        console.record(Duration::from_secs(1));
        let target = console.navdata_local;
        let flooder = flood.then(|| {
            std::thread::spawn(move || {
                let intruder = std::net::UdpSocket::bind("127.0.0.2:0").unwrap();
                let demo = Demo { ctrl_state: 2, ..Default::default() };
                let (start, mut sent) = (Instant::now(), 0u64);
                while start.elapsed() < Duration::from_secs(2) {
                    for k in 0..100u32 {
                        let packet = if k % 2 == 0 {
                            encode(state::NAVDATA_DEMO, 0xF000_0000 + sent as u32, Some(&demo))
                        } else {
                            vec![0x55; 64]
                        };
                        if intruder.send_to(&packet, target).is_ok() {
                            sent += 1;
                        }
                    }
                    // 100 datagrams per 5 ms: 20,000 a second.
                    let due = Duration::from_micros(5_000 * (sent / 100));
                    std::thread::sleep(due.saturating_sub(start.elapsed()));
                }
                sent
            })
        });
        console.record(Duration::from_secs(3));
        let sent = flooder.map(|f| f.join().unwrap());
        let (log, finished) = console.finish_with();
        let (stats, _) = stop(emulated);
        let last = &log.last().unwrap().1;
        assert_eq!(failsafe_onsets(&log), vec![], "flood {flood}: no failsafe");
        assert_eq!(last.phase, Phase::Flying);
        assert!(last.link_status.data_age_s.unwrap() < 0.3, "{:?}", last.link_status);
        if let Some(sent) = sent {
            assert!(sent > 30_000, "the flood went out: {sent}");
            // The kernel drops what the socket's buffer cannot hold; what it delivered was refused.
            assert!(last.link_status.refused_packets > 1_000, "{:?}", last.link_status);
        }
        rows.push((flood, sent, finished.period, stats.commands, last.link_status.refused_packets));
    }
    for (flood, sent, period, commands, refused) in rows {
        println!(
            "flood {flood} ({sent:?} sent, {refused} refused): loop p50 {:.2} ms p99 {:.2} ms max {:.2} ms, {} overruns in {} cycles; {commands} AT commands taken",
            period.p50_ms, period.p99_ms, period.max_ms, period.overruns, period.cycles
        );
    }
}

/// A drone that reboots on the ground (its navdata sequence back to 1, bootstrap again) is
/// re-adopted on its own packets: the client hands it the handshake again after a second of
/// silence, takes its new stream on the third packet in order, and is ready to fly again.
#[test]
fn a_rebooted_drone_is_re_adopted_on_its_own_packets() {
    let _serial = one_at_a_time();
    let scene = scene();
    let emulated = emulate(&scene, Faults::default(), 1);
    let mut config = ClientConfig::for_drone(IpAddr::V4(Ipv4Addr::LOCALHOST));
    config.at_addr = emulated.at;
    config.navdata_addr = emulated.navdata;
    let link = ArDroneLink::connect(config, &scene).unwrap();
    let ready = |link: &ArDroneLink, limit: Duration| {
        let start = Instant::now();
        while start.elapsed() < limit {
            let s = link::Link::status(link);
            if s.state == LinkState::Ready && s.not_ready.is_none() {
                return Some(start.elapsed());
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    };
    assert!(ready(&link, Duration::from_secs(6)).is_some(), "ready before the reboot");
    let before = link.counters();
    emulated.faults.reboot();
    std::thread::sleep(Duration::from_millis(300));
    let again = ready(&link, Duration::from_secs(6));
    let after = link.counters();
    drop(link);
    stop(emulated);
    let again = again.unwrap_or_else(|| panic!("ready again after the reboot: {after:?}"));
    // The handshake comes after 1 s of silence; the new stream's first two packets wait.
    println!("ready again {again:?} after the reboot (+0.3 s), {} packets held", after.stale - before.stale);
    assert!(again < Duration::from_secs(3), "{again:?}");
    assert!(after.stale - before.stale <= 2, "the new stream taken on its third packet: {before:?} -> {after:?}");
    assert_eq!(after.foreign, 0);
}
