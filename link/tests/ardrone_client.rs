//! The AR.Drone client's [`Link`] against the emulator on loopback, without the console: the
//! failsafe on the pilot's commands (a control loop that stops calling), the external pose
//! input, and landing when the link is dropped.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::path::Path;
use std::time::{Duration, Instant};

use link::ardrone::drone::{DronePhase, EmulatedDrone};
use link::ardrone::emulator::{Emulator, EmulatorConfig, RunningEmulator};
use link::ardrone::{ArDroneLink, ClientConfig};
use link::{Failsafe, Link, LinkState, PoseSource, Scene, VehicleCommand};
use nalgebra::{Point3, Vector3};

fn scene() -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/ardrone-wall.toml")).unwrap()
}

struct Emulated {
    config: ClientConfig,
    running: RunningEmulator,
}

impl Emulated {
    fn start(scene: &Scene) -> Self {
        let running =
            Emulator::spawn(scene, EmulatorConfig { at_port: 0, navdata_port: 0, ..Default::default() }).unwrap();
        let mut config = ClientConfig::for_drone(IpAddr::V4(Ipv4Addr::LOCALHOST));
        config.at_addr = running.at;
        config.navdata_addr = running.navdata;
        Self { config, running }
    }

    fn stop(self) -> EmulatedDrone {
        self.running.stop().unwrap().1
    }
}

