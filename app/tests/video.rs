//! The video end to end, against software no one here wrote:
//!
//! - node-ar-drone's own video client (`ar-drone` 0.3.3: `TcpVideoStream` and `PaVEParser`)
//!   reads our AR.Drone emulator's front camera: the emulator renders the scene from the
//!   drone's pose with our renderer (off-screen), encodes it with OpenH264 and frames it as the
//!   drone does.
//! - The console flies the emulator (`fly --ardrone 127.0.0.1`) under Xvfb: it decodes every
//!   unit, draws the picture with the overlay, and records `/camera/front`; PyAV (FFmpeg's
//!   decoder, `tests/python/video_log.py`) decodes every logged frame, and the MCAP readers
//!   check the whole log.
//!
//! The emulator is our stand-in for the drone; ffmpeg's own stream is the other peer of our
//! receivers (`link/tests/video_peers.rs`).

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/console.rs"]
mod console;
#[path = "support/python.rs"]
mod python;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use console::console;
use python::python_with_tools;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

/// The emulator on free loopback ports, serving for `seconds`; returns it and its AT, navdata
/// and video ports as it announced them.
fn emulator(seconds: u32) -> (Child, [u16; 3]) {
    let scene = root().join("assets/scenes/ardrone-wall.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["emulate-ardrone", "--at-port", "0", "--navdata-port", "0", "--video-port", "0", "--scene"])
        .arg(&scene)
        .args(["--exit-after", &seconds.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    let ports: Vec<u16> = line
        .split("127.0.0.1:")
        .skip(1)
        .map(|rest| rest.chars().take_while(char::is_ascii_digit).collect::<String>().parse().unwrap())
        .collect();
    assert_eq!(ports.len(), 3, "the emulator's announcement: {line}");
    (child, [ports[0], ports[1], ports[2]])
}

#[test]
fn node_ar_drone_reads_the_emulator_s_video() {
    let node_modules = root().join("tests/node/node_modules/ar-drone");
    assert!(
        node_modules.exists(),
        "no ar-drone: run `bash .ci/test`, or `npm ci --prefix tests/node --ignore-scripts` (Debian: apt-get install nodejs npm)"
    );
    let (emulator, [_, _, video]) = emulator(10);
    let peer = Command::new("node")
        .arg(root().join("tests/node/ardrone_video.mjs"))
        .args([&video.to_string(), "30"])
        .output()
        .unwrap();
    let out = emulator.wait_with_output().unwrap();
    let emulated = String::from_utf8_lossy(&out.stdout);
    assert!(
        peer.status.success(),
        "node-ar-drone: {}\nemulator: {emulated}{}",
        String::from_utf8_lossy(&peer.stderr),
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&peer.stdout).unwrap();
    let frames = report["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 30);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f["signature"], "PaVE");
        assert_eq!(f["codec"], 4, "H.264");
        assert_eq!(f["header_size"], 64);
        assert_eq!(f["coded"], serde_json::json!([640, 368]));
        assert_eq!(f["display"], serde_json::json!([640, 360]));
        assert_eq!(f["payload_bytes"], f["payload_size"]);
        let types: Vec<u64> = f["nal_types"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
        match f["frame_type"].as_u64().unwrap() {
            1 => {
                assert!(types.contains(&5) && types.contains(&7) && types.contains(&8), "an IDR with SPS and PPS: {f}")
            }
            3 => assert!(types.contains(&1) && !types.contains(&5), "a P frame: {f}"),
            other => panic!("frame {i}: type {other}: {f}"),
        }
        if i > 0 {
            let before = &frames[i - 1];
            assert_eq!(f["number"].as_u64().unwrap(), before["number"].as_u64().unwrap() + 1, "consecutive numbers");
            assert!(f["timestamp_ms"].as_u64().unwrap() > before["timestamp_ms"].as_u64().unwrap());
        }
    }
    assert_eq!(frames[0]["frame_type"], 1, "a client's first frame is an IDR");
    println!("node-ar-drone: 30 of 30 frames parsed; emulator: {emulated}");
    assert!(emulated.contains("camera: "), "{emulated}");
}

#[test]
fn the_console_shows_and_records_the_emulated_drone_s_camera_and_pyav_decodes_every_frame() {
    let (mut emulator, [at, navdata, video]) = emulator(60);
    let log = tmp("video-flight.mcap");
    let shot = tmp("video-flight.png");
    std::fs::remove_file(&log).ok();
    let scene = root().join("assets/scenes/ardrone-wall.toml");
    let script = root().join("assets/scripts/forward.toml");
    let out = console()
        .args(["fly", "--ardrone", "127.0.0.1", "--at-port", &at.to_string(), "--navdata-port", &navdata.to_string()])
        .args(["--video-port", &video.to_string(), "--scene"])
        .arg(&scene)
        .arg("--script")
        .arg(&script)
        .args(["--exit-after", "14", "--width", "1280", "--height", "800", "--record"])
        .arg(&log)
        .arg("--screenshot")
        .arg(&shot)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    emulator.kill().ok();
    emulator.wait().unwrap();
    assert!(out.status.success(), "the console failed: {}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v = &report["video"];
    println!("video: {v}");
    let received = v["received"].as_u64().unwrap();
    assert!(received >= 60, "about 15 pictures a second for 14 s: {v}");
    assert_eq!(
        (v["broken"].as_u64(), v["lost"].as_u64(), v["reconnects"].as_u64()),
        (Some(0), Some(0), Some(0)),
        "{v}"
    );
    every_unit_taken_is_counted_once(v);
    assert!(v["decoded"].as_u64().unwrap() * 10 >= received * 9, "nearly every unit decoded: {v}");
    assert!(v["shown_age_ms"]["cycles"].as_u64().unwrap() > 0, "pictures were drawn: {v}");
    assert!(shot.exists());

    let python = python_with_tools();
    let decoded = Command::new(&python).arg(root().join("tests/python/video_log.py")).arg(&log).output().unwrap();
    assert!(decoded.status.success(), "PyAV: {}", String::from_utf8_lossy(&decoded.stderr));
    let pyav: serde_json::Value = serde_json::from_slice(&decoded.stdout).unwrap();
    println!("PyAV: {pyav}");
    let logged = pyav["frames"].as_u64().unwrap();
    // Every unit handed to the recorder is in the log: all those received by the control loop's
    // last cycle (it drains the feed's tap each cycle; the feed receives until the window closes).
    assert_eq!(logged + v["recorder_dropped"].as_u64().unwrap(), v["recorded"].as_u64().unwrap(), "{v}");
    assert!(logged <= received && received - logged <= 30, "{logged} logged of {received} received");
    assert_eq!(pyav["sizes"], serde_json::json!([[640, 360]]), "the SPS crops the coded 368 rows to 360");
    assert!(pyav["keyframes"].as_u64().unwrap() >= received / 20, "an IDR a second: {pyav}");
    let whole = Command::new(&python).arg(root().join("tests/python/read_log.py")).arg(&log).output().unwrap();
    assert!(whole.status.success(), "read_log: {}", String::from_utf8_lossy(&whole.stderr));

    // `render LOG --at T` sets the camera's picture of T into its corner (decoded from the IDR
    // before T); `--no-video` leaves it out, and only the corner differs.
    let render = |extra: &[&str], out: &Path| {
        let done = Command::new(env!("CARGO_BIN_EXE_groundstation"))
            .arg("render")
            .arg(&log)
            .args(["--at", "8", "--width", "960", "--height", "540", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap();
        assert!(done.status.success(), "render: {}", String::from_utf8_lossy(&done.stderr));
        String::from_utf8_lossy(&done.stdout).into_owned()
    };
    let (with, without) = (tmp("video-render.png"), tmp("video-render-plain.png"));
    let said = render(&[], &with);
    // The picture is the last one at or before 8 s: printed to 10 ms, a frame within 5 ms of 8 s
    // reads "8.00", so the test reads the time rather than its digits.
    let shown_s: f64 = said
        .split("with the camera's 640 x 360 picture of ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no picture time in {said:?}"));
    assert!((7.0..=8.0).contains(&shown_s), "the picture of {shown_s} s is not the last one before 8 s: {said}");
    render(&["--no-video"], &without);
    let (a, b) = (image::open(&with).unwrap().to_rgba8(), image::open(&without).unwrap().to_rgba8());
    let differs =
        |x0: u32, x1: u32, y0: u32, y1: u32| (y0..y1).any(|y| (x0..x1).any(|x| a.get_pixel(x, y) != b.get_pixel(x, y)));
    assert!(differs(960 - 320, 960 - 12, 12, 12 + 180), "the corner holds the picture");
    assert!(!differs(0, 960 - 340, 200, 540), "the rest is the same picture");

    // The replay plays the video on the log's timeline, from its first IDR.
    let replayed = console()
        .arg("replay")
        .arg(&log)
        .args(["--exit-after", "5", "--screenshot"])
        .arg(tmp("video-replay.png"))
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    assert!(replayed.status.success(), "replay: {}", String::from_utf8_lossy(&replayed.stderr));
    let report: serde_json::Value = serde_json::from_slice(&replayed.stdout).unwrap();
    let v = &report["video"];
    println!("replay video: {v}");
    assert_eq!(
        (v["broken"].as_u64(), v["skipped"].as_u64(), v["dropped"].as_u64()),
        (Some(0), Some(0), Some(0)),
        "{v}"
    );
    // About 5 s of a 15 Hz stream, minus the window's start.
    assert!(v["decoded"].as_u64().unwrap() >= 30, "{v}");
}

/// A free loopback UDP port (bound and let go: the peer that needs it binds it next).
fn free_udp_port() -> u16 {
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.local_addr().unwrap().port()
}

/// The MAVLink emulator on loopback with its camera sending RTP to `video`, for `seconds`.
fn mavlink_emulator(gcs: u16, video: u16, seconds: u32) -> Child {
    Command::new(env!("CARGO_BIN_EXE_groundstation"))
        .args(["emulate-mavlink", "--autopilot", "px4", "--bind", "127.0.0.1:0", "--gcs", &format!("127.0.0.1:{gcs}")])
        .arg("--scene")
        .arg(root().join("assets/scenes/mavlink-wall.toml"))
        .args(["--video-to", &format!("127.0.0.1:{video}"), "--exit-after", &seconds.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn ffmpeg_decodes_the_mavlink_emulator_s_rtp_stream() {
    let port = free_udp_port();
    let dir = tmp("rtp-from-emulator");
    std::fs::create_dir_all(&dir).unwrap();
    // The session description a ground station is given for such a camera (RFC 6184's
    // packetization mode 1: single NAL units, STAP-A, FU-A).
    let sdp = dir.join("camera.sdp");
    std::fs::write(
        &sdp,
        format!(
            "v=0\no=- 0 0 IN IP4 127.0.0.1\ns=groundstation emulator\nc=IN IP4 127.0.0.1\nt=0 0\n\
             m=video {port} RTP/AVP 96\na=rtpmap:96 H264/90000\na=fmtp:96 packetization-mode=1\n"
        ),
    )
    .unwrap();
    let raw = dir.join("pictures.yuv");
    std::fs::remove_file(&raw).ok();
    let ffmpeg_found = Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success());
    assert!(ffmpeg_found, "this test needs Debian's ffmpeg: sudo apt-get install ffmpeg");
    let receiver = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-protocol_whitelist", "file,udp,rtp", "-i"])
        .arg(&sdp)
        .args(["-frames:v", "30", "-f", "rawvideo", "-pix_fmt", "yuv420p"])
        .arg(&raw)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // ffmpeg binds its port first; the emulator's first IDR is its first picture, and one
    // follows every second.
    std::thread::sleep(std::time::Duration::from_millis(500));
    let emulator = mavlink_emulator(free_udp_port(), port, 12);
    let received = receiver.wait_with_output().unwrap();
    let emulated = emulator.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&emulated.stdout);
    println!("emulator: {text}");
    assert!(received.status.success(), "ffmpeg: {}\nemulator: {text}", String::from_utf8_lossy(&received.stderr));
    let bytes = std::fs::metadata(&raw).unwrap().len();
    assert_eq!(
        bytes,
        30 * 640 * 360 * 3 / 2,
        "30 pictures of 640 x 360 from ffmpeg's own RTP depacketizer and decoder"
    );
    assert!(text.contains("camera: ") && text.contains("video (RTP/H.264) to udp"), "{text}");
}

#[test]
fn the_console_shows_a_mavlink_vehicle_s_rtp_camera() {
    let (gcs, video) = (free_udp_port(), free_udp_port());
    let emulator = mavlink_emulator(gcs, video, 20);
    let out = console()
        .args(["fly", "--mavlink", &format!("udpin:127.0.0.1:{gcs}"), "--video-rtp", &format!("127.0.0.1:{video}")])
        .args(["--video-from", "127.0.0.1", "--no-record", "--exit-after", "10", "--width", "1000", "--height", "700"])
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .expect("run the console (needs xvfb-run: bash .ci/setup installs it)");
    let emulated = emulator.wait_with_output().unwrap();
    println!("emulator: {}", String::from_utf8_lossy(&emulated.stdout));
    assert!(out.status.success(), "the console failed: {}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v = &report["video"];
    println!("video: {v}");
    assert!(v["source"].as_str().unwrap().starts_with("RTP udp://127.0.0.1:"), "{v}");
    let received = v["received"].as_u64().unwrap();
    assert!(received >= 50, "about 15 pictures a second for 10 s: {v}");
    assert_eq!((v["broken"].as_u64(), v["lost"].as_u64()), (Some(0), Some(0)), "{v}");
    // The console joins a stream already running: the units before its first IDR are skipped.
    assert!(v["skipped"].as_u64().unwrap() <= 15, "at most a second of waiting for the IDR: {v}");
    every_unit_taken_is_counted_once(v);
}

/// Each unit the decoder took is decoded, broken, skipped or gave no picture, exactly once; and
/// none is taken that the source did not count (the source keeps sending while the report is
/// read, so a few received units may still be queued, never more than a second's worth).
fn every_unit_taken_is_counted_once(v: &serde_json::Value) {
    let count = |key: &str| v[key].as_u64().unwrap_or_else(|| panic!("no {key} in {v}"));
    assert_eq!(count("decoded") + count("broken") + count("skipped") + count("no_picture"), count("taken"), "{v}");
    assert!(count("taken") <= count("received") && count("received") - count("taken") <= 15, "{v}");
}
