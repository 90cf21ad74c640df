//! The console's control loop on its own thread, in real time, without a window: take-off,
//! flying on stick reports, the stale-input hover when reports stop (a stalled UI), landing,
//! and the loop's timing.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};

use app::PilotCommand;
use app::{Closed, GateState};
use app::{ControlLoop, FlightCycle, Phase, Phases, Request, StickReport, Telemetry, ToControl};
use link::{Scene, Simulator};
use nalgebra::Vector3;

fn scene() -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/playground.toml");
    Scene::load(&path).unwrap()
}

/// The console's control loop on the simulator, the vehicle landed below the scene's start,
/// taking off to `takeoff_z_m`.
fn landed_loop(scene: &Scene, config: assist::AssistConfig, takeoff_z_m: f64, epoch: Instant) -> ControlLoop {
    let mut landed = scene.clone();
    landed.vehicle.start[2] = scene.vehicle.radius_m;
    ControlLoop::new(
        Box::new(Simulator::new(&landed)),
        FlightCycle::new(config, scene.vehicle.radius_m, None).unwrap(),
        Phases::landed(scene.vehicle.radius_m, takeoff_z_m),
        epoch,
    )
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
    let epoch = Instant::now();
    let control = landed_loop(&scene, scene.assist_config(Path::new("playground")).unwrap(), 1.5, epoch);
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

#[test]
fn the_take_off_stops_below_a_roof_an_upward_rangefinder_reads() {
    // `ring-ceiling`'s roof lowered to an underside 1.6 m up, over the take-off spot; the
    // take-off height 1.5 m would put the vehicle's top into it.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/ring-ceiling.toml");
    let mut scene = Scene::load(&path).unwrap();
    scene.obstacle[0].center[2] = 1.8;
    let fly = |scene: &Scene| {
        let control = landed_loop(scene, scene.assist_config(&path).unwrap(), 1.5, Instant::now());
        let (tx, inbox) = sync_channel(64);
        let (outbox, rx) = sync_channel(8);
        let handle = std::thread::spawn(move || control.run(inbox, outbox));
        tx.send(ToControl::Request(Request::Takeoff)).unwrap();
        let t = latest(&rx, Duration::from_millis(4000));
        tx.send(ToControl::Quit).unwrap();
        (t, handle.join().unwrap())
    };
    let (t, finished) = fly(&scene);
    let z = t.state.position_m.z;
    assert_eq!(t.phase, Phase::Flying, "the take-off ended: z = {z}");
    // The stop distance 0.65 m below the roof, give or take the last cycle's climb.
    assert!((0.85..=0.97).contains(&z), "it stopped below the roof: z = {z}");
    let truth = finished.truth.unwrap();
    let clearance = truth.min_obstacle_clearance_m.unwrap();
    assert!(clearance > 0.27, "{clearance} m from the roof");
    // Without the rangefinder the take-off climbs into the roof.
    scene.vehicle.upward_rangefinder_m = 0.0;
    let (_, blind) = fly(&scene);
    let clearance = blind.truth.unwrap().min_obstacle_clearance_m.unwrap();
    assert!(clearance < 0.0, "observed: blind, it climbs into the roof ({clearance} m)");
}

/// The console's real control loop, in real time, flying `narrow-fov-side-wall`'s own stick
/// script after its automatic take-off, recording to `log`; with the hazard memory as given.
fn console_flight(memory: bool, log: &Path) -> app::Finished {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/narrow-fov-side-wall.toml");
    let scene = Scene::load(&path).unwrap();
    let mut config = scene.assist_config(&path).unwrap();
    config.hazard_memory = memory;
    // Collisions pass, as in the headless runner, so both report the same thing.
    let control = landed_loop(&scene, config, scene.vehicle.start[2], Instant::now())
        .with_script(link::sim::operator::ScriptedOperator::new(&scene.operator, scene.vehicle.max_speed_mps))
        .with_recorder(app::Recorder::start(Some(log), None, "simulator", false).unwrap());
    let (tx, inbox) = sync_channel(64);
    let (outbox, rx) = sync_channel(8);
    let handle = std::thread::spawn(move || control.run(inbox, outbox));
    // Take-off (about 2 s) and the script's 10 s, with a second to spare.
    let until = Instant::now() + Duration::from_secs(13);
    while Instant::now() < until {
        while rx.try_recv().is_ok() {}
        std::thread::sleep(Duration::from_millis(20));
    }
    tx.send(ToControl::Quit).unwrap();
    handle.join().unwrap()
}

#[test]
fn the_console_keeps_off_the_side_wall_with_the_memory_and_hits_it_without() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let (with_log, without_log) = (dir.join("side-wall-map.mcap"), dir.join("side-wall-nomap.mcap"));
    let without = std::thread::spawn({
        let log = without_log.clone();
        move || console_flight(false, &log)
    });
    let with = console_flight(true, &with_log);
    let without = without.join().unwrap();
    let (w, wo) = (with.truth.unwrap(), without.truth.unwrap());
    eprintln!("console, memory on: {w:?}, final {}, period {:?}", with.state.position_m, with.period);
    eprintln!("console, memory off: {wo:?}, final {}, period {:?}", without.state.position_m, without.period);
    assert_eq!(w.first_collision_s, None, "with the memory: {w:?}");
    assert!(w.min_obstacle_clearance_m.unwrap() > 0.0, "{w:?}");
    assert!(wo.first_collision_s.is_some(), "on the latest scan alone the wall is never seen: {wo:?}");
    // The headless runner gives the same outcome on the same scene.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/narrow-fov-side-wall.toml");
    let scene = Scene::load(&path).unwrap();
    let headless = app::run_scene(&scene, &path, &app::RunOptions::default()).unwrap().report;
    assert!(!headless.collided, "headless with the memory: {headless:?}");
    let mut nomap = scene.clone();
    nomap.assist.0.insert("hazard_memory".into(), false.into());
    let headless_nomap = app::run_scene(&nomap, &path, &app::RunOptions::default()).unwrap().report;
    assert!(headless_nomap.collided, "headless without the memory: {headless_nomap:?}");
    eprintln!(
        "headless: memory on min clearance {:.3} m; memory off collides at {:?} s",
        headless.min_clearance_m, headless_nomap.first_collision_s
    );

    // What-if re-runs the console's recorded flight through the same cycle: every cycle's V_ref
    // comes back, the memory included.
    for (finished, log) in [(with, &with_log), (without, &without_log)] {
        let summary = finished.recording.unwrap().unwrap();
        assert_eq!(summary.dropped_cycles, 0, "{summary:?}");
        let log = app::Log::open(log).unwrap();
        let (cycles, report) = app::whatif::run(&log, &[]).unwrap();
        assert_eq!(cycles.len(), log.cycles.len());
        let worst = cycles.iter().map(|c| (c.rerun_v_ref - c.logged_v_ref).norm()).fold(0.0, f64::max);
        assert_eq!(report.differing_cycles, 0, "{report:?}");
        assert!(worst < app::whatif::SAME, "V_ref re-run differs by {worst} m/s");
    }
}

