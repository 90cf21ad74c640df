//! Flight-log writing and seeking at scale: a log of about 1 GB (10 Hz point clouds of 100,000
//! points from the simulator's playground, with the 100 Hz cycle topics between them) written
//! through the recorder as fast as it goes, then random seeks in it through the MCAP index.
//!
//! Baselines, same run: the same clouds' bytes written to a plain file with no MCAP, no
//! compression and no encoding (the disk's own rate); and one 4 MiB read at a random offset of
//! the log (what a seek cannot beat). Then the real-time case of the issue: 300,000-point
//! clouds at 10 Hz with the cycles at 100 Hz for 10 s through the non-blocking recorder, and
//! the clouds it dropped. `LOG_BENCH_MB` sets the size (default 1000).

use std::io::{Read, Seek, SeekFrom, Write};
use std::time::{Duration, Instant};

use app::percentile;
use app::{CommandSource, CycleRecord, CycleSink as _, InputJson, Log, Phase, Recorder, ReferenceJson, ScanRecord};
use link::{LinkStatus, Scan, ScanPoint, Scene, Simulator, VehicleCommand};
use nalgebra::{Point3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

/// A simulated scan of about `points` returns from the playground.
fn scan(points: u32) -> Scan {
    let mut scene = Scene::load(&e2e::scene_path("playground")).expect("the playground scene");
    scene.sensor.horizontal_rays = 500;
    // About two rays in three hit something in the room.
    scene.sensor.vertical_rays = points * 3 / 2 / 500;
    scene.sensor.vertical_fov_deg = 120.0;
    scene.sensor.range_m = 30.0;
    let mut sim = Simulator::new(&scene);
    sim.step(&VehicleCommand::Velocity { velocity_mps: Vector3::zeros(), yaw_rate_rps: 0.0 }, 0.2);
    sim.take_scan().expect("a scan")
}

/// The `k`-th cloud: the scan moved along the path with fresh range noise, as a real sensor's
/// successive clouds differ.
fn cloud(base: &Scan, k: u64, rng: &mut impl Rng) -> Scan {
    let t = k as f64 * 0.1;
    let points = base
        .points
        .iter()
        .map(|p| ScanPoint { position_body_m: p.position_body_m * (1.0 + rng.random_range(-0.002..0.002)), ..*p })
        .collect();
    Scan {
        capture_time_s: t,
        world_from_body_position_m: Point3::new(0.3 * t.sin(), 0.2 * t, 1.5),
        world_from_body_rotation: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1 * t),
        points,
    }
}

fn cycle(t: f64) -> CycleRecord {
    CycleRecord {
        state: link::VehicleState {
            time_s: t,
            position_m: Point3::new(0.3 * t.sin(), 0.2 * t, 1.5),
            attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1 * t),
            velocity_mps: Vector3::new(0.3 * t.cos(), 0.2, 0.0),
        },
        input: InputJson { source: CommandSource::Script, v_in: [0.5, 0.2, 0.0], ..Default::default() },
        reference: ReferenceJson { v_ref: [0.4, 0.2, 0.0], phase: Phase::Flying, ..Default::default() },
        link: LinkStatus::simulated(),
        shells: Vec::new(),
    }
}

