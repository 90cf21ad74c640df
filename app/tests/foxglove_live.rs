//! The live view against clients no one here wrote, over loopback, each run bounded in time:
//!
//! - Python `websockets` (`tests/python/foxglove_live.py`) speaking `foxglove.sdk.v1` to a
//!   headless flight kept to a pace: it subscribes to `/tf`, `/sensor/points`,
//!   `/assist/arrows` and `/cmd/reference`, decodes them with `foxglove-schemas-protobuf` and
//!   JSON, and finds them equal, message for message, to the MCAP log of the same run over the
//!   span it was connected for.
//! - The same client stalled (it stops reading after subscribing): the flight still finishes
//!   on its pace, and the client gets the newest messages, not a backlog without end.
//! - The same client against `replay LOG --foxglove`: playback control over the log's range
//!   (pause, seek to the middle and play at 2x), the states it answers, and `/tf` streaming
//!   from the seek at twice real time.
//! - A console flight (a stick script) with a client that subscribes and never reads, against
//!   the same flight without one: the control loop's period p99 is the same.
//! - Foxglove's own client, node `@foxglove/ws-protocol` over `ws` (`tests/node`), against a
//!   console flight with `--foxglove-teleop`: parameters read, set and refused; the `takeoff`
//!   service; a client-published Twist that moves the simulated vehicle; the gate closing when
//!   the Twists stop; `land`.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/console.rs"]
mod console;
#[path = "support/python.rs"]
mod python;
// The tests here time flights (pace, latency, the loop's period).
#[path = "support/serial.rs"]
mod serial;

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use serial::one_at_a_time;

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

fn script() -> String {
    format!("{}/../tests/python/foxglove_live.py", env!("CARGO_MANIFEST_DIR"))
}

