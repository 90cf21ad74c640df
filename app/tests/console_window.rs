//! The real console window under a virtual X server: `fly --sim --script --exit-after
//! --screenshot` must exit 0, save a picture that is not blank, and have moved the vehicle.
//! Uses `$DISPLAY` when there is one, else `xvfb-run` (installed by `.ci/setup`).

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::process::Command;

#[path = "support/console.rs"]
mod console;
#[path = "support/python.rs"]
mod python;

use console::console;

fn asset(path: &str) -> String {
    format!("{}/../assets/{path}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_console_flies_a_script_and_saves_its_last_frame() {
    // Kept under the target folder, so a CI run leaves the picture where it can be found.
    let shot = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-playground-tour.png");
    let log = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-playground-tour.mcap");
    let args = [
        "fly",
        "--sim",
        &asset("scenes/playground.toml"),
        "--script",
        &asset("scripts/playground-tour.toml"),
        "--exit-after",
        "8",
        "--screenshot",
        shot.to_str().unwrap(),
        "--width",
        "1200",
        "--height",
        "800",
        "--record",
        log.to_str().unwrap(),
    ];
    let out = console().args(args).output().expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {stderr}"));
    assert!(report["frames"].as_u64().unwrap() > 5, "{report}");
    assert!(report["moved_m"].as_f64().unwrap() > 1.0, "the vehicle moved: {report}");
    assert!(report["period"]["p50_ms"].as_f64().unwrap() < 11.0, "{report}");

    let image = image::open(&shot).unwrap().to_rgba8();
    assert_eq!(image.dimensions(), (1200, 800));
    // Not blank: many distinct colours and no single colour over 60 % of the picture.
    let mut counts = std::collections::HashMap::new();
    for p in image.pixels() {
        *counts.entry(p.0).or_insert(0usize) += 1;
    }
    let total = (image.width() * image.height()) as usize;
    let most = counts.values().copied().max().unwrap();
    assert!(counts.len() > 200, "{} colours", counts.len());
    assert!(most * 10 < total * 6, "one colour covers {most} of {total} pixels");
    println!("screenshot: {} ({report})", shot.display());

    // The flight was recorded, and the replay console opens on the log.
    assert_eq!(report["log"].as_str(), log.to_str(), "{report}");
    assert_eq!(report["dropped_clouds"].as_u64(), Some(0), "{report}");
    let flight = app::Log::open(&log).unwrap();
    assert!(flight.cycles.len() > 500, "{} cycles", flight.cycles.len());
    assert!(flight.cycles.iter().any(|c| c.reference.phase == app::Phase::Flying));
    let replay_shot = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-replay.png");
    let out = console()
        .args(["replay", log.to_str().unwrap(), "--what-if", "safety_distance_m=0.5", "--exit-after", "5"])
        .args(["--screenshot", replay_shot.to_str().unwrap(), "--width", "1000", "--height", "700"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "replay exit {:?}: {stderr}", out.status);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {stderr}"));
    assert!(report["frames"].as_u64().unwrap() > 5, "{report}");
    let image = image::open(&replay_shot).unwrap().to_rgba8();
    let colours: std::collections::HashSet<[u8; 4]> = image.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 200, "the replay drew something: {} colours", colours.len());
}

/// The console binary, under `xvfb-run` unless there is a display.

#[test]
fn fly_sim_opens_the_built_in_scene_from_anywhere_and_reports_collisions() {
    // Outside the repository: no assets/ beside the working directory.
    let dir = std::env::temp_dir().join(format!("gs-elsewhere-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = console()
        .current_dir(&dir)
        .args(["fly", "--sim", "--exit-after", "3", "--no-record", "--width", "640", "--height", "480"])
        .output()
        .expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {stderr}"));
    assert!(report["frames"].as_u64().unwrap() > 1, "{report}");
    assert_eq!(report["collided"], false, "the simulator's truth is in the report: {report}");
    assert!(report["first_collision_s"].is_null(), "{report}");
    assert!(report["min_clearance_m"].as_f64().is_some(), "{report}");

    // narrow-fov-side-wall with its own script and the memory off: the vehicle crashes into the
    // wall (the console's default), stops there instead of passing through, and says so.
    let scene = asset("scenes/narrow-fov-side-wall.toml");
    let nomap = dir.join("nomap.toml");
    std::fs::write(
        &nomap,
        std::fs::read_to_string(&scene).unwrap().replace("[assist]", "[assist]\nhazard_memory = false"),
    )
    .unwrap();
    let log = dir.join("crash.mcap");
    let shot = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-crash.png");
    let text = std::fs::read_to_string(&scene).unwrap();
    let operator = text.find("[[operator]]").unwrap();
    let end = text.find("[[obstacle]]").unwrap();
    let script = dir.join("script.toml");
    std::fs::write(&script, &text[operator..end]).unwrap();
    let out = console()
        .current_dir(&dir)
        .args(["fly", "--sim", nomap.to_str().unwrap(), "--script", script.to_str().unwrap()])
        .args(["--exit-after", "13", "--record", log.to_str().unwrap(), "--width", "900", "--height", "600"])
        .args(["--screenshot", shot.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {stderr}"));
    eprintln!("narrow-fov-side-wall, map off, in the console: {report}");
    assert_eq!(report["collided"], true, "{report}");
    assert!(report["first_collision_s"].as_f64().is_some(), "{report}");
    assert!(report["min_clearance_m"].as_f64().unwrap() < 0.0, "{report}");
    let final_y = report["final_m"][1].as_f64().unwrap();
    assert!(final_y > -1.6, "stopped at the wall (face at y = -1.5), not through it: {final_y}");
    // The log says what the simulator knew.
    let info = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["log", "info", log.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("collided       yes"), "{text}");
    assert!(text.contains("(to an obstacle, true, from the simulator)"), "{text}");
    assert!(report["min_obstacle_clearance_m"].as_f64().unwrap() < 0.0, "{report}");
}

#[test]
fn the_console_s_memory_stays_flat_after_its_warm_up() {
    // Four minutes of the playground tour, again and again, recorded; memory every 10 s. The
    // first three are warm-up: the maps fill with what the tour sees (the 30-minute soak levels
    // off there too); the fourth must be flat.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("console-memory");
    std::fs::create_dir_all(&dir).unwrap();
    let tour = std::fs::read_to_string(asset("scripts/playground-tour.toml")).unwrap();
    let entries: Vec<&str> = tour.split("\n[[operator]]\n").skip(1).collect();
    let mut script = String::new();
    for k in 0..18 {
        for e in &entries {
            let mut lines = e.trim().lines();
            let t: f64 = lines.next().unwrap().trim_start_matches("t = ").parse().unwrap();
            script +=
                &format!("[[operator]]\nt = {}\n{}\n\n", t + 15.0 * f64::from(k), lines.collect::<Vec<_>>().join("\n"));
        }
    }
    let script_path = dir.join("tour.toml");
    std::fs::write(&script_path, script).unwrap();
    let stats = dir.join("stats.jsonl");
    let log = dir.join("flight.mcap");
    let out = console()
        .args(["fly", "--sim", "--script", script_path.to_str().unwrap(), "--exit-after", "245"])
        .args(["--record", log.to_str().unwrap(), "--stats", stats.to_str().unwrap(), "--stats-every", "10"])
        .args(["--width", "1000", "--height", "700"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    let lines: Vec<serde_json::Value> =
        std::fs::read_to_string(&stats).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let rss = |l: &serde_json::Value| l["rss_mb"].as_f64().unwrap();
    let warm: Vec<&serde_json::Value> = lines.iter().filter(|l| l["t_s"].as_f64().unwrap() >= 180.0).collect();
    assert!(warm.len() >= 5, "{} lines after the warm-up", warm.len());
    eprintln!("resident memory: {:?}", lines.iter().map(rss).map(|m| format!("{m:.0}")).collect::<Vec<_>>());
    // Growth is the floor rising: the least of the fourth minute's second half against the
    // least of its first. Resident memory also swings for a moment and back (one CI run swung
    // between 225 and 259 MB every 30 s or so, the floor staying at 225), which is not growth.
    // The leak this guards against grew 170 MB a minute; over 30 minutes the soak moved within
    // 26 MB after its warm-up.
    let (early, late) = warm.split_at(warm.len() / 2);
    let floor = |part: &[&serde_json::Value]| part.iter().map(|l| rss(l)).fold(f64::MAX, f64::min);
    let growth = floor(late) - floor(early);
    assert!(growth < 24.0, "the floor grew {growth:.1} MB in the fourth minute: {lines:?}");
    // And no swing so large that a pilot's machine would notice.
    let (low, high) = (floor(&warm), warm.iter().map(|l| rss(l)).fold(f64::MIN, f64::max));
    assert!(high - low < 64.0, "swung {:.1} MB in the fourth minute: {lines:?}", high - low);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["path_m"].as_f64().unwrap() > 20.0, "the tour flew: {report}");
}

#[test]
fn a_still_picture_is_redrawn_a_few_times_a_second_not_as_fast_as_the_renderer_can() {
    // Landed, nothing moving, a scan a second: the picture changes about once a second.
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let scene = dir.join("still.toml");
    std::fs::write(
        &scene,
        "name = \"still\"\n[sensor]\nhorizontal_rays = 36\nvertical_rays = 9\nrate_hz = 1.0\n\n\
         [[obstacle]]\nshape = \"box\"\ncenter = [3.0, 0.0, 1.0]\nsize = [0.2, 4.0, 2.0]\n",
    )
    .unwrap();
    let out = console()
        .args(["fly", "--sim", scene.to_str().unwrap(), "--exit-after", "8", "--no-record"])
        .args(["--width", "320", "--height", "240"])
        .output()
        .expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    assert!(out.status.success(), "exit {:?}: {}", out.status, String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (frames, fps) = (report["frames"].as_u64().unwrap(), report["fps"].as_f64().unwrap());
    // The idle rate (2 per second) plus one per scan, and a few while the window opens.
    assert!(fps < 5.0, "{frames} frames, {fps:.1} per second");
    assert!(frames >= 8, "still drawn while idle: {frames} frames");
}

/// The console flies our PX4 emulator over loopback with no scene of its own: the wall 4 m
/// ahead reaches the assist only as the vehicle's OBSTACLE_DISTANCE, and full stick forward stops
/// short of it. The flight's log keeps the vehicle's reports, and the `.tlog` beside it opens
/// in pymavlink.
#[test]
fn the_console_flies_a_mavlink_vehicle_to_a_wall_it_sees_only_through_obstacle_distance() {
    use std::io::{BufRead, BufReader};
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let (log, tlog) = (dir.join("console-mavlink-wall.mcap"), dir.join("console-mavlink-wall.tlog"));
    let listen = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = listen.local_addr().unwrap().port();
    drop(listen);
    let mut emulator = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["emulate-mavlink", "--autopilot", "px4", "--bind", "127.0.0.1:0"])
        .args(["--gcs", &format!("127.0.0.1:{port}"), "--scene", &asset("scenes/mavlink-wall.toml")])
        .args(["--exit-after", "32"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let emulator_out = emulator.stdout.take().unwrap();
    let out = console()
        .args(["fly", "--mavlink", &format!("udpin:127.0.0.1:{port}"), "--script", &asset("scripts/forward.toml")])
        .args(["--exit-after", "26", "--width", "800", "--height", "600", "--record", log.to_str().unwrap()])
        .args(["--tlog", tlog.to_str().unwrap()])
        .output()
        .expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "exit {:?}: {stderr}", out.status);
    let lines: Vec<String> = BufReader::new(emulator_out).lines().map_while(Result::ok).collect();
    emulator.wait().unwrap();
    let text = lines.join("\n");
    assert!(!text.contains("collided"), "{text}");
    let closest: f64 = text
        .lines()
        .find_map(|l| l.strip_prefix("closest approach to an obstacle: "))
        .and_then(|l| l.trim_end_matches(" m").parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(closest > 0.05, "stopped short of the wall: {closest} m");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {stderr}"));
    let x = report["final_m"][0].as_f64().unwrap();
    assert!(x > 2.5, "it flew towards the wall: {report}");

    let flight = app::Log::open(&log).unwrap();
    let modes: Vec<&str> = flight.vehicle.iter().map(|(_, v)| v.report.mode.as_str()).collect();
    assert!(modes.contains(&"OFFBOARD"), "{modes:?}");
    let bins = flight.vehicle.last().map_or(0, |(_, v)| v.report.sectors.len());
    assert_eq!(bins, 72, "the obstacle bins are in the log");

    let python = python::python_with_tools();
    let read = "import sys; from pymavlink import mavutil\n\
                m = mavutil.mavlink_connection(sys.argv[1])\n\
                n = {}\n\
                while True:\n    msg = m.recv_match()\n    if msg is None: break\n    n[msg.get_type()] = n.get(msg.get_type(), 0) + 1\n\
                print(n.get('HEARTBEAT', 0), n.get('SET_POSITION_TARGET_LOCAL_NED', 0), n.get('OBSTACLE_DISTANCE', 0))";
    let counted = Command::new(&python).args(["-c", read]).arg(&tlog).output().unwrap();
    assert!(counted.status.success(), "{}", String::from_utf8_lossy(&counted.stderr));
    let counts: Vec<u64> =
        String::from_utf8_lossy(&counted.stdout).split_whitespace().filter_map(|n| n.parse().ok()).collect();
    assert!(counts.len() == 3 && counts.iter().all(|&n| n > 20), "pymavlink read the .tlog: {counts:?}");
}