/// Flies the scene `name` (under `assets/scenes`) headless for `seconds`, recording it to
/// `log_name` in the tests' scratch folder: the flight and its log, read back.
fn recorded(name: &str, log_name: &str, seconds: f64) -> (app::Flight, app::Log) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../assets/scenes/{name}.toml"));
    let scene = Scene::load(&path).unwrap();
    let log = Path::new(env!("CARGO_TARGET_TMPDIR")).join(log_name);
    let recorder = app::Recorder::start(Some(&log), None, "simulator", true).unwrap();
    let flight = app::fly_recorded(&scene, &path, &app::RunOptions::default(), seconds, Some(&recorder)).unwrap();
    recorder.finish().unwrap();
    (flight, app::Log::open(&log).unwrap())
}

#[test]
fn the_runner_and_what_if_give_the_same_reference_for_the_same_input() {
    let (flight, log) = recorded("narrow-fov-side-wall", "side-wall-headless.mcap", 10.0);
    assert_eq!(log.cycles.len(), flight.run.trace.len());
    let (cycles, report) = app::whatif::run(&log, &[]).unwrap();
    assert_eq!(report.differing_cycles, 0, "{report:?}");
    for (c, s) in cycles.iter().zip(&flight.run.trace) {
        assert!((c.rerun_v_ref - s.reference_mps).norm() < app::whatif::SAME, "at {} s", s.time_s);
    }
    // A change shows: the memory off makes the same input turn into the wall.
    let (_, changed) = app::whatif::run(&log, &[("hazard_memory".into(), "false".into())]).unwrap();
    assert!(changed.differing_cycles > 0, "{changed:?}");
}

