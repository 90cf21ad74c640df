//! Flight logs end to end: a headless flight recorded, read back with every topic and the
//! right counts, its assist re-run (what-if) to the same reference and to a different one,
//! `log info` and `render LOG`, a log cut at random offsets, a file that is not MCAP, and the
//! log decoded by the Python `mcap` readers (when `.ci/test` has set them up).

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

#[path = "support/python.rs"]
mod python;

use std::path::{Path, PathBuf};
use std::process::Command;

use app::topics;
use app::Log;
use rand::{Rng, SeedableRng};

fn groundstation() -> Command {
    Command::new(env!("CARGO_BIN_EXE_groundstation"))
}

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(name)
}

/// Records `scene` headless once per test binary run, at `name`.
fn record(scene: &str, name: &str) -> PathBuf {
    let path = tmp(name);
    let scene = format!("{}/../assets/scenes/{scene}.toml", env!("CARGO_MANIFEST_DIR"));
    let out = groundstation().args(["sim", &scene, "--headless", "--record", path.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    path
}

#[test]
fn a_recorded_flight_reads_back_with_every_topic_and_count() {
    // wall-ahead: 20 s at 100 Hz, the sensor at 20 Hz.
    let path = record("wall-ahead", "roundtrip.mcap");
    let log = Log::open(&path).unwrap();
    assert!(log.lost.is_none(), "{:?}", log.lost);
    assert!(log.indexed());
    let count = |t: &str| log.counts.get(t).copied().unwrap_or(0);
    for topic in topics::ALL {
        assert!(count(topic) > 0, "{topic} missing: {:?}", log.counts);
    }
    for per_cycle in [topics::TF, topics::POSE, topics::INPUT, topics::REFERENCE, topics::ARROWS, topics::RANGES] {
        assert_eq!(count(per_cycle), 2000, "{per_cycle}");
    }
    assert_eq!(log.cycles.len(), 2000);
    assert_eq!(count(topics::POINTS), 400);
    assert_eq!(count(topics::STATUS), 200, "10 Hz");
    assert_eq!(count(topics::SHELLS), 100, "5 Hz");
    assert_eq!(count(topics::MAP), 20, "1 Hz");
    assert_eq!(count(topics::CONFIG), 1);
    assert_eq!(log.metadata.get("dropped_clouds").map(String::as_str), Some("0"));
    let (start, end) = log.span_s();
    assert!(start.abs() < 1e-9 && (end - 19.99).abs() < 1e-6, "{start} {end}");
    // The last cycle stopped before the wall, as the run did.
    let last = log.cycles.last().unwrap();
    assert!(last.state.position_m.x > 6.0 && last.state.position_m.x < 7.4, "{}", last.state.position_m);
    // Seeking through the index gives the newest cloud at or before the time.
    let (at, scan) = log.scan_at(10.003).unwrap().unwrap();
    assert!(at <= 10.003 && at > 9.9, "{at}");
    assert!(!scan.points.is_empty());
}

#[test]
fn what_if_reproduces_the_log_and_then_changes_it() {
    let path = record("wall-ahead", "whatif.mcap");
    let log = Log::open(&path).unwrap();
    let (_, same) = app::whatif::run(&log, &[]).unwrap();
    assert_eq!(same.differing_cycles, 0, "{same:?}");
    assert!(same.max_difference < 1e-3, "{same:?}");
    let out = groundstation()
        .args(["replay", path.to_str().unwrap(), "--what-if", "safety_distance_m=0.5", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["cycles"], 2000);
    assert!(report["differing_cycles"].as_u64().unwrap() > 100, "{report}");
    assert!(report["max_difference"].as_f64().unwrap() > 0.05, "{report}");
    let bad =
        groundstation().args(["replay", path.to_str().unwrap(), "--what-if", "nope=1", "--json"]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("nope: no such assist setting"));
}

#[test]
fn log_info_and_render_read_the_log() {
    let path = record("corner", "info.mcap");
    let out = groundstation().args(["log", "info", path.to_str().unwrap(), "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(info["interventions"].as_u64().unwrap() >= 1, "the corner makes the assist work: {info}");
    assert!(info["min_clearance_m"].as_f64().unwrap() > 0.0, "{info}");
    assert_eq!(info["topics"]["/tf"], info["cycles"]);
    // The replay's timeline marks each intervention's start.
    let log = Log::open(&path).unwrap();
    let marked = app::markers(&log).iter().filter(|m| m.kind == app::MarkerKind::Intervention).count() as u64;
    assert_eq!(Some(marked), info["interventions"].as_u64());
    let text = groundstation().args(["log", "info", path.to_str().unwrap()]).output().unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("/sensor/points") && text.contains("interventions"), "{text}");
    let png = tmp("log-render.png");
    let out = groundstation()
        .args([
            "render",
            path.to_str().unwrap(),
            "--at",
            "6",
            "--out",
            png.to_str().unwrap(),
            "--width",
            "320",
            "--height",
            "200",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let image = image::open(&png).unwrap().to_rgba8();
    assert_eq!(image.dimensions(), (320, 200));
    let colours: std::collections::HashSet<[u8; 4]> = image.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 50, "{} colours", colours.len());
    let late = groundstation()
        .args(["render", path.to_str().unwrap(), "--at", "999", "--out", png.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&late.stderr).contains("the log spans"));
}

#[test]
fn a_log_cut_short_replays_what_is_whole_and_says_what_was_lost() {
    let path = record("wall-ahead", "whole.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let whole = Log::open(&path).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for k in 0..6 {
        let cut = rng.random_range(bytes.len() / 10..bytes.len() - 100);
        let short = tmp(&format!("cut-{k}.mcap"));
        std::fs::write(&short, &bytes[..cut]).unwrap();
        let log = Log::open(&short).unwrap_or_else(|e| panic!("cut at {cut}: {e:#}"));
        assert!(log.lost.is_some(), "cut at {cut}: says what was lost");
        assert!(!log.indexed());
        assert!(log.cycles.len() < whole.cycles.len(), "cut at {cut}");
        // What is whole is exact: the cycles read are the first ones of the full log.
        assert_eq!(log.cycles[..], whole.cycles[..log.cycles.len()], "cut at {cut}");
        if let Some(t) = log.scan_times.last() {
            assert!(log.scan_at(*t).unwrap().is_some(), "its clouds replay too");
        }
        let info = groundstation().args(["log", "info", short.to_str().unwrap()]).output().unwrap();
        assert!(info.status.success());
        assert!(String::from_utf8_lossy(&info.stdout).contains("CUT SHORT"));
    }
    let text = tmp("not-a-log.mcap");
    std::fs::write(&text, "name = \"a scene, not a log\"\n").unwrap();
    let e = Log::open(&text).err().unwrap().to_string();
    assert!(e.contains("not an MCAP file"), "{e}");
    let out = groundstation().args(["log", "info", text.to_str().unwrap()]).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("not an MCAP file"));
}

/// A log with bytes corrupted at random places (in chunks, records, JSON payloads), and MCAP's
/// magic followed by random bytes: the reader returns a log or an error that names the file,
/// and never panics.
#[test]
fn a_corrupted_log_is_read_or_refused_never_a_panic() {
    let path = record("wall-ahead", "corrupt-source.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    for k in 0..40 {
        let mut bad = if k % 4 == 3 {
            let mut b = b"\x89MCAP0\r\n".to_vec();
            b.extend((0..rng.random_range(0..4000)).map(|_| rng.random::<u8>()));
            b
        } else {
            bytes.clone()
        };
        if k % 4 != 3 {
            for _ in 0..rng.random_range(1..16) {
                let at = rng.random_range(8..bad.len());
                bad[at] ^= rng.random::<u8>() | 1;
            }
        }
        let file = tmp(&format!("corrupt-{k}.mcap"));
        std::fs::write(&file, &bad).unwrap();
        let read = std::panic::catch_unwind(|| Log::open(&file).map(|log| log.cycles.len()));
        match read {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => assert!(format!("{e:#}").contains("corrupt-"), "the error names the file: {e:#}"),
            Err(_) => panic!("case {k}: the reader panicked on {}", file.display()),
        }
    }
}

/// A reader no one here wrote: the Python `mcap`, `mcap-protobuf-support` and
/// `foxglove-schemas-protobuf` packages ([`python::python_with_tools`]).
#[test]
fn the_python_mcap_readers_decode_every_message() {
    let python = python::python_with_tools();
    let path = record("moving-crossing", "python.mcap");
    let script = format!("{}/../tests/python/read_log.py", env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(python).args([&script, path.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let counts: std::collections::BTreeMap<String, u64> = serde_json::from_slice(&out.stdout).unwrap();
    let log = Log::open(&path).unwrap();
    assert_eq!(counts, log.counts, "the Python readers and ours agree on every topic's count");
}

#[test]
fn a_recorder_that_falls_behind_drops_clouds_first_and_counts_them() {
    use app::{CommandSource, CycleRecord, CycleSink as _, InputJson, Phase, Recorder, ReferenceJson, ScanRecord};
    use nalgebra::{Point3, UnitQuaternion, Vector3};
    let path = tmp("behind.mcap");
    let recorder = Recorder::start(Some(&path), None, "test", false).unwrap();
    let points = (0..50_000)
        .map(|i| link::ScanPoint {
            position_body_m: Vector3::new(1.0 + f64::from(i % 100) * 0.05, f64::from(i / 100) * 0.01, 0.0),
            velocity_world_mps: Vector3::zeros(),
            object_id: None,
        })
        .collect::<Vec<_>>();
    for k in 0..1000u32 {
        let t = f64::from(k) * 0.01;
        let state = link::VehicleState {
            time_s: t,
            position_m: Point3::new(t, 0.0, 1.0),
            attitude: UnitQuaternion::identity(),
            velocity_mps: Vector3::x(),
        };
        if k % 5 == 0 {
            let scan = link::Scan {
                capture_time_s: t,
                world_from_body_position_m: state.position_m,
                world_from_body_rotation: state.attitude,
                points: points.clone(),
            };
            recorder.scan(ScanRecord { received_s: t, scan: scan.into() });
        }
        recorder.cycle(CycleRecord {
            state,
            input: InputJson { source: CommandSource::Script, ..Default::default() },
            reference: ReferenceJson { phase: Phase::Flying, ..Default::default() },
            link: link::LinkStatus::simulated(),
            shells: Vec::new(),
        });
    }
    // Fed far faster than real time: the writer falls behind.
    let summary = recorder.finish().unwrap();
    assert!(summary.dropped_clouds > 0, "{summary:?}");
    assert_eq!(summary.dropped_cycles, 0, "cycles are kept while clouds go: {summary:?}");
    let log = Log::open(&path).unwrap();
    assert_eq!(log.cycles.len(), 1000);
    assert_eq!(log.scan_times.len() as u64, 200 - summary.dropped_clouds);
    assert_eq!(log.metadata.get("dropped_clouds"), Some(&summary.dropped_clouds.to_string()));
    eprintln!("behind: {} of 200 clouds dropped, no cycle", summary.dropped_clouds);
}