/// Starts a headless flight of `scene` with the live view on a free loopback port; returns it
/// and the URL it announced.
fn paced_flight(scene: &str, speed: &str, log: &Path) -> (Child, String) {
    let scene = format!("{}/../assets/scenes/{scene}.toml", env!("CARGO_MANIFEST_DIR"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["sim", &scene, "--headless", "--json", "--foxglove", "127.0.0.1:0", "--speed", speed])
        .arg("--record")
        .arg(log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let url = announced_url(&mut child);
    (child, url)
}

/// Waits for a flight (headless or console) and returns the JSON report it printed.
fn finish(child: Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "the flight failed");
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_python_websockets_client_sees_the_logged_messages_live() {
    let _serial = one_at_a_time();
    let python = python::python_with_tools();
    let (log, got) = (tmp("live.mcap"), tmp("live.json"));
    // wall-ahead: 20 s of vehicle time, flown at 2x real time.
    let (flight, url) = paced_flight("wall-ahead", "2", &log);
    let client = Command::new(&python).args([&script(), "connect", &url]).arg(&got).output().unwrap();
    let report = finish(flight);
    assert!(client.status.success(), "{}", String::from_utf8_lossy(&client.stderr));
    let paced_from = report["paced_from_unix_s"].as_f64().unwrap();
    let check = Command::new(&python)
        .args([&script(), "check"])
        .arg(&got)
        .arg(&log)
        .args(["--paced-from", &paced_from.to_string(), "--speed", "2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&check.stderr));
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    eprintln!("{summary}");
    // The client connected within the first seconds of a 10 s run: most of it arrived.
    let arrived = |t: &str| summary["topics"][t]["arrived"].as_u64().unwrap();
    assert!(arrived("/tf") > 1500, "{summary}");
    assert!(arrived("/sensor/points") > 300, "{summary}");
    assert_eq!(arrived("/tf"), arrived("/assist/arrows"), "{summary}");
    assert_eq!(arrived("/tf"), arrived("/cmd/reference"), "{summary}");
    let p99 = summary["tf_latency_ms"]["p99"].as_f64().unwrap();
    assert!(p99 < 100.0, "a cycle's /tf took {p99} ms (p99) to reach the client: {summary}");
}

#[test]
fn a_stalled_client_loses_messages_and_the_flight_keeps_its_pace() {
    let _serial = one_at_a_time();
    let python = python::python_with_tools();
    let (log, got) = (tmp("stalled.mcap"), tmp("stalled.json"));
    let (flight, url) = paced_flight("wall-ahead", "2", &log);
    let client =
        Command::new(&python).args([&script(), "connect", &url]).arg(&got).args(["--stall", "3"]).output().unwrap();
    let report = finish(flight);
    assert!(client.status.success(), "{}", String::from_utf8_lossy(&client.stderr));
    // 20 s of vehicle time at 2x: about 10 s of wall time, stall or no stall.
    let factor = report["realtime_factor"].as_f64().unwrap();
    assert!((1.9..=2.05).contains(&factor), "the flight lost its pace: {factor}x");
    let got: serde_json::Value = serde_json::from_slice(&std::fs::read(&got).unwrap()).unwrap();
    let tf = got["received"]["/tf"].as_array().unwrap();
    let times: Vec<u64> = tf.iter().map(|m| m[0].as_u64().unwrap()).collect();
    // 3 s stalled at 2x is 6 s of vehicle time, 600 cycles: the server's bounded queue kept
    // only the newest 256 messages (about half a second), so the client saw a gap, then
    // caught up to the end.
    let gap_ns = times.windows(2).map(|w| w[1] - w[0]).max().unwrap();
    assert!(gap_ns > 2_000_000_000, "no gap: the server queued everything ({} messages)", times.len());
    assert!(*times.last().unwrap() > 19_000_000_000, "the client never caught up: last {}", times.last().unwrap());
}

/// Reads `child`'s stderr until the live view's announcement; returns the URL, and keeps
/// draining the rest on a thread.
fn announced_url(child: &mut Child) -> String {
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let url = loop {
        line.clear();
        assert!(stderr.read_line(&mut line).unwrap() > 0, "the console ended before announcing the live view");
        if let Some(rest) = line.strip_prefix("live view: ") {
            break rest.split_whitespace().next().unwrap().to_owned();
        }
    };
    std::thread::spawn(move || {
        let mut rest = String::new();
        stderr.read_to_string(&mut rest).ok();
    });
    url
}

#[test]
fn foxglove_ws_protocol_sets_parameters_and_flies_the_simulator_by_teleop() {
    let _serial = one_at_a_time();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let node_modules = root.join("tests/node/node_modules/@foxglove/ws-protocol");
    assert!(
        node_modules.exists(),
        "no @foxglove/ws-protocol: run `bash .ci/test`, or `npm ci --prefix tests/node --ignore-scripts` (Debian: apt-get install nodejs npm)"
    );
    let scene = root.join("assets/scenes/wall-ahead.toml");
    let mut flight = console::console()
        .arg("fly")
        .arg("--sim")
        .arg(&scene)
        .args(["--foxglove", "127.0.0.1:0", "--foxglove-teleop", "--no-record", "--exit-after", "40"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let url = announced_url(&mut flight);
    let peer = Command::new("node").arg(root.join("tests/node/foxglove_client.mjs")).arg(&url).output().unwrap();
    let stdout = String::from_utf8_lossy(&peer.stdout);
    let out = flight.wait_with_output().unwrap();
    assert!(peer.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&peer.stderr));
    assert!(out.status.success(), "the console failed");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    eprintln!("{summary}");
    assert_eq!(summary["flew_by_teleop"], true);
    assert!(summary["moved_m"].as_f64().unwrap() > 1.0, "{summary}");
    assert!(summary["held_after_ms"].as_f64().unwrap() < 1000.0, "{summary}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["collided"], false, "{report}");
}

#[test]
fn a_client_drives_the_replay_with_playback_control() {
    let _serial = one_at_a_time();
    let python = python::python_with_tools();
    let log = tmp("playback.mcap");
    let scene = format!("{}/../assets/scenes/wall-ahead.toml", env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["sim", &scene, "--headless", "--record"])
        .arg(&log)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut replay = console::console()
        .arg("replay")
        .arg(&log)
        .args(["--foxglove", "127.0.0.1:0", "--exit-after", "25"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let url = announced_url(&mut replay);
    let peer = Command::new(&python).args([&script(), "playback", &url]).output().unwrap();
    let stdout = String::from_utf8_lossy(&peer.stdout);
    let done = replay.wait_with_output().unwrap();
    assert!(peer.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&peer.stderr));
    assert!(done.status.success(), "the replay failed");
    let summary: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    eprintln!("{summary}");
    // wall-ahead's log spans 0 to 19.99 s of vehicle time.
    assert_eq!(summary["range_ns"][1], 19_990_000_000u64, "{summary}");
}

/// Flies the playground tour in the console for 15 s with the live view; returns its exit
/// report. With `stalled`, a client subscribes to everything and never reads. The client is
/// started before the flight and handed the address on its standard input, so its start-up
/// (Python and its imports, about a second of a core) is not flown beside.
fn scripted_console(python: &Path, stalled: bool) -> serde_json::Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut client = stalled.then(|| {
        let topics = ["/tf", "/sensor/points", "/assist/arrows", "/cmd/reference", "/assist/shells", "/map/occupied"];
        let mut c = Command::new(python);
        c.args([&script(), "connect", "-"]).arg(tmp("never-reads.json")).args(["--stall", "60", "--timeout", "90"]);
        for t in topics {
            c.args(["--topic", t]);
        }
        c.stdin(Stdio::piped()).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap()
    });
    let mut flight = console::console()
        .args(["fly", "--sim", "--script"])
        .arg(root.join("assets/scripts/playground-tour.toml"))
        .args(["--foxglove", "127.0.0.1:0", "--no-record", "--exit-after", "15"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let url = announced_url(&mut flight);
    if let Some(c) = client.as_mut() {
        let mut stdin = c.stdin.take().unwrap();
        writeln!(stdin, "{url}").unwrap();
    }
    let report = finish(flight);
    if let Some(mut c) = client {
        c.kill().ok();
        c.wait().unwrap();
    }
    report
}

#[test]
fn a_client_that_never_reads_leaves_the_control_loop_its_period() {
    let _serial = one_at_a_time();
    let python = python::python_with_tools();
    let p99 = |r: &serde_json::Value| r["period"]["p99_ms"].as_f64().unwrap();
    // The period is this machine's scheduling as much as the console's: a pair flown while
    // something else held a core (seen once in CI: 10.4 ms alone) says nothing. Up to three
    // pairs are flown, alone then watched; a stalled client that costs the loop its period
    // fails all three.
    let mut pairs = Vec::new();
    for _ in 0..3 {
        let alone = scripted_console(&python, false);
        let watched = scripted_console(&python, true);
        assert!(watched["period"]["cycles"].as_u64().unwrap() > 1000, "{watched}");
        eprintln!("period p99: {:.3} ms alone, {:.3} ms with a client that never reads", p99(&alone), p99(&watched));
        let kept = p99(&watched) <= p99(&alone) + 1.0;
        pairs.push((alone, watched));
        if kept {
            return;
        }
    }
    let flown: Vec<String> = pairs.iter().map(|(a, w)| format!("alone {a}\nwatched {w}")).collect();
    panic!(
        "a client that never reads cost the loop more than 1 ms of its period p99 in every pair:\n{}",
        flown.join("\n")
    );
}