#[test]
fn the_rangefinder_reading_is_logged_and_what_if_flies_on_it() {
    let (flight, log) = recorded("ring-descent", "ring-descent.mcap", 8.0);
    assert!(!flight.run.report.collided);
    // Over open ground the reading is the centre's height.
    for c in &log.cycles {
        let ground_m = c.reference.ground_m.expect("every cycle logs the reading");
        assert!((ground_m - c.state.position_m.z).abs() < 0.05, "{ground_m} at z {}", c.state.position_m.z);
    }
    let (_, same) = app::whatif::run(&log, &[]).unwrap();
    assert_eq!(same.differing_cycles, 0, "{same:?}");
    // Without the floor the same stick descends further.
    let (_, changed) = app::whatif::run(&log, &[("ground_floor".into(), "false".into())]).unwrap();
    assert!(changed.differing_cycles > 0, "{changed:?}");
}

#[test]
fn the_upward_rangefinder_reading_is_logged_and_what_if_flies_on_it() {
    let (flight, log) = recorded("ring-ceiling", "ring-ceiling.mcap", 8.0);
    assert!(!flight.run.report.collided);
    // Under the roof (its underside 3 m up, from x = -2 to 14) the reading is the gap to it.
    let mut under = 0;
    for c in &log.cycles {
        let p = c.state.position_m;
        if (-1.5..13.5).contains(&p.x) {
            let ceiling_m = c.reference.ceiling_m.expect("every cycle under the roof logs the reading");
            assert!((ceiling_m - (3.0 - p.z)).abs() < 0.05, "{ceiling_m} at z {}", p.z);
            under += 1;
        }
    }
    assert!(under > 500, "{under} cycles under the roof");
    let (_, same) = app::whatif::run(&log, &[]).unwrap();
    assert_eq!(same.differing_cycles, 0, "{same:?}");
    // Without the ceiling the same stick climbs further.
    let (_, changed) = app::whatif::run(&log, &[("overhead_ceiling".into(), "false".into())]).unwrap();
    assert!(changed.differing_cycles > 0, "{changed:?}");
}

#[test]
fn the_stick_reaches_the_loop_while_no_window_draws() {
    use app::console::input::pilot::PilotLimits;
    use app::console::input::{Pilot, PilotReader};
    let scene = scene();
    let epoch = Instant::now();
    let control = landed_loop(&scene, scene.assist_config(Path::new("playground")).unwrap(), 1.5, epoch);
    let (tx, inbox) = sync_channel(64);
    let (outbox, rx) = sync_channel(8);
    let handle = std::thread::spawn(move || control.run(inbox, outbox));
    let limits = PilotLimits { max_speed_mps: 1.0, max_climb_mps: 1.0, max_yaw_rate_rps: 1.0 };
    let reader = PilotReader::start(Pilot::new(limits), epoch, tx.clone()).unwrap();
    reader.pilot().keyboard.focus(true);
    tx.send(ToControl::Request(Request::Takeoff)).unwrap();
    let t = latest(&rx, Duration::from_millis(3500));
    assert_eq!(t.phase, Phase::Flying, "airborne: z = {}", t.state.position_m.z);
    // No window draws a frame from here on (a stalled UI): only the reader runs. Hold S, back.
    reader.pilot().keyboard.key(winit::keyboard::KeyCode::KeyS, true);
    let x0 = t.state.position_m.x;
    let until = Instant::now() + Duration::from_secs(2);
    let (mut open, mut closed) = (0, 0);
    while Instant::now() < until {
        if let Ok(t) = rx.recv_timeout(Duration::from_millis(50)) {
            if t.gate == GateState::Open {
                open += 1;
            } else {
                closed += 1;
            }
        }
    }
    let t = latest(&rx, Duration::from_millis(10));
    assert_eq!(closed, 0, "the gate closed in {closed} of {} cycles while the key was held", open + closed);
    assert!(x0 - t.state.position_m.x > 1.0, "flew back on the held key: {} m", x0 - t.state.position_m.x);
    drop(reader);
    tx.send(ToControl::Quit).unwrap();
    let finished = handle.join().unwrap();
    // Every cycle that flew the stick flew a reading younger than the gate's staleness limit.
    let age = finished.stick_age;
    assert!(age.cycles > 150, "{age:?}");
    assert!(age.max_ms < 200.0, "the stick reached the loop {} ms old", age.max_ms);
}
