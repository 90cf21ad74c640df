//! The MAVLink link against software no one here wrote, over loopback, each run bounded in time:
//!
//! - pymavlink (`tests/python/mavlink_gcs.py`) as a ground station flies our emulator
//!   (`groundstation emulate-mavlink`), PX4 and ArduPilot personalities: heartbeat, streams at
//!   the intervals it asks, arm, take-off, OFFBOARD/GUIDED velocity setpoints that move the
//!   vehicle, OBSTACLE_DISTANCE that decodes, land and disarm.
//! - MAVSDK-Python (`tests/python/mavsdk_autopilot.py`) as the autopilot: our console,
//!   scripted, connects, arms, takes off, streams setpoints that match `V_ref`, lands; the peer
//!   checks what it receives.
//! - MAVLink 2 signing against pymavlink's: a signing emulator takes a signed pymavlink and
//!   refuses an unsigned one.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/console.rs"]
mod console;
#[path = "support/python.rs"]
mod python;

use console::console;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Starts the emulator on a free loopback port; returns it and its address.
fn emulator(autopilot: &str, extra: &[&str]) -> (std::process::Child, String) {
    let scene = format!("{}/../assets/scenes/mavlink-wall.toml", env!("CARGO_MANIFEST_DIR"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["emulate-mavlink", "--autopilot", autopilot, "--bind", "127.0.0.1:0", "--gcs", "127.0.0.1:9"])
        .args(["--scene", &scene, "--exit-after", "40"])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    // "emulating a px4 vehicle (system 1) on udp 127.0.0.1:PORT, sending to ..."
    let addr = line.split("on udp ").nth(1).and_then(|r| r.split(',').next()).unwrap_or_else(|| panic!("{line}"));
    (child, addr.to_owned())
}

#[test]
fn pymavlink_flies_our_emulator_as_px4_and_as_ardupilot() {
    let python = python::python_with_tools();
    let script = format!("{}/../tests/python/mavlink_gcs.py", env!("CARGO_MANIFEST_DIR"));
    for (autopilot, mav_autopilot) in [("px4", 12), ("ardupilot", 3)] {
        let (mut emu, addr) = emulator(autopilot, &[]);
        let out = Command::new(&python).arg(&script).arg(&addr).arg(autopilot).output().unwrap();
        emu.kill().ok();
        emu.wait().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{autopilot}: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
        let seen: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(seen["autopilot"], mav_autopilot, "{autopilot}: HEARTBEAT's autopilot");
        assert_eq!(seen["type"], 2, "MAV_TYPE_QUADROTOR");
        assert!(seen["takeoff_z"].as_f64().unwrap() < -1.3, "{autopilot}: climbed (NED z): {seen}");
        let flown = seen["flown_m"].as_f64().unwrap();
        assert!(flown > 1.5, "{autopilot}: 3 s of 1 m/s setpoints moved it {flown} m");
        let od = &seen["obstacle"];
        assert_eq!((od["frame"].as_u64(), od["bins"].as_u64()), (Some(12), Some(72)), "MAV_FRAME_BODY_FRD, 72 bins");
        // The wall's face is 4 m ahead of the start; the vehicle flew about 2.3 m towards it.
        let ahead_m = od["ahead_cm"].as_f64().unwrap() / 100.0;
        assert!((ahead_m - (4.0 - flown)).abs() < 0.3, "{autopilot}: wall {ahead_m} m ahead after {flown} m");
        assert_eq!(seen["disarmed"], true, "{autopilot}: landed and disarmed");
        assert_eq!(seen["landed_state"], 1, "MAV_LANDED_STATE_ON_GROUND");
        let texts: Vec<&str> = seen["statustext"].as_array().unwrap().iter().filter_map(|t| t.as_str()).collect();
        assert!(texts.contains(&"Takeoff detected") && texts.contains(&"Landing detected"), "{texts:?}");
    }
}

/// MAVLink 2 signing against pymavlink's: with the same key, pymavlink flies the signed emulator
/// and sees its packets signed; without a key, its commands are refused and it gets nowhere.
#[test]
fn signed_links_take_only_signed_packets_checked_by_pymavlink() {
    let python = python::python_with_tools();
    let script = format!("{}/../tests/python/mavlink_gcs.py", env!("CARGO_MANIFEST_DIR"));
    // A passphrase in the key file, hashed as MAVProxy's `signing setup` does.
    let key_file = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("signing.key");
    std::fs::write(&key_file, "correct horse battery staple\n").unwrap();
    let key_path = key_file.to_str().unwrap();
    // pymavlink gets the passphrase and hashes it itself (hashlib), as MAVProxy does.
    let key = "correct horse battery staple";
    let (mut emu, addr) = emulator("px4", &["--signing-key", key_path]);
    let signed = Command::new(&python).arg(&script).arg(&addr).arg("px4").arg(key).output().unwrap();
    let (mut emu2, addr2) = emulator("px4", &["--signing-key", key_path]);
    let unsigned = Command::new(&python).arg(&script).arg(&addr2).arg("px4").output().unwrap();
    for e in [&mut emu, &mut emu2] {
        e.kill().ok();
        e.wait().unwrap();
    }
    let stdout = String::from_utf8_lossy(&signed.stdout);
    assert!(signed.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&signed.stderr));
    let seen: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(seen["signed"], true, "the emulator's packets carry signatures: {seen}");
    assert_eq!(seen["disarmed"], true, "{seen}");
    assert!(!unsigned.status.success(), "unsigned commands were taken: {}", String::from_utf8_lossy(&unsigned.stdout));
    let why = String::from_utf8_lossy(&unsigned.stderr);
    assert!(why.contains("step failed: interval"), "refused at its first command: {why}");
}

