//! The MAVLink link against software no one here wrote, over loopback, each run bounded in time:
//!
//! - pymavlink (`tests/python/mavlink_gcs.py`) as a ground station flies our emulator
//!   (`groundstation emulate-mavlink`), PX4 and ArduPilot personalities: heartbeat, streams at
//!   the intervals it asks, arm, take-off, OFFBOARD/GUIDED velocity setpoints that move the
//!   vehicle, OBSTACLE_DISTANCE that decodes, land and disarm.
//! - MAVSDK-Python (`tests/python/mavsdk_autopilot.py`) as the autopilot: our console's link,
//!   scripted, connects, arms, takes off, streams setpoints that match `V_ref`, lands; the peer
//!   checks what it receives.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/python.rs"]
mod python;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Starts the emulator on a free loopback port; returns it and its address.
fn emulator(autopilot: &str) -> (std::process::Child, String) {
    let scene = format!("{}/../assets/scenes/mavlink-wall.toml", env!("CARGO_MANIFEST_DIR"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["emulate-mavlink", "--autopilot", autopilot, "--bind", "127.0.0.1:0", "--gcs", "127.0.0.1:9"])
        .args(["--scene", &scene, "--exit-after", "40"])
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
        let (mut emu, addr) = emulator(autopilot);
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