fn main() -> anyhow::Result<()> {
    let target_mb: u64 = std::env::var("LOG_BENCH_MB").ok().and_then(|v| v.parse().ok()).unwrap_or(1000);
    let dir = std::env::temp_dir().join("groundstation-log-bench");
    std::fs::create_dir_all(&dir)?;
    let base = scan(100_000);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    println!(
        "flight log at scale: clouds of {} points at 10 Hz, 100 Hz cycles, target {target_mb} MB",
        base.points.len()
    );

    // Baseline: the clouds' raw bytes (28 per point) to a plain file.
    let raw_path = dir.join("raw.bin");
    let clouds_for_baseline = 100u64;
    let bytes: Vec<u8> = app::log::convert::point_cloud(&base).data.to_vec();
    let t0 = Instant::now();
    let mut raw = std::io::BufWriter::new(std::fs::File::create(&raw_path)?);
    for _ in 0..clouds_for_baseline {
        raw.write_all(&bytes)?;
    }
    raw.into_inner()?.sync_all()?;
    let raw_mbps = (bytes.len() as u64 * clouds_for_baseline) as f64 / 1e6 / t0.elapsed().as_secs_f64();
    std::fs::remove_file(&raw_path)?;

    // Ours: the recorder, blocking (nothing dropped), as fast as it goes.
    let path = dir.join("big.mcap");
    let recorder = Recorder::start(Some(&path), None, "bench", true)?;
    let started = Instant::now();
    let mut k = 0u64;
    loop {
        for c in 0..10 {
            recorder.cycle(cycle(k as f64 * 0.1 + c as f64 * 0.01));
        }
        recorder.scan(ScanRecord { received_s: k as f64 * 0.1, scan: cloud(&base, k, &mut rng).into() });
        k += 1;
        if k.is_multiple_of(20) && std::fs::metadata(&path)?.len() >= target_mb * 1_000_000 {
            break;
        }
    }
    let summary = recorder.finish()?;
    let wall = started.elapsed().as_secs_f64();
    let size = std::fs::metadata(&path)?.len() as f64;
    let points_per_s = k as f64 * base.points.len() as f64 / wall;
    let raw_in = k as f64 * bytes.len() as f64;
    println!("  baseline: plain file write of raw point bytes       {raw_mbps:8.1} MB/s");
    println!(
        "  recorder: {k} clouds ({:.1} s of flight) in {wall:.1} s: {:.1} MB on disk, {:.1} MB/s of raw points, {:.2} M points/s",
        k as f64 * 0.1,
        size / 1e6,
        raw_in / 1e6 / wall,
        points_per_s / 1e6
    );
    println!(
        "            {:.2}x the plain write; {:.1}x real time for 100k-point clouds, {:.1}x for 300k (needs 3.0 M points/s)",
        raw_in / 1e6 / wall / raw_mbps,
        points_per_s / 1e6,
        points_per_s / 3e6
    );
    println!(
        "            {} messages, {} clouds dropped (blocking mode drops none)",
        summary.messages, summary.dropped_clouds
    );

    // Seeking.
    let t0 = Instant::now();
    let log = Log::open(&path)?;
    let open_s = t0.elapsed().as_secs_f64();
    let (start, end) = log.span_s();
    let mut seeks = Vec::new();
    for _ in 0..50 {
        let t = rng.random_range(start..end);
        let t0 = Instant::now();
        let found = log.scan_at(t)?;
        seeks.push(t0.elapsed().as_secs_f64() * 1e3);
        anyhow::ensure!(found.is_some_and(|(at, _)| at <= t + 1e-9), "a cloud at or before {t}");
    }
    let mut file = std::fs::File::open(&path)?;
    let mut buf = vec![0u8; 4 << 20];
    let mut reads = Vec::new();
    for _ in 0..50 {
        let at = rng.random_range(0..(size as u64).saturating_sub(buf.len() as u64).max(1));
        let t0 = Instant::now();
        file.seek(SeekFrom::Start(at))?;
        file.read_exact(&mut buf)?;
        reads.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    seeks.sort_by(f64::total_cmp);
    reads.sort_by(f64::total_cmp);
    let (s50, s99) = (percentile(&seeks, 0.5), percentile(&seeks, 0.99));
    let r50 = percentile(&reads, 0.5);
    println!("  open (one linear pass, {} cycles indexed): {open_s:.2} s", log.cycles.len());
    println!(
        "  seek to a random time (newest cloud through the index): p50 {s50:.1} ms, p99 {s99:.1} ms (target 100 ms)"
    );
    println!("  baseline: one 4 MiB read at a random offset: p50 {r50:.2} ms; seek p50 is {:.1}x that", s50 / r50);
    drop(log);
    std::fs::remove_file(&path)?;

    // Real time: 300k-point clouds at 10 Hz, cycles at 100 Hz, 10 s, non-blocking.
    let big = scan(300_000);
    let path = dir.join("realtime.mcap");
    let recorder = Recorder::start(Some(&path), None, "bench", false)?;
    let started = Instant::now();
    for step in 0..1000u64 {
        let t = step as f64 * 0.01;
        if step % 10 == 0 {
            recorder.scan(ScanRecord { received_s: t, scan: cloud(&big, step / 10, &mut rng).into() });
        }
        recorder.cycle(cycle(t));
        let due = Duration::from_secs_f64(t + 0.01);
        if let Some(wait) = due.checked_sub(started.elapsed()) {
            std::thread::sleep(wait);
        }
    }
    let late = started.elapsed().as_secs_f64() - 10.0;
    let summary = recorder.finish()?;
    println!(
        "  real time, {} points x 10 Hz for 10 s: {} of 100 clouds dropped, {} cycles dropped (feeder {late:.2} s late)",
        big.points.len(),
        summary.dropped_clouds,
        summary.dropped_cycles
    );
    std::fs::remove_file(&path)?;
    Ok(())
}