/// MAVSDK-Python as the autopilot (its ActionServer, TelemetryServer and MavlinkDirectServer,
/// over a kinematic body): our console, scripted, connects, arms, takes off, goes OFFBOARD,
/// streams setpoints that are the logged `V_ref`, and lands when it closes. MAVSDK's heartbeat
/// names no autopilot (MAV_AUTOPILOT_GENERIC), so the console is told to fly it as PX4, whose
/// modes MAVSDK's servers speak.
#[test]
fn mavsdk_as_the_autopilot_takes_our_consoles_commands_and_setpoints() {
    let python = python::python_with_tools();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let (seen_path, log) = (dir.join("mavsdk-seen.json"), dir.join("mavsdk-flight.mcap"));
    std::fs::remove_file(&seen_path).ok();
    let listen = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = listen.local_addr().unwrap().port();
    drop(listen);
    let script = format!("{}/../tests/python/mavsdk_autopilot.py", env!("CARGO_MANIFEST_DIR"));
    let autopilot = Command::new(&python)
        .arg(&script)
        .arg(port.to_string())
        .arg(&seen_path)
        .arg("45")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let forward = format!("{}/../assets/scripts/forward.toml", env!("CARGO_MANIFEST_DIR"));
    let out = console()
        .args(["fly", "--mavlink", &format!("udpin:127.0.0.1:{port}"), "--generic-as", "px4"])
        .args(["--script", &forward, "--exit-after", "20", "--width", "800", "--height", "600"])
        .args(["--record", log.to_str().unwrap()])
        .output()
        .expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    let peer = autopilot.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the console: {:?}: {stderr}", out.status);
    assert!(peer.status.success(), "MAVSDK: {}", String::from_utf8_lossy(&peer.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&std::fs::read(&seen_path).unwrap()).unwrap();
    assert_eq!(seen["problems"].as_array().map(Vec::len), Some(0), "{}", seen["problems"]);
    assert!(seen["gcs_heartbeats"].as_u64().unwrap() >= 10, "our 1 Hz GCS heartbeat: {}", seen["gcs_heartbeats"]);
    let arms = seen["arm"].as_array().unwrap();
    assert!(arms.iter().any(|a| a["arm"] == true), "armed: {arms:?}");
    assert!(seen["takeoff"].as_u64().unwrap() >= 1 && seen["land"].as_u64().unwrap() >= 1, "{seen}");
    assert!(seen["modes"].as_array().unwrap().contains(&serde_json::json!(7)), "OFFBOARD asked: {}", seen["modes"]);
    let takeoff = seen["commands"].as_array().unwrap().iter().find(|c| c["command"] == 22).unwrap();
    let h = takeoff["param7"].as_f64().unwrap() - 488.0;
    assert!(h > 0.5 && h < 3.0, "take-off to the console's height above MAVSDK's home: {h} m");
    assert_eq!(seen["final"]["armed"], false, "landed and disarmed: {}", seen["final"]);
    // Every moving setpoint MAVSDK decoded is one of the console's V_ref, in NED.
    let flight = app::Log::open(&log).unwrap();
    let v_refs: Vec<[f64; 3]> = flight.cycles.iter().map(|c| c.reference.v_ref).collect();
    let setpoints = seen["setpoints"].as_array().unwrap();
    let moving: Vec<&serde_json::Value> = setpoints.iter().filter(|s| s["vx"].as_f64().unwrap().abs() > 0.05).collect();
    assert!(moving.len() > 100, "{} setpoints, {} moving", setpoints.len(), moving.len());
    for s in &moving {
        assert_eq!((s["type_mask"].as_u64(), s["frame"].as_u64()), (Some(1479), Some(1)));
        assert_eq!((s["target_system"].as_u64(), s["source"].as_u64()), (Some(1), Some(255)));
        let ours = [s["vx"].as_f64().unwrap(), -s["vy"].as_f64().unwrap(), -s["vz"].as_f64().unwrap()];
        let matched = v_refs.iter().any(|v| (0..3).all(|k| (v[k] - ours[k]).abs() < 1e-4));
        assert!(matched, "setpoint {ours:?} is no logged V_ref");
    }
}
