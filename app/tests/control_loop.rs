//! The console's control loop on its own thread, in real time, without a window: take-off,
//! flying on stick reports, the stale-input hover when reports stop (a stalled UI), landing,
//! and the loop's timing.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};

use app::console::input::gate::{Closed, GateState};
use app::console::input::pilot::PilotCommand;
use app::{ControlLoop, FlightCycle, Phase, Phases, Request, StickReport, Telemetry, ToControl};
use link::{Scene, Simulator};
use nalgebra::Vector3;

fn scene() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/playground.toml");
    Scene::load(&path).unwrap()
}

/// The newest telemetry after waiting `wait`.
fn latest(rx: &Receiver<Telemetry>, wait: Duration) -> Telemetry {
    let until = Instant::now() + wait;
    let mut last = None;
    while Instant::now() < until || last.is_none() {
        if let Ok(t) = rx.recv_timeout(Duration::from_millis(50)) {
            last = Some(t);
        }
    }
    while let Ok(t) = rx.try_recv() {
        last = Some(t);
    }
    last.unwrap()
}

#[test]
fn takes_off_flies_the_stick_hovers_when_input_stops_and_lands() {
    let scene = scene();
    let mut landed = scene.clone();
    landed.vehicle.start[2] = scene.vehicle.radius_m;
    let epoch = Instant::now();
    let config = scene.assist_config(Path::new("playground")).unwrap();
    let control = ControlLoop::new(
        Box::new(Simulator::new(&landed)),
        FlightCycle::new(config, scene.vehicle.radius_m, None).unwrap(),
        Phases::landed(scene.vehicle.radius_m, 1.5),
        epoch,
    );
    let (tx, inbox) = sync_channel(64);
    let (outbox, rx) = sync_channel(8);
    let handle = std::thread::spawn(move || control.run(inbox, outbox));
    tx.send(ToControl::Request(Request::Takeoff)).unwrap();
    let t = latest(&rx, Duration::from_millis(3500));
    assert_eq!(t.phase, Phase::Flying, "airborne after 3.5 s: z = {}", t.state.position_m.z);
    assert!((t.state.position_m.z - 1.5).abs() < 0.25, "at the take-off height: {}", t.state.position_m.z);

    // Fly backward (open room behind the start) on fresh stick reports for 2 s; the first
    // report is centred, which opens the gate.
    let forward = PilotCommand { velocity_body_mps: Vector3::new(-1.0, 0.0, 0.0), yaw_rate_rps: 0.0 };
    let x0 = t.state.position_m.x;
    for i in 0..40 {
        let centred = i == 0;
        let command = if centred { PilotCommand::default() } else { forward };
        let stamp_s = epoch.elapsed().as_secs_f64();
        tx.send(ToControl::Stick(StickReport { command, connected: true, centred, stamp_s })).unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let t = latest(&rx, Duration::from_millis(10));
    assert_eq!(t.gate, GateState::Open);
    assert!(x0 - t.state.position_m.x > 1.0, "flew: {} m", x0 - t.state.position_m.x);
    assert!((t.command_mps - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-6, "V_in is the stick: {}", t.command_mps);

    // The UI stops reporting: within the 200 ms stale limit plus a cycle, the stick is dropped.
    let t = latest(&rx, Duration::from_millis(300));
    assert_eq!(t.gate, GateState::Closed(Closed::Stale));
    assert_eq!(t.command_mps, Vector3::zeros(), "hover");
    let t = latest(&rx, Duration::from_millis(1500));
    assert!(t.state.velocity_mps.norm() < 0.3, "braked to a hover: {}", t.state.velocity_mps);

    tx.send(ToControl::Request(Request::Land)).unwrap();
    let t = latest(&rx, Duration::from_millis(5500));
    assert_eq!(t.phase, Phase::Landed, "down after 5.5 s from 1.5 m: z = {}", t.state.position_m.z);
    tx.send(ToControl::Quit).unwrap();
    let finished = handle.join().unwrap();
    assert!(finished.period.cycles > 1000);
    // The loop must hold its 10 ms period on average even on a loaded 2-core machine.
    assert!((finished.period.p50_ms - 10.0).abs() < 1.0, "{:?}", finished.period);
}
