//! The `groundstation` binary: exit status and output of `sim --headless`.

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::process::Command;

fn groundstation() -> Command {
    Command::new(env!("CARGO_BIN_EXE_groundstation"))
}

fn scene(name: &str) -> String {
    format!("{}/../assets/scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn headless_json_prints_the_report_with_every_spec_key() {
    let out = groundstation().args(["sim", &scene("wall-ahead"), "--headless", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    for key in [
        "scene",
        "duration_s",
        "collided",
        "first_collision_s",
        "min_clearance_m",
        "inner_intrusions",
        "final_position",
        "path_length_m",
        "mean_command_speed_mps",
        "mean_tracking_error_mps",
        "max_speed_mps",
        "assist_mean_us",
        "assist_p99_us",
        "points_per_step",
    ] {
        assert!(report.get(key).is_some(), "missing `{key}` in {report}");
    }
    assert_eq!(report["scene"], "wall-ahead");
    assert_eq!(report["collided"], false);
}

#[test]
fn overrides_change_the_run_and_a_collision_still_exits_zero() {
    let out = groundstation()
        .args(["sim", &scene("wall-ahead"), "--headless", "--json", "--assist", "off"])
        .output()
        .unwrap();
    assert!(out.status.success(), "a run that collides still finished");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["collided"], true);
    assert_eq!(report["assist"], false);
    let out = groundstation()
        .args(["sim", &scene("corner"), "--headless", "--json", "--directions", "motion", "--combine", "sum"])
        .output()
        .unwrap();
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["directions"], "motion");
    assert_eq!(report["combine"], "sum");
}

#[test]
fn bad_scenes_exit_non_zero_naming_file_key_and_reason() {
    let dir = std::env::temp_dir().join(format!("gs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = "name = \"x\"\nduration_s = 1.0\n[[obstacle]]\nshape = \"box\"\ncenter = [1.0, 0.0, 1.0]\nsize = [1.0, 2.0, 1.0]\n";
    let cases = [
        ("missing-key", good.replace("name = \"x\"\n", ""), vec!["missing field `name`"]),
        ("unknown-key", good.replace("size =", "colour = 3\nsize ="), vec!["unknown field `colour`"]),
        (
            "negative-radius",
            good.replace("size = [1.0, 2.0, 1.0]", "size = [1.0, -2.0, 1.0]"),
            vec!["obstacle[0].size[1]", "above 0"],
        ),
        (
            "nan",
            good.replace("center = [1.0, 0.0, 1.0]", "center = [1.0, nan, 1.0]"),
            vec!["obstacle[0].center[1]", "finite"],
        ),
    ];
    for (name, text, needles) in cases {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = groundstation().args(["sim", path.to_str().unwrap(), "--headless", "--json"]).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{name}");
        assert!(out.stdout.is_empty(), "{name}: no report for a scene that could not run");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(&format!("{name}.toml")), "{name}: names the file: {stderr}");
        for n in needles {
            assert!(stderr.contains(n), "{name}: `{n}` missing from {stderr}");
        }
    }
    let out = groundstation().args(["sim", "/nonexistent.toml", "--headless"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let out = groundstation().args(["sim", "--bogus"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "bad arguments");
}

#[test]
fn trace_writes_one_row_per_control_cycle() {
    let path = std::env::temp_dir().join(format!("gs-trace-{}.csv", std::process::id()));
    let out = groundstation()
        .args(["sim", &scene("wall-ahead"), "--headless", "--trace", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().count(), 1 + 2000, "header plus 20 s at 100 Hz");
    assert!(String::from_utf8_lossy(&out.stdout).contains("collided        no"));
}

#[test]
fn render_writes_a_png_of_the_requested_size() {
    let path = std::env::temp_dir().join(format!("gs-render-{}.png", std::process::id()));
    let out = groundstation()
        .args([
            "render",
            &scene("corner"),
            "--at",
            "2",
            "--out",
            path.to_str().unwrap(),
            "--width",
            "96",
            "--height",
            "64",
            "--camera",
            "top",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // IHDR: width and height, big-endian, at bytes 16..24.
    assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 96);
    assert_eq!(u32::from_be_bytes(bytes[20..24].try_into().unwrap()), 64);
    let bad = groundstation()
        .args(["render", &scene("corner"), "--at=-1", "--out", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2), "a bad argument");
}

#[test]
fn map_writes_an_octomap_file_we_and_octomap_can_read() {
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("wall-ahead.bt");
    let run = groundstation().args(["map", &scene("wall-ahead"), "--out", out.to_str().unwrap()]).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.starts_with(b"# Octomap OcTree binary file\n"));
    let map = assist::octree::OccupancyOctree::from_bt(&bytes).unwrap();
    // The wall ahead (face at x = 7.9) is in the map, the air before it is free.
    assert_eq!(map.is_occupied([7.95, 0.05, 1.55]), Some(true));
    assert_eq!(map.is_occupied([4.0, 0.0, 1.5]), Some(false));
    let bad = groundstation().args(["map", &scene("wall-ahead"), "--out", "/tmp/x.png"]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains(".bt or .ot"));
}

#[test]
fn the_emulator_binds_loopback_answers_a_handshake_and_stops() {
    let mut child = groundstation()
        .args(["emulate-ardrone", "--at-port", "0", "--navdata-port", "0", "--exit-after", "1.5", "--no-video"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut line).unwrap();
    let navdata: std::net::SocketAddr = line.trim().rsplit(' ').next().unwrap().parse().unwrap();
    assert!(navdata.ip().is_loopback(), "{line}");
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.set_read_timeout(Some(std::time::Duration::from_secs(1))).unwrap();
    socket.send_to(&[1, 0, 0, 0], navdata).unwrap();
    let mut buf = [0u8; 4096];
    let (n, _) = socket.recv_from(&mut buf).unwrap();
    let packet = link::ardrone::navdata::decode(&buf[..n]).unwrap();
    assert!(packet.has(link::ardrone::navdata::state::BOOTSTRAP));
    assert!(child.wait().unwrap().success());
}

#[test]
fn vehicle_and_fault_arguments_are_checked_before_anything_starts() {
    for (args, why) in [
        (&["fly"][..], "say which vehicle: --sim [SCENE], --ardrone [ADDR] or --mavlink [CONNECTION]"),
        (&["fly", "--mavlink", "--command", "angle"], "--command angle is for the AR.Drone"),
        (&["fly", "--mavlink", "udp:127.0.0.1"], "--mavlink"),
        (&["fly", "--mavlink", "--signing-key", "/nonexistent/key"], "cannot read the key file"),
        (&["fly", "--sim", "--target", "1"], "--target, --tlog, --generic-as and --signing-key go with --mavlink"),
        (&["fly", "--mavlink", "--target", "0"], "is not a system id"),
        (&["fly", "--sim", "--mavlink"], "cannot be used with"),
        (&["emulate-mavlink", "--blackout-at", "3", "--exit-after", "0.1"], "--blackout-for"),
        (&["fly", "--ardrone", "127.0.0.1", "--land-after", "0.1"], "must be more than the 0.3 s hover deadline"),
        (&["fly", "--sim", "--ardrone"], "cannot be used with"),
        (&["fly", "--sim", "--pose-port", "9000"], "--scene and --pose-port go with --ardrone"),
        (&["replay", "x.mcap", "--screenshot", "x.png"], "--exit-after"),
        (&["emulate-ardrone", "--loss", "1.5", "--exit-after", "0.1"], "a probability must lie in [0, 1], got 1.5"),
        (&["emulate-ardrone", "--jitter-ms=-3", "--exit-after", "0.1"], "'--jitter-ms <MS>'"),
    ] {
        let out = groundstation().args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(why), "{args:?}: {stderr}");
    }
}

#[test]
fn every_bad_argument_exits_2_naming_its_flag() {
    let png = std::env::temp_dir().join("gs-bad.png");
    let png = png.to_str().unwrap();
    let wall = scene("wall-ahead");
    for (args, flag) in [
        (vec!["render", &wall, "--at=-1", "--out", png], "--at"),
        (vec!["render", &wall, "--width", "0", "--out", png], "--width"),
        (vec!["map", &wall, "--out", "/tmp/x.bt", "--resolution", "0"], "--resolution"),
        (vec!["map", &wall, "--out", "/tmp/x.png"], "--out"),
        (vec!["bench", "safety", "--flights", "0"], "--flights"),
        (vec!["bench", "safety", "--flight", "3", "--shard", "1/2", "--out", "/tmp/x.json"], "--flight"),
        (vec!["bench", "safety", "--export", "/tmp/x", "--shard", "1/2", "--out", "/tmp/x.json"], "--export"),
        (vec!["bench", "safety", "--flight", "three"], "--flight"),
        (vec!["emulate-ardrone", "--loss", "1.5"], "--loss"),
        (vec!["fly", "--sim", "--exit-after", "0"], "--exit-after"),
        (vec!["fly"], "--sim"),
        (vec!["replay", "x.mcap", "--what-if", "nothing"], "--what-if"),
    ] {
        let out = groundstation().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(flag), "{args:?} does not name {flag}: {stderr}");
    }
}

#[test]
fn the_safety_benchmark_flies_the_flights_it_is_named_and_exports_them() {
    // A run's flight is the same whatever the run's length: flights 3 and 5 of seed 1, once
    // each however often named, their scenes written for `sim`.
    let dir = std::env::temp_dir().join(format!("gs-flight-{}", std::process::id()));
    let summary = std::env::temp_dir().join(format!("gs-flight-{}.json", std::process::id()));
    let out = groundstation()
        .args(["bench", "safety", "--seed", "1", "--flight", "5,3,5", "--modes", "none", "--sensors", "ring-72"])
        .args(["--jobs", "1", "--out"])
        .arg(&summary)
        .arg("--export")
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("2 flights per mode, seed 1"), "{stdout}");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(json[0]["flights"], 2);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with("-ring-72.toml"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 2, "{names:?}");
    assert!(names[0].starts_with("bench-1-3-") && names[1].starts_with("bench-1-5-"), "{names:?}");
    // The exported scene flies as the benchmark flew it.
    let exported =
        groundstation().arg("sim").arg(dir.join(&names[0])).args(["--mode", "none", "--json"]).output().unwrap();
    assert!(exported.status.success(), "{}", String::from_utf8_lossy(&exported.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_file(&summary).unwrap();
}

#[test]
fn a_log_of_the_old_format_is_refused_by_name() {
    // A version-1 log as groundstation wrote it before the typed records: schemaless JSON
    // channels without a format version, the phase as display text.
    let path = std::env::temp_dir().join(format!("gs-old-{}.mcap", std::process::id()));
    let mut w =
        mcap::WriteOptions::new().create(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    let channel = w.add_channel(0, "/cmd/reference", "json", &Default::default()).unwrap();
    let header = mcap::records::MessageHeader { channel_id: channel, sequence: 1, log_time: 0, publish_time: 0 };
    w.write_to_known_channel(&header, br#"{"phase":"EMERGENCY STOP"}"#).unwrap();
    w.finish().unwrap();
    drop(w);
    for args in [vec!["log", "info"], vec!["replay", "--json"]] {
        let out = groundstation().args(&args).arg(&path).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains("log format 1") && stderr.contains("reads format 2"), "{args:?}: {stderr}");
    }
}