/// Calls `command` every 10 ms for `seconds`, as a control loop does.
fn drive(link: &mut ArDroneLink, command: &VehicleCommand, seconds: f64) {
    let until = Instant::now() + Duration::from_secs_f64(seconds);
    while Instant::now() < until {
        link.command(command, 0.01).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn wait_for(link: &ArDroneLink, limit_s: f64, what: impl Fn(&ArDroneLink) -> bool) -> Option<f64> {
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < limit_s {
        if what(link) {
            return Some(start.elapsed().as_secs_f64());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

const CLIMB: VehicleCommand = VehicleCommand::Velocity { velocity_mps: Vector3::new(0.0, 0.0, 0.2), yaw_rate_rps: 0.0 };

#[test]
fn a_control_loop_that_stops_calling_gets_a_hover_then_a_landing() {
    let scene = scene();
    let emulated = Emulated::start(&scene);
    let mut link = ArDroneLink::connect(emulated.config.clone(), &scene).unwrap();
    assert!(wait_for(&link, 3.0, |l| l.status().state == LinkState::Ready).is_some(), "{:?}", link.status());
    drive(&mut link, &CLIMB, 4.0);
    assert_eq!(link.status().state, LinkState::Flying);
    assert!(link.state().position_m.z > 1.0, "took off: {}", link.state().position_m);
    // The altimeter is the downward rangefinder: from the drone's underside, so the centre's
    // height at rest is added (the emulated drone's truth is the simulator's centre height).
    let flying_m = link.ranges().ground_m.expect("fresh navdata give the altimeter");
    assert!(flying_m > 1.0, "the altimeter reads the climb: {flying_m} m");
    // The loop stops: hover after 0.3 s of silence, land after 2 s.
    let hover = wait_for(&link, 1.0, |l| l.status().failsafe == Failsafe::Hover).unwrap();
    let land = wait_for(&link, 3.0, |l| l.status().failsafe == Failsafe::Land).unwrap() + hover;
    assert!((0.28..0.36).contains(&hover), "hover {hover} s after the last command");
    assert!((1.95..2.06).contains(&land), "land {land} s after the last command");
    let measured = link.status().failsafe_age_s.unwrap();
    assert!((2.0..2.04).contains(&measured), "the client's own measure of the command age: {measured}");
    assert!(wait_for(&link, 6.0, |l| l.status().state == LinkState::Ready).is_some(), "down: {:?}", link.status());
    let counters = link.counters();
    assert!(counters.hovers >= 1 && counters.lands >= 1, "{counters:?}");
    let landed_m = link.ranges().ground_m.expect("a landed drone's navdata still come");
    drop(link);
    let drone = emulated.stop();
    assert_eq!(drone.phase(), DronePhase::Landed);
    let truth_z = drone.sim().state().position_m.z;
    assert!(
        (landed_m - truth_z).abs() < 0.02,
        "landed, the altimeter gives {landed_m} m to the centre, truly {truth_z} m"
    );
    assert!(drone.sim().contacts().first_collision_s.is_none());
    eprintln!("stale commands: hover after {hover:.3} s, land after {land:.3} s (client: {measured:.4} s)");
}

#[test]
fn an_external_pose_replaces_dead_reckoning_while_fresh() {
    let scene = scene();
    let emulated = Emulated::start(&scene);
    let pose_port = UdpSocket::bind("127.0.0.1:0").unwrap();
    let pose_addr = pose_port.local_addr().unwrap();
    drop(pose_port);
    let mut config = emulated.config.clone();
    config.pose_bind = Some(pose_addr);
    let link = ArDroneLink::connect(config, &scene).unwrap();
    assert!(wait_for(&link, 3.0, |l| l.status().state == LinkState::Ready).is_some());
    assert_eq!(link.status().pose, PoseSource::DeadReckoning);
    let start = link.state().position_m;
    assert!((start - Point3::new(0.0, 0.0, 0.3)).norm() < 0.02, "the scene's start, resting: {start}");
    let mocap = UdpSocket::bind(SocketAddr::from(([127, 0, 0, 1], 0))).unwrap();
    for _ in 0..20 {
        mocap.send_to(b"pose 1.0 -0.5 0.31 0.7071068 0 0 0.7071068", pose_addr).unwrap();
        mocap.send_to(b"not a pose", pose_addr).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let s = link.state();
    assert_eq!(link.status().pose, PoseSource::External);
    assert!((s.position_m - Point3::new(1.0, -0.5, 0.31)).norm() < 1e-9, "{}", s.position_m);
    assert!((s.yaw_rad() - std::f64::consts::FRAC_PI_2).abs() < 1e-6, "{}", s.yaw_rad());
    assert!(link.counters().external_rejected >= 20);
    // Poses stop: after 0.2 s, dead reckoning again (the drone never moved).
    std::thread::sleep(Duration::from_millis(300));
    let s = link.state();
    assert_eq!(link.status().pose, PoseSource::DeadReckoning);
    assert!((s.position_m - start).norm() < 0.05, "{}", s.position_m);
    drop(link);
    emulated.stop();
}

#[test]
fn dropping_the_link_lands_the_drone() {
    let scene = scene();
    let emulated = Emulated::start(&scene);
    let mut link = ArDroneLink::connect(emulated.config.clone(), &scene).unwrap();
    assert!(wait_for(&link, 3.0, |l| l.status().state == LinkState::Ready).is_some());
    drive(&mut link, &CLIMB, 4.0);
    drop(link);
    std::thread::sleep(Duration::from_millis(300));
    let drone = emulated.stop();
    assert_eq!(drone.phase(), DronePhase::Landing, "told to land at once, not by the 2 s watchdog");
}

#[test]
fn a_drone_that_never_answers_is_never_told_to_take_off() {
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    silent.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let mut config = ClientConfig::for_drone(IpAddr::V4(Ipv4Addr::LOCALHOST));
    config.at_addr = silent.local_addr().unwrap();
    config.navdata_addr = SocketAddr::from(([127, 0, 0, 1], 9));
    let mut link = ArDroneLink::connect(config, &scene()).unwrap();
    drive(&mut link, &CLIMB, 0.3);
    let status = link.status();
    assert_eq!((status.state, status.failsafe), (LinkState::Connecting, Failsafe::Land));
    assert!(status.data_age_s.unwrap().is_infinite());
    let mut buf = [0u8; 1024];
    let mut refs = Vec::new();
    while let Ok((n, _)) = silent.recv_from(&mut buf) {
        let text = String::from_utf8_lossy(&buf[..n]).to_string();
        refs.extend(text.split('\r').filter(|c| c.starts_with("AT*REF=")).map(str::to_owned));
        if refs.len() > 5 {
            break;
        }
    }
    assert!(refs.len() > 5, "commands flowed: {refs:?}");
    assert!(refs.iter().all(|r| r.ends_with(",290717696")), "land only: {refs:?}");
}
