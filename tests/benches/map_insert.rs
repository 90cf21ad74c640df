//! Occupancy-map insertion, ours against OctoMap 1.9 in the same run (OctoMap through
//! `tests/octomap/harness.cpp`, built against the system's liboctomap-dev): 100 scans of about
//! 20,000 points from the simulator's playground room at 0.1 m, each with full ray casting.
//! Prints the best of three alternating rounds of full insertion for each, the ratio (and each
//! round's), and the memory each tree holds as OctoMap's `memoryUsage()` counts it (live nodes
//! times their size; our allocation with its spare capacity beside it).
//! Criterion times one scan's insertion into a warm map first.

use std::time::Instant;

use assist::octree::{OccupancyOctree, OccupancyParams};
use criterion::Criterion;
use e2e::octomap::{build_harness, simulated_scans, write_scans, Scan};
use link::{Scene, VehicleCommand};
use nalgebra::Vector3;

const SCANS: usize = 100;
const RESOLUTION_M: f64 = 0.1;
/// Alternating timed rounds of each.
const ROUNDS: usize = 3;

fn scans() -> Vec<Scan> {
    let mut scene = Scene::load(&e2e::scene_path("playground")).expect("the playground scene");
    scene.sensor.horizontal_rays = 200;
    scene.sensor.vertical_rays = 100;
    scene.sensor.range_m = 12.0;
    simulated_scans(&scene, SCANS, |t| VehicleCommand::Velocity {
        velocity_mps: Vector3::new((0.3 * t).cos(), (0.3 * t).sin(), 0.0),
        yaw_rate_rps: 0.2,
    })
}

fn insert_all(scans: &[Scan]) -> OccupancyOctree {
    let mut map = OccupancyOctree::new(OccupancyParams::new(RESOLUTION_M));
    for (origin, points) in scans {
        map.insert_scan(*origin, points);
    }
    map
}

fn main() {
    let scans = scans();
    let points: usize = scans.iter().map(|s| s.1.len()).sum();
    let mut criterion = Criterion::default().configure_from_args().sample_size(10);
    let mut warm = insert_all(&scans[..SCANS / 2]);
    criterion.bench_function("insert one scan into a warm map", |b| {
        b.iter(|| warm.insert_scan(scans[SCANS / 2].0, &scans[SCANS / 2].1))
    });

    let dir = std::env::temp_dir().join("groundstation-map-bench");
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let harness = build_harness(&dir);
    let file = dir.join("scans.bin");
    write_scans(&file, &scans);
    // Rounds alternate ours and OctoMap's, so a change in the machine's speed during the run
    // (it varies by 20 % here) touches both alike; each keeps its best round.
    let mut ours_s = f64::INFINITY;
    let mut theirs_s = f64::INFINITY;
    let mut theirs_bytes = 0.0;
    let mut ratios = Vec::new();
    for _ in 0..ROUNDS {
        let t0 = Instant::now();
        std::hint::black_box(insert_all(&scans));
        let ours = t0.elapsed().as_secs_f64();
        let out = std::process::Command::new(&harness)
            .args(["bench", &RESOLUTION_M.to_string(), file.to_str().expect("a UTF-8 path"), "1"])
            .output()
            .expect("run the OctoMap harness");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        let mut fields = text.split_whitespace();
        let theirs: f64 = fields.next().and_then(|s| s.parse().ok()).expect("seconds");
        theirs_bytes = fields.next().and_then(|s| s.parse().ok()).expect("bytes");
        ratios.push(theirs / ours);
        ours_s = ours_s.min(ours);
        theirs_s = theirs_s.min(theirs);
    }
    let map = insert_all(&scans);
    let per_scan = |s: f64| s * 1e3 / SCANS as f64;
    println!("\n{SCANS} scans, {points} points, {RESOLUTION_M} m, best of {ROUNDS} alternating rounds:");
    println!("| map | insertion | per scan | memory |\n| --- | --- | --- | --- |");
    println!("| OctoMap 1.9.7 | {theirs_s:.3} s | {:.1} ms | {:.1} MB |", per_scan(theirs_s), theirs_bytes / 1e6);
    println!(
        "| ours | {ours_s:.3} s | {:.1} ms | {:.1} MB ({:.1} MB allocated) |",
        per_scan(ours_s),
        map.memory_bytes() as f64 / 1e6,
        map.allocated_bytes() as f64 / 1e6
    );
    let each: Vec<String> = ratios.iter().map(|r| format!("{r:.2}x")).collect();
    println!(
        "speed-up {:.2}x (best against best; round by round {}, lowest {:.2}x), memory {:.2}x of OctoMap's",
        theirs_s / ours_s,
        each.join(", "),
        ratios.iter().copied().fold(f64::INFINITY, f64::min),
        map.memory_bytes() as f64 / theirs_bytes
    );
}
